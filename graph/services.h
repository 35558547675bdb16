#pragma once
// Host objects a program hands to the nodes of one run: a streaming session's camera feed and
// stream channel, say. Nodes find them by type in their setup (NodeSetup::service) when they
// are created; a node that can do without one (a scene source without a steered camera) looks
// and goes on, one that cannot says so. Passing them in the setup, not through process-wide
// names, keeps two sessions' objects apart and lets a test build a node with its own.
#include <map>
#include <memory>
#include <typeindex>

namespace r2m::graph {

class Services {
 public:
  template <class T>
  void provide(std::shared_ptr<T> service) {
    services_[std::type_index(typeid(T))] = std::move(service);
  }
  // Null when none was provided.
  template <class T>
  std::shared_ptr<T> find() const {
    const auto where = services_.find(std::type_index(typeid(T)));
    return where == services_.end() ? nullptr : std::static_pointer_cast<T>(where->second);
  }

 private:
  std::map<std::type_index, std::shared_ptr<void>> services_;
};

}  // namespace r2m::graph
