#pragma once
// One static descriptor per node type: its ports and parameters with their types, defaults,
// ranges and one-line docs, in the spirit of FFmpeg's AVFilterPad/AVOption tables. The
// loader, the validator, `r2m nodes` and the generated docs all read this table, so a port
// or parameter exists exactly when it is declared here.
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "graph/dumps.h"
#include "graph/parameters.h"
#include "graph/payload.h"
#include "graph/roles.h"

namespace r2m::graph {

class Node;
struct NodeSetup;

struct PortSpec {
  std::string_view name;
  const PayloadType* type = nullptr;
  std::string_view doc;
  // An optional input may stay unconnected; the node then sees an empty value every frame.
  bool optional = false;
  // The declared initial value of an input fed by a `delay: 1` back-edge: frame 0 receives the
  // empty value, and `initial_doc` says what the node does with it. Only such ports accept
  // delayed edges.
  bool accepts_delayed = false;
  std::string_view initial_doc;
};

template <class T>
PortSpec port(std::string_view name, std::string_view doc) {
  return PortSpec{name, &payload_type<T>(), doc};
}
template <class T>
PortSpec optional_port(std::string_view name, std::string_view doc) {
  PortSpec spec{name, &payload_type<T>(), doc};
  spec.optional = true;
  return spec;
}
// An input meant for a back-edge; frame 0 sees the empty value, described by `initial_doc`.
template <class T>
PortSpec delayed_port(std::string_view name, std::string_view doc, std::string_view initial_doc) {
  PortSpec spec{name, &payload_type<T>(), doc};
  spec.optional = true;
  spec.accepts_delayed = true;
  spec.initial_doc = initial_doc;
  return spec;
}

// Where a cross-parameter check reports a problem; the loader adds file, line and column.
struct ParameterProblem {
  std::string parameter;  // the parameter to point at ("" for the node as a whole)
  std::string message;
};

struct NodeDescriptor {
  std::string_view type_name;
  std::string_view doc;  // one line
  std::vector<PortSpec> inputs;
  std::vector<PortSpec> outputs;
  std::vector<ParamSpec> parameters;
  // Sinks write files or sockets: they are never pruned, and they anchor what is kept.
  bool side_effect = false;
  // A node that keeps state from frame to frame (an encoder, a muxer) must see every frame,
  // so the executor never skips it even when its inputs repeat.
  bool stateful = false;
  // What the node does for the programs that run it (graph/roles.h).
  std::vector<Role> roles;
  // The images it can dump for inspection (graph/dumps.h); a name is unique within its kind.
  std::vector<DumpSpec> dumps;
  std::unique_ptr<Node> (*create)(const NodeSetup& setup) = nullptr;
  // Checks that involve several parameters (M <= N, a size the level allows, ...), run at
  // validation so a bad value is reported before frame 0, not at frame 40.
  void (*check)(const NodeSetup& setup, std::vector<ParameterProblem>& problems) = nullptr;
  // Checks of the input files the node reads when it is created (a scene and what it names),
  // for `r2m validate`, which creates no nodes: each problem is one the node's constructor
  // would meet, reported as a run reports it.
  void (*check_inputs)(const NodeSetup& setup, std::vector<ParameterProblem>& problems) = nullptr;

  const PortSpec* find_input(std::string_view name) const;
  const PortSpec* find_output(std::string_view name) const;
  const ParamSpec* find_parameter(std::string_view name) const;
  const DumpSpec* find_dump(DumpKind kind, std::string_view name) const;
  bool has_role(Role role) const;
};

}  // namespace r2m::graph
