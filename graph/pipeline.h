#pragma once
// Loading a YAML pipeline in stages: parse -> create -> apply parameters -> link ->
// validate -> instantiate. Each stage is callable on its own (tests stop after any of
// them) and adds every problem it finds to a Diagnostics list instead of stopping at the
// first; `load` runs them all and throws PipelineError if anything was found.
//
// Schema (see pipelines/*.yaml and README "Writing a pipeline"):
//   pipeline: name              scene: path (relative to this file)
//   frames: 60 | {from: 0, to: 59}   fps: 30   resolution: [512, 512]
//   max_frames_in_flight: 2
//   nodes:  {instance: {type: node_type, parameter: value, group: {parameter: value}}}
//   edges:  - "source[.port] -> target[.port]"           one edge
//           - "a, b -> c.port"  or  "a -> b, c"           several at once
//           - "threshold.map -> reproject.previous_map {delay: 1}"   a back-edge (quoted:
//             unquoted, YAML would read "a -> b {delay" as a map key)
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "graph/diagnostics.h"
#include "graph/node.h"
#include "graph/registry.h"

namespace r2m::graph {

struct Endpoint {
  std::string instance;
  std::string port;  // empty: resolved from the types at link time
  int node = -1;     // resolved index into Pipeline::nodes
  int port_index = -1;
};

struct Edge {
  Endpoint from;
  Endpoint to;
  int delay = 0;  // 0 or 1
  SourceLocation where;
};

struct RawParameter {
  std::string name;  // dotted for groups: "gop.n"
  YAML::Node value;
  SourceLocation where;
};

struct NodeInstance {
  std::string name;
  std::string type;
  SourceLocation where;
  const NodeDescriptor* descriptor = nullptr;
  std::vector<RawParameter> raw_parameters;
  NodeSetup setup;
  bool pruned = false;
  std::unique_ptr<Node> node;
};

// `--set encode.qscale=48` on the command line.
struct ParameterOverride {
  std::string instance;
  std::string parameter;
  std::string value_yaml;
  static ParameterOverride parse(const std::string& text);  // throws std::invalid_argument
};

struct Pipeline {
  PipelineInfo info;
  std::vector<NodeInstance> nodes;
  std::vector<Edge> edges;
  std::vector<std::string> notes;  // informational (pruned nodes, ...)

  int find_node(std::string_view name) const;
  // Instances in an order where every non-delayed edge goes forward (valid after link).
  std::vector<int> topological_order() const;
};

class PipelineLoader {
 public:
  explicit PipelineLoader(const Registry& registry) : registry_(registry) {}

  // Stage 1: YAML to the raw structure (syntax, top-level keys, edge strings), and that the
  // scene file it names exists.
  Pipeline parse_file(const std::filesystem::path& path, Diagnostics& diagnostics) const;
  Pipeline parse_text(const std::string& text, const std::string& file_name, Diagnostics& diagnostics) const;
  // Stage 2: node types resolved against the registry.
  void create(Pipeline& pipeline, Diagnostics& diagnostics) const;
  // Stage 3: parameters checked against the descriptors (kind, range, unknown names),
  // defaults filled, overrides applied last.
  void apply_parameters(Pipeline& pipeline, const std::vector<ParameterOverride>& overrides,
                        Diagnostics& diagnostics) const;
  // Stage 4: endpoints resolved to ports, types checked.
  void link(Pipeline& pipeline, Diagnostics& diagnostics) const;
  // Stage 5: whole-graph rules (one source per input, required inputs, cycles, a sink
  // exists) and each node type's cross-parameter checks.
  void validate(Pipeline& pipeline, Diagnostics& diagnostics) const;
  // Stage 5b, for validation without a run: each node type's checks of the files it would
  // read when created (NodeDescriptor::check_inputs), reported as instantiate reports them.
  void check_inputs(Pipeline& pipeline, Diagnostics& diagnostics) const;
  // Stage 6: prune nodes that reach no sink, then create the Node objects. Errors raised
  // by node constructors (a scene file that does not parse, ...) become diagnostics. The
  // nodes find `services` (which must outlive them) in their setup.
  void instantiate(Pipeline& pipeline, OutputFiles* files, Diagnostics& diagnostics,
                   const Services* services = nullptr) const;

  // Stages 1-5 (and 6 when `files` is given or `instantiate_nodes`): throws PipelineError.
  Pipeline load(const std::filesystem::path& path, const std::vector<ParameterOverride>& overrides,
                OutputFiles* files, bool instantiate_nodes) const;

 private:
  const Registry& registry_;
};

}  // namespace r2m::graph
