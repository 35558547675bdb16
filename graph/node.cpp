#include "graph/node.h"

#include <algorithm>

#include <fmt/format.h>

namespace r2m::graph {

bool NodeSetup::input_connected(std::string_view port) const {
  return std::find(connected_inputs.begin(), connected_inputs.end(), port) != connected_inputs.end();
}
bool NodeSetup::output_connected(std::string_view port) const {
  return std::find(connected_outputs.begin(), connected_outputs.end(), port) != connected_outputs.end();
}

Context::Context(const NodeSetup& setup, int frame, std::uint64_t instance_seed, std::uint64_t run_number)
    : setup_(&setup),
      frame_(frame),
      instance_seed_(instance_seed),
      run_number_(run_number),
      inputs_(setup.descriptor->inputs.size()),
      outputs_(setup.descriptor->outputs.size()),
      output_set_(setup.descriptor->outputs.size(), false) {}

std::size_t Context::input_index(std::string_view port) const {
  const auto& inputs = setup_->descriptor->inputs;
  for (std::size_t i = 0; i < inputs.size(); ++i)
    if (inputs[i].name == port) return i;
  throw std::logic_error(fmt::format("node type '{}' has no input '{}'", setup_->descriptor->type_name, port));
}

std::size_t Context::output_index(std::string_view port) const {
  const auto& outputs = setup_->descriptor->outputs;
  for (std::size_t i = 0; i < outputs.size(); ++i)
    if (outputs[i].name == port) return i;
  throw std::logic_error(fmt::format("node type '{}' has no output '{}'", setup_->descriptor->type_name, port));
}

const Value& Context::input_value(std::string_view port) const { return inputs_[input_index(port)]; }

namespace {
std::uint64_t splitmix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}
}  // namespace

void Context::publish(std::string_view port, Value value, std::optional<std::uint64_t> content_key) {
  const std::size_t index = output_index(port);
  const PortSpec& spec = setup_->descriptor->outputs[index];
  if (value.type == nullptr || value.type->type != spec.type->type)
    throw std::logic_error(fmt::format("output '{}' published with the wrong payload type", port));
  // Versions are deterministic: a fresh value's version derives from (instance, port, run),
  // a keyed value's from (instance, port, key). Bit 63 separates the two families.
  const std::uint64_t base = splitmix(instance_seed_ * 1315423911ULL + index);
  if (content_key) {
    value.version = splitmix(base ^ *content_key) | (1ULL << 63);
  } else {
    value.version = (splitmix(base + run_number_) & ~(1ULL << 63)) | 1ULL;
  }
  outputs_[index] = std::move(value);
  output_set_[index] = true;
}

void Context::counter(std::string_view name, double value) { counters_.emplace_back(std::string(name), value); }

void Context::frame_stat(std::string_view name, double value, std::optional<int> display_frame) {
  frame_stats_.push_back({display_frame.value_or(frame_), std::string(name), value});
}

void Context::frame_stat(std::string_view name, std::string value, std::optional<int> display_frame) {
  frame_stats_.push_back({display_frame.value_or(frame_), std::string(name), std::move(value)});
}

namespace {
const DumpSpec& declared_dump(const NodeDescriptor& descriptor, DumpKind kind, std::string_view name) {
  const DumpSpec* spec = descriptor.find_dump(kind, name);
  if (!spec) throw std::logic_error(fmt::format("node type '{}' declares no such dump '{}'", descriptor.type_name, name));
  return *spec;
}
}  // namespace

bool Context::dump_wanted(DumpKind kind, std::string_view name) const {
  return dump_enabled(setup_->files, declared_dump(*setup_->descriptor, kind, name).kind);
}

void Context::dump(DumpKind kind, std::string_view name, int width, int height, int channels,
                   std::vector<float> floats) {
  const DumpSpec& spec = declared_dump(*setup_->descriptor, kind, name);
  if (kind != DumpKind::aux || (channels != 1 && channels != 3) ||
      floats.size() != static_cast<std::size_t>(width) * height * channels)
    throw std::logic_error(fmt::format("dump '{}' given the wrong kind or size of image", name));
  if (!dump_enabled(setup_->files, kind)) return;
  dumps_.push_back({&spec, width, height, channels, std::move(floats), {}});
}

void Context::dump(DumpKind kind, std::string_view name, int width, int height, std::vector<std::uint8_t> rgb) {
  const DumpSpec& spec = declared_dump(*setup_->descriptor, kind, name);
  if (kind == DumpKind::aux || rgb.size() != static_cast<std::size_t>(width) * height * 3)
    throw std::logic_error(fmt::format("dump '{}' given the wrong kind or size of image", name));
  if (!dump_enabled(setup_->files, kind)) return;
  dumps_.push_back({&spec, width, height, 3, {}, std::move(rgb)});
}

}  // namespace r2m::graph
