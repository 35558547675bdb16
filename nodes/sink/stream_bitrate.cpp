// stream_bitrate: a streaming client's CBR target, read each frame from its StreamChannel, for
// mpeg_encode's live `bitrate` input.
//
// r2m serve measures each client's delivery rate and sets the target on the session's channel
// (stream_channel.h), a service it provides to the session's nodes; without one the target is
// `bitrate` throughout. This node turns it into a pipeline value, so the encoder stays our own
// mpeg_encode (the renderer's motion, its DCT and qscale feeding the perceptual thresholds)
// and its TM5 rate control picks the qscale that target affords. The target is clamped to
// [`min_bitrate`, `max_bitrate`] and to a floor of 256 bits per macroblock per second: four
// DC-only I-pictures a second, so a GOP of up to a second always fits its minimal I-picture
// (below that mpeg_encode's VBV would underflow whatever qscale it chose).
//
// | parameter   | type   | default | range    | doc                                                    |
// |-------------|--------|---------|----------|--------------------------------------------------------|
// | bitrate     | real   | 2e6     | 5e4..5e7 | target before the channel has one, or without a channel |
// | min_bitrate | real   | 5e4     | 5e4..5e7 | lowest target passed on                                 |
// | max_bitrate | real   | 1.2e7   | 5e4..5e7 | highest target passed on                                |
//
// No inputs (a source). Outputs: bitrate (bitrate). Frame stats: bitrate_target.
//
// Example (pipelines/cornell-box-stream.yaml):
//   rate:   {type: stream_bitrate, min_bitrate: 5e4}
//   encode: {type: mpeg_encode, standard: mpeg1, bitrate: 2e6, gop: {n: 15, m: 1, closed: true}}
//   edges: [rate -> encode.bitrate]
#include <algorithm>
#include <cmath>
#include <memory>

#include "graph/node.h"
#include "nodes/codec/codec_payloads.h"
#include "nodes/sink/stream_channel.h"
#include "nodes/sink/stream_nodes.h"

namespace r2m::sink {
namespace {

constexpr double kFloorBitsPerMacroblockSecond = 4 * 64.0;  // four DC-only I-pictures a second

class StreamBitrate : public graph::Node {
 public:
  explicit StreamBitrate(const graph::NodeSetup& setup)
      : channel_(setup.service<StreamChannel>()),
        fallback_(setup.parameters.real("bitrate")),
        maximum_(setup.parameters.real("max_bitrate")) {
    const double macroblocks = std::ceil(setup.pipeline->width / 16.0) * std::ceil(setup.pipeline->height / 16.0);
    minimum_ = std::min(maximum_, std::max(setup.parameters.real("min_bitrate"), kFloorBitsPerMacroblockSecond * macroblocks));
  }

  void process(graph::Context& context) override {
    const double asked = channel_ && channel_->bitrate_target() > 0 ? channel_->bitrate_target() : fallback_;
    const double target = std::round(std::clamp(asked, minimum_, maximum_));
    context.frame_stat("bitrate_target", target);
    // Keyed by the value: an unchanged target is the same message.
    context.output<codec::TargetBitrate>("bitrate", std::make_shared<codec::TargetBitrate>(codec::TargetBitrate{target}),
                                         static_cast<std::uint64_t>(target));
  }

 private:
  std::shared_ptr<StreamChannel> channel_;
  double fallback_, maximum_, minimum_ = 0;
};

void check_bitrate(const graph::NodeSetup& setup, std::vector<graph::ParameterProblem>& problems) {
  if (setup.parameters.real("min_bitrate") > setup.parameters.real("max_bitrate"))
    problems.push_back({"min_bitrate", "min_bitrate must not exceed max_bitrate"});
}

}  // namespace

const graph::NodeDescriptor& stream_bitrate_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "stream_bitrate",
      .doc = "a streaming client's CBR target from its session's channel, each frame, for mpeg_encode's bitrate input",
      .outputs = {graph::port<codec::TargetBitrate>("bitrate", "the target in force for this frame")},
      .parameters = {{.name = "bitrate", .kind = graph::ParamKind::real, .default_value = "2e6", .min = 5e4,
                      .max = 5e7, .doc = "target in bit/s without a channel, and until the channel sets one"},
                     {.name = "min_bitrate", .kind = graph::ParamKind::real, .default_value = "5e4", .min = 5e4,
                      .max = 5e7, .doc = "lowest target passed on (never below 256 bit/s per macroblock)"},
                     {.name = "max_bitrate", .kind = graph::ParamKind::real, .default_value = "1.2e7", .min = 5e4,
                      .max = 5e7, .doc = "highest target passed on"}},
      .roles = {graph::Role::stream_rate},
      .create = &graph::create_node<StreamBitrate>,
      .check = &check_bitrate};
  return descriptor;
}

}  // namespace r2m::sink
