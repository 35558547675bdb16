#pragma once
// What a node type implements, and what it sees while it runs.
//
// A node is created once per run from its NodeSetup (parameters already validated against
// its descriptor) and then called once per frame, in frame order, with a Context holding
// that frame's inputs. It publishes one value on every output port, plus counters that the
// profiler records. Timing, caching, tracing and threading are the framework's business:
// a node never measures itself.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "graph/descriptor.h"
#include "graph/output_files.h"
#include "graph/parameters.h"
#include "graph/payload.h"
#include "graph/services.h"

namespace r2m::graph {

// Pipeline-wide facts every node may read.
struct PipelineInfo {
  std::string name;
  std::filesystem::path file;        // the pipeline YAML ("" when built in code)
  std::filesystem::path scene_file;  // resolved; "" when the pipeline names no scene
  int width = 512;
  int height = 512;
  double fps = 30.0;
  int first_frame = 0;
  int last_frame = 59;
  int max_frames_in_flight = 2;
  int frame_count() const { return last_frame - first_frame + 1; }
  double time_of(int frame) const { return frame / fps; }
};

struct NodeSetup {
  std::string instance;  // the instance name from the pipeline ("encode"), not the type name
  const NodeDescriptor* descriptor = nullptr;
  ParameterSet parameters;
  const PipelineInfo* pipeline = nullptr;
  OutputFiles* files = nullptr;  // may be null in tests
  const Services* services = nullptr;  // the host's objects for this run; may be null
  std::vector<std::string> connected_inputs;
  std::vector<std::string> connected_outputs;

  bool input_connected(std::string_view port) const;
  bool output_connected(std::string_view port) const;
  // A host object provided for this run (graph/services.h); null when there is none.
  template <class T>
  std::shared_ptr<T> service() const {
    return services ? services->find<T>() : nullptr;
  }
};

// A node failure; the executor adds the node's name and frame.
class NodeError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Context {
 public:
  int frame() const { return frame_; }
  double time() const { return setup_->pipeline->time_of(frame_); }
  bool is_first_frame() const { return frame_ == setup_->pipeline->first_frame; }
  bool is_last_frame() const { return frame_ == setup_->pipeline->last_frame; }
  const PipelineInfo& pipeline() const { return *setup_->pipeline; }
  const NodeSetup& setup() const { return *setup_; }
  const ParameterSet& parameters() const { return setup_->parameters; }
  // The rows a node that renders by band must compute this frame (every row unless the
  // run is distributed); the framework fills in the others. Whole macroblock rows.
  const RowBand& band() const { return band_; }

  // The value on an input port for this frame; null when the port is unconnected or carries
  // the empty initial value of a back-edge.
  template <class T>
  std::shared_ptr<const T> input(std::string_view port) const {
    const Value& value = input_value(port);
    if (value.empty()) return nullptr;
    auto typed = value.as<T>();
    if (!typed) throw std::logic_error("input '" + std::string(port) + "' read with the wrong C++ type");
    return typed;
  }
  const Value& input_value(std::string_view port) const;
  std::uint64_t input_version(std::string_view port) const { return input_value(port).version; }

  // Publish this frame's value on an output port. Without a content key the value gets a
  // fresh version; with one, equal keys give equal versions, so downstream nodes can skip
  // work when a node recomputes something that did not change (a static scene's state).
  template <class T>
  void output(std::string_view port, std::shared_ptr<const T> value, std::optional<std::uint64_t> content_key = {}) {
    publish(port, Value{std::move(value), &payload_type<T>(), 0}, content_key);
  }

  // A named number for the profile: per node and frame in stats.json and trace.json.
  void counter(std::string_view name, double value);
  // A frame-level statistic (stats.json "frames"[i].name): "bits", "qscale", "psnr_y",
  // "mean_cut_size", "picture_type", ... `display_frame` defaults to this frame; an encoder
  // reports a picture when it is coded, which for B-pictures is a later frame.
  void frame_stat(std::string_view name, double value, std::optional<int> display_frame = {});
  void frame_stat(std::string_view name, std::string value, std::optional<int> display_frame = {});

  // Dumps (graph/dumps.h): whether the run writes the declared dump, so a node computes it
  // only then, and the image itself, which the framework writes. Rows top-down: `floats` holds
  // width * height * channels values (an aux dump), `rgb` width * height * 3 (a map or frame).
  bool dump_wanted(DumpKind kind, std::string_view name) const;
  void dump(DumpKind kind, std::string_view name, int width, int height, int channels, std::vector<float> floats);
  void dump(DumpKind kind, std::string_view name, int width, int height, std::vector<std::uint8_t> rgb);

  struct FrameStat {
    int frame;
    std::string name;
    std::variant<double, std::string> value;
  };

 private:
  friend class Executor;
  friend class NodeHarness;
  Context(const NodeSetup& setup, int frame, std::uint64_t instance_seed, std::uint64_t run_number);
  void publish(std::string_view port, Value value, std::optional<std::uint64_t> content_key);
  std::size_t input_index(std::string_view port) const;
  std::size_t output_index(std::string_view port) const;

  const NodeSetup* setup_;
  int frame_;
  std::uint64_t instance_seed_;
  std::uint64_t run_number_;
  std::vector<Value> inputs_;   // by descriptor input index
  std::vector<Value> outputs_;  // by descriptor output index
  std::vector<bool> output_set_;
  std::vector<std::pair<std::string, double>> counters_;
  std::vector<FrameStat> frame_stats_;
  std::vector<DumpImage> dumps_;
  RowBand band_;
};

class Node {
 public:
  virtual ~Node() = default;
  virtual void process(Context& context) = 0;
  // Called once after the last frame, or after a failure cancelled the run: sinks finish
  // their files here so that what was written stays valid.
  virtual void close() {}
  // True when this node computes only the rows of Context::band() of its outputs, each pixel
  // from its own inputs alone, so that the framework may split the frame between processes
  // and exchange the rows (graph/band.h). The outputs whose payload types declare their rows
  // are exchanged; any other output must only be a view of those (eye rays' motion reads
  // the G-buffer), since it is passed on as the node made it.
  virtual bool renders_by_band() const { return false; }
};

// For descriptors: `create = &create_node<MyNode>` with MyNode(const NodeSetup&).
template <class T>
std::unique_ptr<Node> create_node(const NodeSetup& setup) {
  return std::make_unique<T>(setup);
}

}  // namespace r2m::graph
