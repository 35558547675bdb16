// ffmpeg_encode: display frame -> coded MPEG pictures through libavcodec's mpeg2video or
// mpeg1video encoder, which finds its own motion vectors. The decoupled baseline that
// mpeg_encode (motion from the renderer) is measured against; it takes the same `qscale`,
// the MPEG quantiser_scale, and maps it onto FFmpeg's quantiser_scale_code option so that
// both encoders quantise with the same step at equal qscale.
//
// | parameter   | type    | default | range     | doc                                                     |
// |-------------|---------|---------|-----------|---------------------------------------------------------|
// | standard    | choice  | mpeg2   | mpeg2, mpeg1 | which video standard to code                         |
// | qscale      | integer | 16      | 1..112    | quantiser_scale, linear only: MPEG-2 2..62 even, MPEG-1 1..31 |
// | bitrate     | real    | 0       | 0..104856800 | CBR target in bit/s; 0 codes at constant qscale         |
// | vbv_buffer  | real    | 0       | 0..16760832 | CBR VBV buffer in bits; 0: half a second, level-capped  |
// | gop.n       | integer | 12      | 1..1000   | pictures from one I-picture to the next                 |
// | gop.m       | integer | 3       | 1..17     | anchor distance; M - 1 B-pictures between anchors       |
// | gop.closed  | boolean | false   |           | closed GOPs (no B-picture predicts across a GOP start)  |
// | motion_est  | choice  | epzs    | epzs, zero | FFmpeg's motion search, or none (zero vectors)         |
// | threads     | integer | 1       | 1..64     | slice threads (1 keeps the bits machine-independent)    |
//
// Picture size and frame rate are the pipeline's. The last frame flushes the pictures held
// for B-picture reordering into that frame's message.
// Inputs: frame (display_frame). Outputs: stream (coded_pictures).
// Frame stats, per picture at its display frame: picture_type, bits, qscale, psnr_y.
// Counters: pictures, bits (what this frame's message carries).
//
// Example:
//   encode: {type: ffmpeg_encode, qscale: 16, gop: {n: 12, m: 3}}
//   edges: [frame -> encode, encode.stream -> out]
#include "nodes/codec/ffmpeg/ffmpeg_encode.h"

#include <cmath>

#include "graph/node.h"
#include "nodes/codec/codec_payloads.h"
#include "nodes/codec/ffmpeg/ffmpeg_encoder.h"
#include "nodes/codec/mpeg_levels.h"
#include "nodes/codec/mpeg_parameters.h"
#include "nodes/codec/picture_stats.h"
#include "nodes/image/image_payloads.h"

namespace r2m::codec {
namespace {

FfmpegEncoderSettings settings_from(const graph::NodeSetup& setup) {
  const graph::ParameterSet& parameters = setup.parameters;
  FfmpegEncoderSettings settings;
  settings.standard = parameters.string("standard") == "mpeg1" ? VideoStandard::mpeg1 : VideoStandard::mpeg2;
  settings.width = setup.pipeline->width;
  settings.height = setup.pipeline->height;
  const FrameRateFraction fps = mpeg_frame_rate(setup.pipeline->fps);
  settings.fps_numerator = fps.numerator;
  settings.fps_denominator = fps.denominator;
  settings.gop_n = static_cast<int>(parameters.integer("gop.n"));
  settings.gop_m = static_cast<int>(parameters.integer("gop.m"));
  settings.closed_gop = parameters.boolean("gop.closed");
  settings.qscale = static_cast<int>(parameters.integer("qscale"));
  settings.bit_rate = std::llround(parameters.real("bitrate"));
  settings.vbv_buffer_bits = std::llround(parameters.real("vbv_buffer"));
  settings.motion_estimation = parameters.string("motion_est") == "zero" ? MotionEstimation::zero : MotionEstimation::epzs;
  settings.threads = static_cast<int>(parameters.integer("threads"));
  return settings;
}

void check_settings(const graph::NodeSetup& setup, std::vector<graph::ParameterProblem>& problems) {
  for (const SettingProblem& problem : validate(settings_from(setup))) {
    // Size and frame rate are the pipeline's, not this node's parameters.
    const bool pipeline_wide = problem.setting == "size" || problem.setting == "fps";
    problems.push_back({pipeline_wide ? "" : problem.setting, problem.message});
  }
}

class FfmpegEncode : public graph::Node {
 public:
  explicit FfmpegEncode(const graph::NodeSetup& setup) : encoder_(settings_from(setup)) {}

  void process(graph::Context& context) override {
    const auto frame = context.input<image::DisplayFrame>("frame");
    auto stream = std::make_shared<CodedPictures>(encoder_.push(context.frame(), frame->yuv));
    if (context.is_last_frame()) {
      CodedPictures rest = encoder_.flush();
      for (CodedPicture& picture : rest.pictures) stream->pictures.push_back(std::move(picture));
    }
    double bits = 0.0;
    for (const CodedPicture& picture : stream->pictures) bits += report_picture(context, picture);
    report_message(context, stream->pictures.size(), bits);
    context.output<CodedPictures>("stream", std::move(stream));
  }

 private:
  FfmpegEncoder encoder_;
};

}  // namespace

const graph::NodeDescriptor& ffmpeg_encode_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "ffmpeg_encode",
      .doc = "libavcodec mpeg2video/mpeg1video with its own motion search: the decoupled baseline",
      .inputs = {graph::port<image::DisplayFrame>("frame", "the displayed frame to code")},
      .outputs = {graph::port<CodedPictures>("stream", "pictures that became ready, in decode order")},
      .parameters = {mpeg_parameters::standard(),
                     mpeg_parameters::qscale(
                         "quantiser_scale (the paper's qscale), linear scale type only: MPEG-2 2..62 even, MPEG-1 1..31"),
                     mpeg_parameters::bitrate("CBR target in bit/s; 0 codes at constant qscale", /*schedulable=*/false),
                     mpeg_parameters::vbv_buffer("CBR VBV buffer in bits; 0: half a second of stream, capped by the level"),
                     mpeg_parameters::gop_n(),
                     mpeg_parameters::gop_m(),
                     mpeg_parameters::gop_closed("closed GOPs: no B-picture predicts across a GOP start"),
                     {.name = "motion_est", .kind = graph::ParamKind::choice, .default_value = "epzs",
                      .choices = {"epzs", "zero"}, .doc = "FFmpeg's EPZS motion search, or zero vectors only"},
                     {.name = "threads", .kind = graph::ParamKind::integer, .default_value = "1", .min = 1, .max = 64,
                      .doc = "slice threads; 1 keeps the bits independent of the machine"}},
      .stateful = true,
      .roles = {graph::Role::encoder, graph::Role::rate_controlled},
      .create = &graph::create_node<FfmpegEncode>,
      .check = &check_settings};
  return descriptor;
}

}  // namespace r2m::codec
