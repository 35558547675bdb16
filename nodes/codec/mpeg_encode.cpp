// mpeg_encode: display frame + renderer motion -> coded MPEG-2 / MPEG-1 pictures with our
// own encoder (nodes/codec/mpeg_encoder.h), which takes its motion vectors from the
// renderer's exact per-pixel motion instead of searching for them. Per frame it also
// publishes, at once (before any B-picture reordering delay), the frame's luma DCT for the
// perceptual model: on `luma_dct` the original coefficients c, on `luma_dct_quantised` c and
// their intra-quantised version c~ at the qscale in force. Each is computed only for a
// consumer: c~ costs as much again as c (a requantisation and as many stores per block), and
// only the quantization-dependent masking reads it. With both wired, one payload (c and c~)
// goes out on both.
//
// | parameter           | type    | default | range          | doc                                                   |
// |---------------------|---------|---------|----------------|-------------------------------------------------------|
// | standard            | choice  | mpeg2   | mpeg2, mpeg1   | which video standard to code (MPEG-1: I/P only)      |
// | qscale              | integer | 16      | 1..112         | quantiser_scale: linear 2..62 even, non-linear 1..112 |
// | q_scale_type        | choice  | linear  | linear, nonlinear | MPEG-2 quantiser scale type                        |
// | intra_vlc_format    | boolean | false   |                | Table B.15 for intra coefficients (MPEG-2)            |
// | intra_dc_precision  | integer | 8       | 8..10          | intra DC precision in bits (MPEG-2; MPEG-1: 8)        |
// | bitrate             | real    | 0       | 0..104856800   | CBR target in bit/s, schedulable; 0: constant qscale  |
// | vbv_buffer          | real    | 0       | 0..16760832    | CBR VBV buffer bits; 0: one second, level-capped      |
// | qscale_step         | integer | 0       | 0..31          | CBR: most quantiser_scale_code change per picture, re-codes included (0: any) |
// | gop.n               | integer | 12      | 1..1000        | pictures from one I-picture to the next               |
// | gop.m               | integer | 3       | 1..17          | anchor distance; M - 1 B-pictures between anchors     |
// | gop.closed          | boolean | false   |                | closed GOPs (leading B-pictures predict backward only)|
// | motion.candidates   | integer | 5       | 1..7           | candidate vectors tried per macroblock and reference  |
// | motion.refine       | boolean | true    |                | try ±½-pel neighbours of the best candidate (4 + 1)   |
// | adaptive_quantisation | boolean | false |                | masking model picks each macroblock's quantiser_scale |
// | adaptive.strength   | real    | 1       | 0..4           | exponent on the macroblock's masking factor           |
// | adaptive.min        | real    | 0.5     | 0.05..1        | smallest multiplier of the picture's qscale           |
// | adaptive.max        | real    | 2       | 1..20          | largest multiplier of the picture's qscale            |
// | adaptive.gamma      | real    | 2       | 1..3           | display gamma of the luminance masking (Eq. 1)        |
//
// Adaptive quantisation (an option the paper leaves open; nodes/masking/adaptive_quantisation.h): each
// macroblock's qscale is the picture's times f^strength / G, f the masking factor of its least
// masked luma block and G making the geometric mean of the multipliers 1, so coarser where
// masking hides more error and finer where it hides less, at about the same bitrate. The
// published luma DCT then carries the per-macroblock scales (and c~ at them) for dct_threshold;
// qscale in the frame stats is the mean the picture was coded with. The linear scale type
// snaps to even 2..62, which clips multipliers at low and high qscale: the non-linear type
// (q_scale_type: nonlinear) keeps more of the range.
//
// A live target (r2m serve: the client's measured bandwidth) comes on the optional `bitrate`
// input; it needs CBR (`bitrate` > 0, the target until the first input) and takes effect from
// the next coded picture, the rest of the GOP budgeted at the new rate.
//
// A picture that would underflow the VBV is coded with less, down to a repeat of its
// reference (every macroblock skipped; an I-picture's slot then holds the repeat and the next
// frame becomes the I-picture): the stream never ends for want of bits. The frame stat
// `repeated` marks such pictures.
//
// Picture size (padded to whole macroblocks internally) and frame rate are the pipeline's.
// The last frame flushes the pictures held for reordering into that frame's message.
// Inputs: frame (display_frame), motion (motion, optional: without it only zero and
// neighbour vectors are tried), bitrate (bitrate, optional: a live CBR target). Outputs: stream (coded_pictures), luma_dct (luma_dct:
// c, `dequantized` empty unless luma_dct_quantised is wired too), luma_dct_quantised (luma_dct: c
// and c~), reconstruction (reconstructions).
// Frame stats, per picture at its display frame: picture_type, bits, qscale, psnr_y.
// Counters: pictures, bits (what this frame's message carries).
//
// Example:
//   encode: {type: mpeg_encode, qscale: 16, gop: {n: 12, m: 3}}
//   edges: [frame -> encode.frame, eye.motion -> encode.motion, encode.stream -> out]
#include "nodes/codec/mpeg_encode.h"

#include <cmath>

#include "graph/node.h"
#include "nodes/camera/camera_payloads.h"
#include "nodes/codec/codec_payloads.h"
#include "nodes/codec/mpeg_encoder.h"
#include "nodes/codec/mpeg_levels.h"
#include "nodes/codec/mpeg_parameters.h"
#include "nodes/codec/picture_stats.h"
#include "nodes/image/image_payloads.h"
#include "nodes/masking/adaptive_quantisation.h"

namespace r2m::codec {
namespace {

EncoderSettings settings_from(const graph::NodeSetup& setup) {
  const graph::ParameterSet& p = setup.parameters;
  const graph::PipelineInfo& pipeline = *setup.pipeline;
  EncoderSettings settings;
  settings.standard = p.string("standard") == "mpeg1" ? VideoStandard::mpeg1 : VideoStandard::mpeg2;
  settings.width = pipeline.width;
  settings.height = pipeline.height;
  const FrameRateFraction fps = mpeg_frame_rate(pipeline.fps);
  settings.fps_numerator = fps.numerator;
  settings.fps_denominator = fps.denominator;
  settings.qscale = static_cast<int>(p.integer("qscale"));
  settings.nonlinear_qscale = p.string("q_scale_type") == "nonlinear";
  settings.intra_vlc_format = p.boolean("intra_vlc_format");
  settings.intra_dc_precision_bits = static_cast<int>(p.integer("intra_dc_precision"));
  settings.gop_size = static_cast<int>(p.integer("gop.n"));
  settings.anchor_distance = static_cast<int>(p.integer("gop.m"));
  settings.closed_gop = p.boolean("gop.closed");
  settings.motion_candidates = static_cast<int>(p.integer("motion.candidates"));
  settings.half_pel_refinement = p.boolean("motion.refine");
  settings.vbv_buffer_bits = std::llround(p.real("vbv_buffer"));
  settings.max_qscale_step = static_cast<int>(p.integer("qscale_step"));
  // A scheduled bitrate becomes the per-frame trace; CBR whenever it is ever positive. Only a
  // schedule is expanded per frame: a live run (r2m serve) has 2^30 frames.
  std::int64_t peak = 0;
  if (p.value("bitrate").is_scheduled()) {
    for (int frame = pipeline.first_frame; frame <= pipeline.last_frame; ++frame) {
      const std::int64_t rate = std::llround(p.real("bitrate", frame));
      settings.bitrate_schedule.push_back(rate);
      peak = std::max(peak, rate);
    }
    settings.bit_rate = settings.bitrate_schedule.empty() ? 0 : settings.bitrate_schedule.front();
  } else {
    settings.bit_rate = peak = std::llround(p.real("bitrate"));
  }
  if (peak > 0) {
    settings.rate_control = RateControlMode::constant_bitrate;
    if (settings.bit_rate <= 0) settings.bit_rate = peak;
  }
  // Transforming every luma block costs a fifth of the encoder's time: only for a consumer
  // (a pruned consumer does not count) or for the adaptive quantisation that reads it; c~ only
  // for a consumer of its own port (the adaptive quantisation reads c alone).
  settings.publish_dequantised = setup.output_connected("luma_dct_quantised");
  settings.publish_luma_dct =
      setup.output_connected("luma_dct") || settings.publish_dequantised || p.boolean("adaptive_quantisation");
  if (p.boolean("adaptive_quantisation")) {
    masking::ThresholdParameters model;
    model.display_gamma = static_cast<float>(p.real("adaptive.gamma"));
    const masking::AdaptiveQuantisation adaptive{.strength = static_cast<float>(p.real("adaptive.strength")),
                                                 .minimum_multiplier = static_cast<float>(p.real("adaptive.min")),
                                                 .maximum_multiplier = static_cast<float>(p.real("adaptive.max"))};
    settings.macroblock_multipliers = [model, adaptive](const LumaDct& dct) {
      return masking::macroblock_qscale_multipliers(dct, model, adaptive);
    };
  }
  return settings;
}

void check_settings(const graph::NodeSetup& setup, std::vector<graph::ParameterProblem>& problems) {
  for (const std::string& message : settings_from(setup).validate()) problems.push_back({"", message});
}

class MpegEncode : public graph::Node {
 public:
  explicit MpegEncode(const graph::NodeSetup& setup) : encoder_(settings_from(setup)) {}

  void process(graph::Context& context) override {
    const auto frame = context.input<image::DisplayFrame>("frame");
    if (!frame) throw graph::NodeError("mpeg_encode needs a frame every frame");
    if (const auto target = context.input<TargetBitrate>("bitrate")) {
      if (encoder_.settings().rate_control != RateControlMode::constant_bitrate)
        throw graph::NodeError("a live bitrate input needs CBR: set `bitrate` to the starting target");
      encoder_.set_target_bitrate(std::llround(target->bits_per_second));
    }
    // The display frame owns the samples; alias them instead of copying.
    std::shared_ptr<const image::YuvFrame> yuv(frame, &frame->yuv);
    PushResult result = encoder_.push(context.frame(), std::move(yuv), context.input<camera::MotionSource>("motion"));
    if (context.is_last_frame()) {
      PushResult rest = encoder_.flush();
      for (std::size_t i = 0; i < rest.pictures.size(); ++i) {
        result.pictures.push_back(std::move(rest.pictures[i]));
        result.reconstructions.push_back(std::move(rest.reconstructions[i]));
      }
      if (!rest.end_of_sequence.empty() && !result.pictures.empty()) {
        auto& bytes = result.pictures.back().bytes;
        bytes.insert(bytes.end(), rest.end_of_sequence.begin(), rest.end_of_sequence.end());
      }
    }

    auto stream = std::make_shared<CodedPictures>();
    stream->info = encoder_.info();
    auto reconstructions = std::make_shared<Reconstructions>();
    double bits = 0.0;
    for (std::size_t i = 0; i < result.pictures.size(); ++i) {
      const CodedPicture& picture = result.pictures[i];
      bits += report_picture(context, picture);
      if (picture.repeated) context.frame_stat("repeated", 1.0, picture.display_index);
      reconstructions->display_indices.push_back(picture.display_index);
      reconstructions->frames.push_back(result.reconstructions[i]);
    }
    stream->pictures = std::move(result.pictures);
    report_message(context, stream->pictures.size(), bits);
    context.output<CodedPictures>("stream", std::move(stream));
    // The luma DCT depends only on the frame and the quantiser in force: keyed by both, an
    // unchanged frame at an unchanged qscale lets the perceptual chain downstream be cached.
    const std::uint64_t dct_key = context.input_version("frame") * 0x9e3779b97f4a7c15ULL ^
                                  static_cast<std::uint64_t>(result.luma_dct ? result.luma_dct->quantiser_scale : 0);
    context.output<LumaDct>("luma_dct", result.luma_dct, dct_key);
    context.output<LumaDct>("luma_dct_quantised", std::move(result.luma_dct), dct_key);
    context.output<Reconstructions>("reconstruction", std::move(reconstructions));
  }

 private:
  MpegEncoder encoder_;
};

}  // namespace

const graph::NodeDescriptor& mpeg_encode_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "mpeg_encode",
      .doc = "our MPEG-2/MPEG-1 encoder with motion vectors from the renderer (no motion search)",
      .inputs = {graph::port<image::DisplayFrame>("frame", "the displayed frame to code"),
                 graph::optional_port<camera::MotionSource>("motion", "the renderer's exact motion of this frame"),
                 graph::optional_port<TargetBitrate>("bitrate", "a live CBR target (needs `bitrate` > 0)")},
      .outputs = {graph::port<CodedPictures>("stream", "pictures that became ready, in decode order"),
                  graph::port<LumaDct>("luma_dct", "this frame's luma DCT c, published at once"),
                  graph::port<LumaDct>("luma_dct_quantised",
                                       "this frame's luma DCT c and its intra-quantised version c~, published at once"),
                  graph::port<Reconstructions>("reconstruction", "reconstructions of the pictures in `stream`")},
      .parameters = {mpeg_parameters::standard("which video standard to code (MPEG-1: I and P only)"),
                     mpeg_parameters::qscale("quantiser_scale (the paper's qscale): linear 2..62 even, non-linear 1..112"),
                     {.name = "q_scale_type", .kind = graph::ParamKind::choice, .default_value = "linear",
                      .choices = {"linear", "nonlinear"}, .doc = "MPEG-2 quantiser scale type"},
                     {.name = "intra_vlc_format", .kind = graph::ParamKind::boolean, .default_value = "false",
                      .doc = "code intra coefficients with Table B.15 (MPEG-2)"},
                     {.name = "intra_dc_precision", .kind = graph::ParamKind::integer, .default_value = "8", .min = 8,
                      .max = 10, .doc = "intra DC precision in bits (MPEG-2; MPEG-1 is 8)"},
                     mpeg_parameters::bitrate(
                         "CBR target in bit/s (a schedule follows a bandwidth trace); 0 codes at constant qscale",
                         /*schedulable=*/true),
                     mpeg_parameters::vbv_buffer("CBR VBV buffer in bits; 0: one second of stream, capped by the level"),
                     {.name = "qscale_step", .kind = graph::ParamKind::integer, .default_value = "0", .min = 0,
                      .max = 31,
                      .doc = "CBR: the most quantiser_scale_code may change from one picture to the next; a picture the "
                             "VBV cannot hold within it is coded with less or repeated (0: no limit)"},
                     mpeg_parameters::gop_n(),
                     mpeg_parameters::gop_m(),
                     mpeg_parameters::gop_closed("closed GOPs: B-pictures before an I-picture predict backward only"),
                     {.name = "motion.candidates", .kind = graph::ParamKind::integer, .default_value = "5", .min = 1,
                      .max = 7, .doc = "candidate vectors (dominant, median, mean, zero, neighbours) tried per reference"},
                     {.name = "motion.refine", .kind = graph::ParamKind::boolean, .default_value = "true",
                      .doc = "also try the best candidate's half-pel neighbours: the four along the axes, then one diagonal"},
                     {.name = "adaptive_quantisation", .kind = graph::ParamKind::boolean, .default_value = "false",
                      .doc = "let the masking model choose each macroblock's quantiser_scale (uniform perceptual error)"},
                     {.name = "adaptive.strength", .kind = graph::ParamKind::real, .default_value = "1", .min = 0,
                      .max = 4, .doc = "exponent on the macroblock masking factor (0: uniform qscale)"},
                     {.name = "adaptive.min", .kind = graph::ParamKind::real, .default_value = "0.5", .min = 0.05,
                      .max = 1, .doc = "smallest per-macroblock multiplier of the picture's qscale"},
                     {.name = "adaptive.max", .kind = graph::ParamKind::real, .default_value = "2", .min = 1,
                      .max = 20, .doc = "largest per-macroblock multiplier of the picture's qscale"},
                     {.name = "adaptive.gamma", .kind = graph::ParamKind::real, .default_value = "2", .min = 1,
                      .max = 3, .doc = "display gamma of the masking model's luminance masking (Eq. 1)"}},
      .stateful = true,
      .roles = {graph::Role::encoder, graph::Role::rate_controlled},
      .create = &graph::create_node<MpegEncode>,
      .check = &check_settings};
  return descriptor;
}

}  // namespace r2m::codec
