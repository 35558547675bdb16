// dct_threshold: the encoder's DCT of frame t -> the perceptual threshold map ΔY(t) that steers
// the lightcuts of frame t+1 (ALGORITHMS.md §5, paper §5).
//
// Luminance masking (Eq. 1), contrast masking (Eq. 2), the worst-case distorted block at the
// frame's qscale (Eq. 3), inverse DCT and inverse tone mapping, the tolerable error with its
// 2 % floor (Eq. 4), and the temporal blend with the previous map (Eq. 5). The readings this
// makes where the paper leaves room (units, DC, which luminance Eq. 4 compares) are spelled out
// in nodes/masking/threshold_model.h. qscale is the one the encoder coded the frame with
// (LumaDct::quantiser_scale), so a rate controller's choice feeds the model as it is.
//
// The strategies differ in what masks (paper §5.3): `motion_compensated` masks with the
// original coefficients c and expects `previous` to be reproject.map, the previous map carried
// along the exact motion; `quantization_dependent` masks with the dequantised c~ (blocking
// artefacts mask too) and takes no reprojection: wire this node's own map back into
// `previous` with `delay: 1`, which blends pixel by pixel in place. `intra_propagated` (the
// paper's future work) runs Eq. 1-4 only on I-pictures (masking from c, blended
// with the carried map like motion_compensated); on P- and B-pictures it only carries: the
// map is `previous` (reproject.map: the last map along the exact motion), with the 2 % floor
// where the carry found no correspondence (threshold_model.h, carry_threshold). The map made
// after frame t steers frame t+1, so it is relaxed by `relaxation` when frame t+1 is a
// B-picture (non-reference: no other picture predicts from its errors) — and un-relaxed
// when it comes back as `previous` at that B-picture, so B-pictures in a row never compound
// it. The picture type and GOP position come with the encoder's LumaDct.
//
// The DCT input follows the strategy, so that the encoder computes only what is read: Eq. 3
// always needs c, and only quantization_dependent also needs c~, which costs the encoder as
// much again. quantization_dependent reads `quantised_dct` (mpeg_encode.luma_dct_quantised:
// c and c~), the others `dct` (mpeg_encode.luma_dct: c); validation rejects a strategy whose
// input is not wired.
//
// | parameter  | type   | default            | range                                      | doc                                        |
// |------------|--------|--------------------|--------------------------------------------|--------------------------------------------|
// | strategy   | choice | motion_compensated | motion_compensated, quantization_dependent, intra_propagated | masking from c (reprojected), c~, or I only |
// | relaxation | real   | 1.5                | 1..16                                      | intra_propagated: factor for B-pictures    |
// | gamma      | real   | 2                  | 1..3                                       | display gamma γ of Eq. 1                   |
// | blend      | real   | 0.5                | 0..1                                       | w of Eq. 5                                 |
// | floor      | real   | 0.02               | 0..1                                       | Eq. 4's lower bound, fraction of Y         |
// | dc         | choice | intra_dc_step      | intra_dc_step, as_ac                       | DC distortion: MPEG-2's DC step, or Eq. 3  |
// | zero_sign  | choice | none               | none, positive                             | sign(0) in Eq. 3: zeros stay zero, or +1   |
// | map_low    | real   | 0.01               | 1e-6..1e3                                  | ΔY/Y at the bottom of the false-colour map |
// | map_high   | real   | 1                  | 1e-6..1e3                                  | ΔY/Y at the top (logarithmic scale)        |
//
// Inputs: frame (display_frame: luminance and tone curve), dct (luma_dct of the same frame: c;
// motion_compensated, intra_propagated), quantised_dct (luma_dct of the same frame: c and c~;
// quantization_dependent), previous (threshold_map in this frame's grid, optional; frame 0: ΔY = e).
// Outputs: map (threshold_map ΔY(t), every pixel valid).
// Statistics: mean_relative_threshold (mean ΔY/Y over lit pixels) per frame; counter
// model_evaluated (1 where Eq. 1-4 ran this frame, 0 where intra_propagated only carried).
// Dumps: `--dump aux` tolerance (e of Eq. 4, before the blend); `--dump maps` threshold
// (ΔY(t)/Y in viridis, logarithmic between map_low and map_high). The aux `threshold`, the ΔY
// that steered this frame with its 2 % fallback applied, is the shading node's to write.
//
// Example (motion-compensated):
//   threshold: {type: dct_threshold, strategy: motion_compensated, gamma: 2.0, blend: 0.5}
//   edges: [frame -> threshold.frame, encode.dct -> threshold.dct, reproject.map -> threshold.previous,
//           threshold.map -> reproject.previous_map {delay: 1}]
// Example (quantization-dependent):
//   threshold: {type: dct_threshold, strategy: quantization_dependent}
//   edges: [encode.luma_dct_quantised -> threshold.quantised_dct, threshold.map -> threshold.previous {delay: 1},
//           threshold.map -> indirect.threshold {delay: 1}]
#include "nodes/perceptual/dct_threshold.h"

#include <fmt/format.h>

#include <memory>
#include <optional>
#include <span>
#include <string>
#include <stdexcept>

#include "graph/node.h"
#include "nodes/codec/codec_payloads.h"
#include "nodes/image/image_payloads.h"
#include "nodes/masking/threshold_model.h"
#include "nodes/perceptual/perceptual_payloads.h"
#include "nodes/perceptual/threshold_maps.h"

namespace r2m::perceptual {
namespace {

// The input the strategy reads (see the header comment).
const char* dct_port_of(const std::string& strategy) {
  return strategy == "quantization_dependent" ? "quantised_dct" : "dct";
}

class DctThreshold : public graph::Node {
 public:
  explicit DctThreshold(const graph::NodeSetup& setup) {
    const graph::ParameterSet& p = setup.parameters;
    const std::string strategy = p.string("strategy");
    intra_propagated_ = strategy == "intra_propagated";
    dct_port_ = dct_port_of(strategy);
    // intra_propagated masks its I-pictures exactly as motion_compensated does.
    parameters_.strategy =
        strategy == "quantization_dependent" ? masking::Strategy::quantization_dependent
                                             : masking::Strategy::motion_compensated;
    relaxation_ = static_cast<float>(p.real("relaxation"));
    parameters_.display_gamma = static_cast<float>(p.real("gamma"));
    parameters_.relative_floor = static_cast<float>(p.real("floor"));
    parameters_.dc =
        p.string("dc") == "as_ac" ? masking::DcQuantisation::as_ac : masking::DcQuantisation::intra_dc_step;
    parameters_.sign_of_zero =
        p.string("zero_sign") == "none" ? masking::SignOfZero::none : masking::SignOfZero::positive;
    blend_ = static_cast<float>(p.real("blend"));
    map_range_ = ColourRange{static_cast<float>(p.real("map_low")), static_cast<float>(p.real("map_high")), true};
  }

  void process(graph::Context& context) override {
    const auto display = context.input<image::DisplayFrame>("frame");
    const auto dct = context.input<masking::LumaDct>(dct_port_);
    if (!dct) throw graph::NodeError(fmt::format("no luma DCT on input {} this frame", dct_port_));
    const auto previous = context.input<ThresholdMap>("previous");
    const int width = display->yuv.width;
    const int height = display->yuv.height;
    const std::size_t pixels = static_cast<std::size_t>(width) * height;
    if (dct->frame != display->frame)
      throw graph::NodeError(fmt::format("DCT of frame {} paired with display frame {}", dct->frame, display->frame));
    if (display->luminance.size() != pixels) throw graph::NodeError("display frame's luminance is not width x height");
    if (previous && (previous->width != width || previous->height != height))
      throw graph::NodeError(fmt::format("previous map is {}x{}, the frame {}x{}", previous->width, previous->height,
                                         width, height));

    auto map = std::make_shared<ThresholdMap>();
    map->frame = context.frame();
    map->width = width;
    map->height = height;
    map->threshold.resize(pixels);
    // A stream's first picture is an I-picture; a carry without anything to carry evaluates.
    const bool evaluate = !intra_propagated_ || dct->picture_type == 'I' || !previous;
    std::vector<float> tolerance;
    std::vector<float> unrelaxed_previous;
    std::span<const float> previous_threshold;
    if (previous) {
      previous_threshold = previous->threshold;
      // The previous map was relaxed for this frame if this frame is a B-picture (see above).
      if (intra_propagated_ && dct->picture_type == 'B' && relaxation_ != 1.0f) {
        unrelaxed_previous.resize(pixels);
        for (std::size_t i = 0; i < pixels; ++i) unrelaxed_previous[i] = previous->threshold[i] / relaxation_;
        previous_threshold = unrelaxed_previous;
      }
    }
    try {
      if (evaluate) {
        tolerance.resize(pixels);
        model_for(display->tone_curve)
            .compute(*dct, display->luminance, width, height, tolerance, dct->macroblock_quantiser_scale);
        if (previous)
          masking::temporal_blend(tolerance, previous_threshold, previous->valid, blend_, map->threshold);
        else
          map->threshold = tolerance;
      } else {
        masking::carry_threshold(previous_threshold, previous->valid, display->luminance, parameters_.relative_floor,
                                 1.0f, map->threshold);
      }
      if (intra_propagated_ && next_is_b_picture(*dct) && relaxation_ != 1.0f)
        masking::carry_threshold(map->threshold, {}, display->luminance, parameters_.relative_floor, relaxation_,
                                 map->threshold);
    } catch (const std::invalid_argument& error) {
      throw graph::NodeError(error.what());
    }

    context.counter("model_evaluated", evaluate ? 1.0 : 0.0);
    context.frame_stat("mean_relative_threshold", mean_relative_threshold(map->threshold, display->luminance));
    if (evaluate && context.dump_wanted(graph::DumpKind::aux, "tolerance"))
      context.dump(graph::DumpKind::aux, "tolerance", width, height, 1, std::move(tolerance));
    if (context.dump_wanted(graph::DumpKind::map, "threshold")) {
      std::vector<float> relative(pixels);
      relative_threshold(map->threshold, display->luminance, relative);
      context.dump(graph::DumpKind::map, "threshold", width, height, false_colour(relative, map_range_));
    }
    context.output<ThresholdMap>("map", std::move(map));
  }

 private:
  // The tone curve travels with every frame; the model (its inverse tone table) is rebuilt
  // only when the curve changes, which with the fixed-exposure tonemap is never.
  const masking::ThresholdModel& model_for(const image::ToneCurve& curve) {
    if (!model_ || model_curve_.exposure != curve.exposure || model_curve_.gamma != curve.gamma) {
      masking::ThresholdParameters parameters = parameters_;
      parameters.tone = curve;
      model_.emplace(parameters);
      model_curve_ = curve;
    }
    return *model_;
  }

  // The GOP pattern's type for the frame after `dct`'s (the frame this node's map steers).
  static bool next_is_b_picture(const masking::LumaDct& dct) {
    const int next = dct.gop_position + 1;
    if (dct.gop_size <= 1 || next >= dct.gop_size) return false;
    return dct.anchor_distance > 1 && next % dct.anchor_distance != 0;
  }

  masking::ThresholdParameters parameters_;
  const char* dct_port_ = "dct";
  bool intra_propagated_ = false;
  float relaxation_ = 1.5f;
  float blend_ = 0.5f;
  ColourRange map_range_;
  std::optional<masking::ThresholdModel> model_;
  image::ToneCurve model_curve_;
};

void check_parameters(const graph::NodeSetup& setup, std::vector<graph::ParameterProblem>& problems) {
  if (setup.parameters.real("map_low") >= setup.parameters.real("map_high"))
    problems.push_back({"map_high", "map_high must exceed map_low"});
  const std::string strategy = setup.parameters.string("strategy");
  const char* needed = dct_port_of(strategy);
  if (!setup.input_connected(needed))
    problems.push_back(
        {"strategy", strategy == "quantization_dependent"
                         ? "strategy quantization_dependent masks with the dequantised coefficients: wire "
                           "encode.luma_dct_quantised -> " + setup.instance + ".quantised_dct"
                         : "strategy " + strategy + " masks with the original coefficients: wire encode.luma_dct -> " +
                               setup.instance + ".dct"});
}

}  // namespace

const graph::NodeDescriptor& dct_threshold_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "dct_threshold",
      .doc = "perceptual error thresholds from the encoder's DCT (luminance and contrast masking, Eq. 1-5)",
      .inputs = {graph::port<image::DisplayFrame>("frame", "the displayed frame: renderer luminance and tone curve"),
                 graph::optional_port<masking::LumaDct>(
                     "dct", "the encoder's luma DCT c of the same frame, with its qscale (all strategies but "
                            "quantization_dependent)"),
                 graph::optional_port<masking::LumaDct>(
                     "quantised_dct", "the encoder's luma DCT c and c~ of the same frame, with its qscale "
                                      "(quantization_dependent)"),
                 graph::delayed_port<ThresholdMap>(
                     "previous",
                     "ΔY(t-1) in this frame's grid: reproject.map, or this node's map through a delay-1 edge",
                     "frame 0 (or no value): no blend, ΔY = e")},
      .outputs = {graph::port<ThresholdMap>("map", "ΔY(t): the threshold map for the next frame's lightcuts")},
      .parameters = {{.name = "strategy", .kind = graph::ParamKind::choice, .default_value = "motion_compensated",
                      .choices = {"motion_compensated", "quantization_dependent", "intra_propagated"},
                      .doc = "mask from original coefficients (with reprojection), from dequantised ones, or "
                             "evaluate on I-pictures only and carry the map through the GOP"},
                     {.name = "relaxation", .kind = graph::ParamKind::real, .default_value = "1.5", .min = 1,
                      .max = 16, .doc = "intra_propagated: threshold factor for B-pictures (non-reference)"},
                     {.name = "gamma", .kind = graph::ParamKind::real, .default_value = "2", .min = 1, .max = 3,
                      .doc = "display gamma of the luminance masking (Eq. 1)"},
                     {.name = "blend", .kind = graph::ParamKind::real, .default_value = "0.5", .min = 0, .max = 1,
                      .doc = "weight w of the previous map in the temporal blend (Eq. 5)"},
                     {.name = "floor", .kind = graph::ParamKind::real, .default_value = "0.02", .min = 0, .max = 1,
                      .doc = "lower bound of the tolerable error as a fraction of luminance (Eq. 4)"},
                     {.name = "dc", .kind = graph::ParamKind::choice, .default_value = "intra_dc_step",
                      .choices = {"intra_dc_step", "as_ac"},
                      .doc = "DC distortion: half MPEG-2's intra DC step, or Eq. 3 applied to DC like AC"},
                     {.name = "zero_sign", .kind = graph::ParamKind::choice, .default_value = "none",
                      .choices = {"none", "positive"},
                      .doc = "sign of a zero coefficient in Eq. 3: none (|c| < 1/2 stays; nearer the paper's Table 1, "
                             "see threshold_model.h), or +1 (ALGORITHMS.md literally)"},
                     {.name = "map_low", .kind = graph::ParamKind::real, .default_value = "0.01", .min = 1e-6,
                      .max = 1e3, .doc = "relative threshold at the bottom of the false-colour map"},
                     {.name = "map_high", .kind = graph::ParamKind::real, .default_value = "1", .min = 1e-6,
                      .max = 1e3, .doc = "relative threshold at the top of the false-colour map (log scale)"}},
      .roles = {graph::Role::threshold_map},
      .dumps = {{"tolerance", graph::DumpKind::aux, "e of Eq. 4 before the blend, on frames that evaluate the model"},
                {"threshold", graph::DumpKind::map, "ΔY / Y in false colour"}},
      .create = &graph::create_node<DctThreshold>,
      .check = &check_parameters};
  return descriptor;
}

}  // namespace r2m::perceptual
