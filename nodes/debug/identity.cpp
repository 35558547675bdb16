// identity: a display frame passed through unchanged, with injected faults, in the spirit of
// GStreamer's `identity error-after=N sleep-time=...`. It exists for the robustness suite
// (tests/robustness/): a pipeline with an identity between tonemap and the encoder checks
// that a node failing at frame k stops the run with the node's name and frame, and that the
// video written so far stays decodable; `delay_ms` slows one stage to shake out ordering and
// frames-in-flight assumptions. It never alters the frame, so inserting it anywhere a
// display_frame travels must leave the output bits as they were.
//
// | parameter | type    | default | range     | doc                                                    |
// |-----------|---------|---------|-----------|--------------------------------------------------------|
// | error_at  | integer | -1      | -1..1e9   | frame at which process() throws a NodeError; -1 never  |
// | delay_ms  | real    | 0       | 0..60000  | sleep this long per frame before passing it on         |
//
// Inputs: frame (display_frame). Outputs: frame (display_frame, the same object).
// Stateful, so the executor runs it every frame even when a static scene repeats its input:
// a fault planned for frame k must fire at frame k.
//
// Example:
//   fault: {type: identity, error_at: 7, delay_ms: 0}
//   edges: [frame -> fault, fault -> encode]
#include "nodes/debug/identity.h"

#include <chrono>
#include <thread>

#include <fmt/format.h>

#include "graph/node.h"
#include "nodes/image/image_payloads.h"

namespace r2m::debug {
namespace {

class Identity : public graph::Node {
 public:
  explicit Identity(const graph::NodeSetup& setup)
      : error_at_(setup.parameters.integer("error_at")), delay_ms_(setup.parameters.real("delay_ms")) {}

  void process(graph::Context& context) override {
    if (delay_ms_ > 0) std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(delay_ms_));
    if (context.frame() == error_at_)
      throw graph::NodeError(fmt::format("injected failure at frame {} (identity error_at: {})", context.frame(),
                                         error_at_));
    // The input's version goes on as the content key: downstream caching sees the identity
    // as absent.
    context.output<image::DisplayFrame>("frame", context.input<image::DisplayFrame>("frame"),
                                        context.input_version("frame"));
  }

 private:
  std::int64_t error_at_;
  double delay_ms_;
};

}  // namespace

const graph::NodeDescriptor& identity_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "identity",
      .doc = "passes a display frame through unchanged; fault injection for tests (throw at a frame, delay)",
      .inputs = {graph::port<image::DisplayFrame>("frame", "the frame to pass on")},
      .outputs = {graph::port<image::DisplayFrame>("frame", "the same frame, untouched")},
      .parameters = {{.name = "error_at", .kind = graph::ParamKind::integer, .default_value = "-1", .min = -1,
                      .max = 1e9, .doc = "frame at which the node throws (a NodeError); -1: never"},
                     {.name = "delay_ms", .kind = graph::ParamKind::real, .default_value = "0", .min = 0,
                      .max = 60000, .doc = "milliseconds to sleep per frame before passing it on"}},
      .stateful = true,
      .create = &graph::create_node<Identity>};
  return descriptor;
}

}  // namespace r2m::debug
