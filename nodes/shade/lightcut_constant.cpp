// lightcut_constant: lightcuts (Walter et al. 2005) at a constant 2 %, the accuracy and speed
// reference for cached_indirect: one lightcut per pixel over the same anchor-VPL tree,
// refining the cluster with the worst error bound until the cut's error is below
// relative_threshold (2 %) of the pixel's running estimate, or at max_cut clusters. No cache,
// no threshold map.
//
// Stopping (light::StoppingRule): by default the cut stops when the root-sum-square of its
// clusters' bounds is below error_scale × the 2 % (`cut_error`; the bounds are that much looser
// than the errors they bound, and `looseness` lets the threshold grow where they are looser
// still): measured against brute force, the pixels' p99 of actual error / (2 % of Y) is
// 0.71-0.83 with at most 0.2 % of pixels beyond 2 % on the Cornell box and Sponza (see
// bench/lightcut_budget_bench). `worst_cluster` is Walter et al.'s rule (each bound below the
// 2 %), under which a third of the pixels end beyond 2 %, because the clusters' errors add up.
// The pixels of each 4x4 tile are cut together (shade::TileLightcut); the cut is chosen before
// its rays are traced, from the luminance a coarse traced cut estimates, refined while the
// chosen cut finds the pixel darker.
//
// "The pixel's estimate" is its whole luminance, as in Walter et al. (one tree over every
// light) and in the paper's reference ("2 % of the pixel's luminance value"): connect the
// direct light to `direct` so the rule counts it; unconnected, the 2 % are of the indirect
// light alone, a stricter reference than the paper's wherever direct light dominates.
//
// Dynamic-object VPLs (`dynamic_vpls`) are summed per pixel with shadow rays, exactly as
// cached_indirect does, so the two images differ only in how the tree's light is evaluated.
// Distances are clamped at min_distance × the scene diagonal, as in cached_indirect.
// Under mpirun it renders by band (README "Distributed runs").
//
// | parameter          | type    | default | range      | doc                                               |
// |--------------------|---------|---------|------------|---------------------------------------------------|
// | relative_threshold | real    | 0.02    | 0..1       | stop below this fraction of the running estimate  |
// | stopping           | choice  | cut_error | cut_error, worst_cluster | the cut's error, or each cluster's (Walter) |
// | error_scale        | real    | 1.3     | 0.1..100   | how much looser than the error the bounds are     |
// | looseness          | real    | 0.5     | 0..1       | the threshold grows where bounds are looser still |
// | tile               | choice  | 4x4     | 4x4, 8x2, 16x1, 1x1 | pixels cut together (speed only, same image) |
// | max_cut            | integer | 1000    | 1..1000000 | most clusters in one cut                          |
// | min_distance       | real    | 0.01    | 0..1       | distance clamp, fraction of the scene diagonal    |
// | shadow_bias        | real    | 1e-4    | 0..0.1     | ray origin offset, fraction of the scene diagonal |
//
// Inputs: accel (accel), gbuffer (gbuffer), tree (light_tree), dynamic_vpls (dynamic_vpls,
// optional), direct (radiance, optional). Outputs: radiance (radiance).
// Counters: mean_cut_size, max_cut_size, shadow_rays; frame statistic mean_cut_size.
// Dumps: `--dump aux` cutsize and threshold PFMs, `--dump maps` cutsize PNG.
//
// Example:
//   indirect: {type: lightcut_constant, relative_threshold: 0.02, max_cut: 1000}
//   edges: [accel -> indirect.accel, eye.gbuffer -> indirect.gbuffer, tree.tree -> indirect.tree,
//           direct.radiance -> indirect.direct, indirect.radiance -> frame.indirect]
#include "nodes/shade/lightcut_constant.h"

#include "graph/node.h"
#include "nodes/accel/accel_payloads.h"
#include "nodes/camera/camera_payloads.h"
#include "nodes/image/image_payloads.h"
#include "nodes/light/light_payloads.h"
#include "nodes/shade/frontier_memory.h"
#include "nodes/shade/shading_outputs.h"

namespace r2m::shade {
namespace {

class LightcutConstant : public graph::Node {
 public:
  explicit LightcutConstant(const graph::NodeSetup& setup)
      : relative_threshold_(static_cast<float>(setup.parameters.real("relative_threshold"))),
        stopping_(stopping_rule_named(setup.parameters.string("stopping"))),
        error_scale_(static_cast<float>(setup.parameters.real("error_scale"))),
        looseness_(static_cast<float>(setup.parameters.real("looseness"))),
        tile_(tile_named(setup.parameters.string("tile"))),
        max_cut_(static_cast<std::uint32_t>(setup.parameters.integer("max_cut"))),
        min_distance_fraction_(static_cast<float>(setup.parameters.real("min_distance"))),
        bias_fraction_(static_cast<float>(setup.parameters.real("shadow_bias"))) {}

  void process(graph::Context& context) override {
    const auto accel = context.input<accel::AccelState>("accel");
    const auto gbuffer = context.input<camera::GBuffer>("gbuffer");
    const auto tree = context.input<light::LightTree>("tree");
    const auto dynamic = context.input<light::DynamicVpls>("dynamic_vpls");
    const auto direct = context.input<image::RadianceImage>("direct");
    const float diagonal = scene_diagonal(*accel);
    const light::LightcutOptions options{.min_distance = min_distance_fraction_ * diagonal,
                                         .relative_threshold = relative_threshold_,
                                         .max_cut = max_cut_,
                                         .stopping = stopping_,
                                         .error_scale = error_scale_,
                                    .looseness = looseness_};
    const float offset = bias_fraction_ * diagonal;
    auto radiance = std::make_shared<image::RadianceImage>(gbuffer->width, gbuffer->height);
    std::vector<float> cut_sizes(gbuffer->pixel_count(), 0.0f);
    const std::span<const glm::vec3> direct_pixels = direct_radiance_of(direct.get(), *gbuffer);
    // Dynamic-object VPLs first: their light is part of the pixel the 2 % are taken of.
    const std::uint64_t dynamic_rays =
        add_dynamic_vpls(*accel, *gbuffer, dynamic.get(), options.min_distance, offset, radiance->pixels,
                         context.band());
    ShadingStatistics statistics;
    if (tree && !tree->empty()) {
      const std::vector<float> guesses = frontiers_.guesses_for(*gbuffer);
      std::vector<float> ratios(gbuffer->pixel_count(), 0.0f);
      statistics = lightcut_pixels({accel.get(), gbuffer.get(), tree.get(), options, offset, {}, direct_pixels,
                                    context.band(), tile_, guesses, ratios},
                                   radiance->pixels, cut_sizes);
      frontiers_.remember(gbuffer, std::move(ratios));
    }
    const std::vector<float> steering =
        context.dump_wanted(graph::DumpKind::aux, "threshold")
            ? steering_thresholds({}, radiance->pixels, direct_pixels, relative_threshold_)
            : std::vector<float>{};
    publish_cut_statistics(context, statistics, dynamic_rays, *gbuffer, cut_sizes, steering,
                           static_cast<float>(max_cut_));
    context.output<image::RadianceImage>("radiance", std::move(radiance));
  }

  // A cut per pixel from that pixel's G-buffer entry and direct radiance alone.
  bool renders_by_band() const override { return true; }

 private:
  float relative_threshold_;
  light::StoppingRule stopping_;
  float error_scale_;
  float looseness_;
  PixelLightcutInputs::Tile tile_;
  std::uint32_t max_cut_;
  float min_distance_fraction_;
  float bias_fraction_;
  FrontierMemory frontiers_;  // where the cuts ended, to start the next frame's search there
};

}  // namespace

const graph::NodeDescriptor& lightcut_constant_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "lightcut_constant",
      .doc = "reference: lightcuts per pixel, the cut's error held below 2 % of the pixel's luminance",
      .inputs = {graph::port<accel::AccelState>("accel", "the scene's acceleration structure (shadow rays)"),
                 graph::port<camera::GBuffer>("gbuffer", "the visible points"),
                 graph::port<light::LightTree>("tree", "the light tree over the anchor VPLs"),
                 graph::optional_port<light::DynamicVpls>(
                     "dynamic_vpls", "VPLs on dynamic objects, summed per pixel"),
                 graph::optional_port<image::RadianceImage>(
                     "direct", "direct radiance: counted in the pixel luminance the 2 % are taken of")},
      .outputs = {graph::port<image::RadianceImage>("radiance", "indirect radiance")},
      .parameters = {{.name = "relative_threshold", .kind = graph::ParamKind::real, .default_value = "0.02",
                      .min = 0, .max = 1, .doc = "stop below this fraction of the running estimate"},
                     stopping_rule_parameter(),
                     error_scale_parameter(),
                     looseness_parameter(),
                     tile_parameter(),
                     {.name = "max_cut", .kind = graph::ParamKind::integer, .default_value = "1000", .min = 1,
                      .max = 1000000, .doc = "most clusters in one cut"},
                     {.name = "min_distance", .kind = graph::ParamKind::real, .default_value = "0.01", .min = 0,
                      .max = 1, .doc = "distance clamp as a fraction of the scene diagonal"},
                     {.name = "shadow_bias", .kind = graph::ParamKind::real, .default_value = "1e-4", .min = 0,
                      .max = 0.1, .doc = "ray origin offset, fraction of the scene diagonal"}},
      .roles = {graph::Role::lightcut_shader},
      .dumps = cut_dumps(),
      .create = &graph::create_node<LightcutConstant>};
  return descriptor;
}

}  // namespace r2m::shade
