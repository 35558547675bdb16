#pragma once
// Per-node tests without a pipeline (DESIGN.md "Tests", tier 1): build one node from its
// descriptor with given parameters, feed it inputs frame by frame, read its outputs.
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "graph/node.h"

namespace r2m::graph {

class NodeHarness {
 public:
  // `parameters` are YAML texts by name ("qscale" -> "16"); the others get their defaults.
  // Every port counts as connected but the outputs named in `unconnected_outputs`.
  NodeHarness(const NodeDescriptor& descriptor, const std::map<std::string, std::string>& parameters = {},
              PipelineInfo pipeline = {}, OutputFiles* files = nullptr,
              const std::vector<std::string>& unconnected_outputs = {}, const Services* services = nullptr);

  template <class T>
  void set_input(const std::string& port, std::shared_ptr<const T> value, std::uint64_t version = 0) {
    inputs_[port] = Value{std::move(value), &payload_type<T>(), version ? version : next_version_++};
  }
  void set_empty_input(const std::string& port) { inputs_[port] = Value{}; }

  // Runs the node for `frame` with the inputs set so far (they persist between frames).
  void run(int frame);

  template <class T>
  std::shared_ptr<const T> output(const std::string& port) const {
    return output_value(port).as<T>();
  }
  const Value& output_value(const std::string& port) const;
  double counter(const std::string& name) const;  // last run's; throws if absent
  const std::vector<Context::FrameStat>& frame_stats() const { return frame_stats_; }
  void close() { node_->close(); }
  Node& node() { return *node_; }
  const NodeSetup& setup() const { return setup_; }

 private:
  PipelineInfo pipeline_;
  NodeSetup setup_;
  std::unique_ptr<Node> node_;
  std::map<std::string, Value> inputs_;
  std::map<std::string, Value> outputs_;
  std::vector<std::pair<std::string, double>> counters_;
  std::vector<Context::FrameStat> frame_stats_;
  std::uint64_t next_version_ = 1;
  std::uint64_t runs_ = 0;
};

}  // namespace r2m::graph
