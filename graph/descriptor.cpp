#include "graph/descriptor.h"

#include <algorithm>

namespace r2m::graph {

namespace {
template <class T>
const T* find_by_name(const std::vector<T>& items, std::string_view name) {
  for (const T& item : items)
    if (item.name == name) return &item;
  return nullptr;
}
}  // namespace

const PortSpec* NodeDescriptor::find_input(std::string_view name) const { return find_by_name(inputs, name); }
const PortSpec* NodeDescriptor::find_output(std::string_view name) const { return find_by_name(outputs, name); }
const ParamSpec* NodeDescriptor::find_parameter(std::string_view name) const { return find_by_name(parameters, name); }
const DumpSpec* NodeDescriptor::find_dump(DumpKind kind, std::string_view name) const {
  for (const DumpSpec& dump : dumps)
    if (dump.kind == kind && dump.name == name) return &dump;
  return nullptr;
}
bool NodeDescriptor::has_role(Role role) const { return std::find(roles.begin(), roles.end(), role) != roles.end(); }

}  // namespace r2m::graph
