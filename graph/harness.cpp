#include "graph/harness.h"

#include <algorithm>

#include <fmt/format.h>

#include "graph/output_files.h"
#include "graph/pipeline.h"

namespace r2m::graph {

NodeHarness::NodeHarness(const NodeDescriptor& descriptor, const std::map<std::string, std::string>& parameters,
                         PipelineInfo pipeline, OutputFiles* files,
                         const std::vector<std::string>& unconnected_outputs, const Services* services)
    : pipeline_(std::move(pipeline)) {
  // The same parameter code path as a pipeline file: one node, no edges.
  std::string yaml = fmt::format("pipeline: harness\nnodes:\n  node:\n    type: {}\n", descriptor.type_name);
  for (const auto& [name, value] : parameters) yaml += fmt::format("    {}: {}\n", name, value);
  Registry registry;
  registry.add(descriptor);
  PipelineLoader loader(registry);
  Diagnostics diagnostics;
  Pipeline parsed = loader.parse_text(yaml, "<harness>", diagnostics);
  loader.create(parsed, diagnostics);
  loader.apply_parameters(parsed, {}, diagnostics);
  if (!diagnostics.empty()) throw PipelineError(std::move(diagnostics));
  setup_ = std::move(parsed.nodes.front().setup);
  setup_.pipeline = &pipeline_;
  setup_.files = files;
  setup_.services = services;
  for (const PortSpec& port : descriptor.inputs) setup_.connected_inputs.emplace_back(port.name);
  for (const PortSpec& port : descriptor.outputs)
    if (std::find(unconnected_outputs.begin(), unconnected_outputs.end(), port.name) == unconnected_outputs.end())
      setup_.connected_outputs.emplace_back(port.name);
  if (descriptor.check) {
    std::vector<ParameterProblem> problems;
    descriptor.check(setup_, problems);
    if (!problems.empty()) throw std::invalid_argument(problems.front().message);
  }
  node_ = descriptor.create(setup_);
}

void NodeHarness::run(int frame) {
  Context context(setup_, frame, 1, ++runs_);
  const auto& inputs = setup_.descriptor->inputs;
  for (std::size_t i = 0; i < inputs.size(); ++i)
    if (auto it = inputs_.find(std::string(inputs[i].name)); it != inputs_.end()) context.inputs_[i] = it->second;
  node_->process(context);
  if (!context.dumps_.empty()) write_dumps(*setup_.files, frame, context.dumps_);
  outputs_.clear();
  const auto& outputs = setup_.descriptor->outputs;
  for (std::size_t i = 0; i < outputs.size(); ++i)
    if (context.output_set_[i]) outputs_[std::string(outputs[i].name)] = context.outputs_[i];
  counters_ = context.counters_;
  frame_stats_ = context.frame_stats_;
}

const Value& NodeHarness::output_value(const std::string& port) const {
  auto it = outputs_.find(port);
  if (it == outputs_.end()) throw std::out_of_range("no value on output '" + port + "'");
  return it->second;
}

double NodeHarness::counter(const std::string& name) const {
  for (const auto& [n, v] : counters_)
    if (n == name) return v;
  throw std::out_of_range("no counter '" + name + "'");
}

}  // namespace r2m::graph
