// cached_indirect: indirect light from the anchor-VPL light tree at every visible point, by
// lightcuts steered by the perceptual threshold map (ALGORITHMS.md §3.2, §4; paper §3).
//
// strategy irradiance_cache (default): Ward's irradiance cache in world space (see
// irradiance_cache.h): records store irradiance, a pixel's indirect radiance is its own
// albedo/π × the interpolated irradiance, so textures and edges stay sharp. Each record's
// lightcut stops at the Gaussian-weighted mean ΔY of the threshold map over its image
// footprint (converted to irradiance by π/albedo). Records are kept across frames while the
// light tree's content version and the accel's geometry version stay the same (a static
// scene, whatever the camera does); otherwise the cache is rebuilt.
// strategy per_pixel: one lightcut per pixel, stopping at that pixel's ΔY; the pixels of each
// 4x4 tile are cut together (shade::TileLightcut), starting from where the previous frame's
// cuts ended along the motion.
// Where the threshold map does not hold, or the `threshold` input is unconnected or empty,
// the relative rule applies: stop when the worst cluster bound is below relative_threshold ×
// the running estimate (the 2 % rule of the original lightcuts). "Below ΔY" means the cut's
// error (root-sum-square of its bounds, `stopping: cut_error`, against error_scale × ΔY, the
// bounds being that much looser than the errors they bound, and more where they are looser
// still: `looseness`) unless `stopping: worst_cluster` asks for Walter's per-cluster rule (see
// lightcut.h and tile_lightcut.h). The defaults spend the budget: the pixels' p99 of actual
// error / ΔY is 0.7 - 1.0 with at most 1 % over ΔY (bench/lightcut_budget_bench). With `direct` connected, the
// per_pixel strategy takes that estimate over the whole pixel (direct light included, as the
// map's own 2 % floor does); a cache record has no single pixel and keeps its own estimate.
// A cut never exceeds max_cut.
// Under mpirun, per_pixel renders by band; the irradiance cache is computed whole on every
// process, as its record placement depends on the whole frame (README "Distributed runs").
//
// VPLs on dynamic objects (`dynamic_vpls`) are not in the tree, whose topology is fixed: the
// cache and the relative rule sum them per pixel as plain instant radiosity, each with its
// shadow ray (16-wide Embree packets); per_pixel under a map cuts a small tree of their own
// each frame with at most dynamic_share of ΔY, the anchors' cut taking what it left.
// Bias control: distances are clamped at min_distance × the scene diagonal (the geometry term
// G = cos θ_light / max(d², d_min²)), for tree, cache and dynamic VPLs alike. With
// `compensation` rays per pixel, the light the clamp takes comes back by path tracing
// (compensate_clamp, indirect_lighting.h: a lightcut of the tree at each hit), so that d_min
// can be wide enough to remove the corner blotches of VPLs without darkening the corners; the
// cuts' bounds are those of the clamped term they approximate, unchanged.
//
// | parameter          | type    | default         | range                     | doc                                                |
// |--------------------|---------|-----------------|---------------------------|----------------------------------------------------|
// | strategy           | choice  | irradiance_cache| irradiance_cache, per_pixel | cache records, or a lightcut per pixel          |
// | max_cut            | integer | 1000            | 1..1000000                | most clusters in one cut                           |
// | relative_threshold | real    | 0.02            | 0..1                      | the relative rule where no threshold holds         |
// | stopping           | choice  | cut_error       | cut_error, worst_cluster  | the cut's error below ΔY, or each cluster's        |
// | error_scale        | real    | 1.3             | 0.1..100                  | how much looser than the error the bounds are      |
// | looseness          | real    | 0.5             | 0..1                      | ΔY grows where the bounds are looser still         |
// | tile               | choice  | 4x4             | 4x4, 8x2, 16x1, 1x1       | pixels cut together (speed only, same image)       |
// | threshold_share    | real    | 1               | 0..1                      | share of ΔY for these cuts (direct takes the rest) |
// | dynamic_share      | real    | 0.2             | 0..1                      | per_pixel: most of ΔY the dynamic VPLs' cut takes  |
// | min_distance       | real    | 0.01            | 0..1                      | distance clamp, fraction of the scene diagonal     |
// | shadow_bias        | real    | 1e-4            | 0..0.1                    | ray origin offset, fraction of the scene diagonal  |
// | accuracy           | real    | 0.1             | 0.01..2                   | Ward's a: record validity (smaller: more records)  |
// | min_spacing        | real    | 2               | 0.5..256                  | smallest record radius a·R_i, pixels               |
// | max_spacing        | real    | 32              | 1..1024                   | largest record radius a·R_i, pixels                |
// | hemisphere_rays    | integer | 64              | 16..1024                  | rays per record for the harmonic mean distance     |
// | reuse              | boolean | true            |                           | keep records / pixels across frames while correct  |
// | compensation       | integer | 0               | 0..4096                   | bias-compensation rays per pixel (0: clamp only)   |
// | area_samples       | integer | 64              | 1..4096                   | emitter samples for the compensation's direct light|
//
// Inputs: accel (accel), gbuffer (gbuffer), tree (light_tree), threshold (threshold_map,
// optional), dynamic_vpls (dynamic_vpls, optional), direct (radiance, optional).
// Outputs: radiance (radiance).
// Counters: mean_cut_size, max_cut_size (over the records in view, or the pixels), shadow_rays,
// compensation_rays,
// and for the cache records_new, records_reused, records, hemisphere_rays. Frame statistic
// mean_cut_size. Dumps: `--dump aux` cutsize and threshold PFMs, `--dump maps` cutsize PNG.
//
// Example:
//   indirect: {type: cached_indirect, strategy: irradiance_cache, max_cut: 1000, accuracy: 0.1}
//   edges: [accel -> indirect.accel, eye.gbuffer -> indirect.gbuffer, tree.tree -> indirect.tree,
//           reproject.map -> indirect.threshold, indirect.radiance -> frame.indirect]
#include "nodes/shade/cached_indirect.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "graph/node.h"
#include "nodes/accel/accel_payloads.h"
#include "nodes/camera/camera_payloads.h"
#include "nodes/image/image_payloads.h"
#include "nodes/light/light_payloads.h"
#include "nodes/shade/direct_lighting.h"
#include "nodes/shade/frontier_memory.h"
#include "nodes/shade/irradiance_cache.h"
#include "nodes/shade/pixel_reuse.h"
#include "nodes/shade/shading_outputs.h"

namespace r2m::shade {
namespace {

class CachedIndirect : public graph::Node {
 public:
  explicit CachedIndirect(const graph::NodeSetup& setup)
      : per_pixel_(setup.parameters.string("strategy") == "per_pixel"),
        max_cut_(static_cast<std::uint32_t>(setup.parameters.integer("max_cut"))),
        relative_threshold_(static_cast<float>(setup.parameters.real("relative_threshold"))),
        stopping_(stopping_rule_named(setup.parameters.string("stopping"))),
        error_scale_(static_cast<float>(setup.parameters.real("error_scale"))),
        looseness_(static_cast<float>(setup.parameters.real("looseness"))),
        tile_(tile_named(setup.parameters.string("tile"))),
        threshold_share_(static_cast<float>(setup.parameters.real("threshold_share"))),
        dynamic_share_(static_cast<float>(setup.parameters.real("dynamic_share"))),
        min_distance_fraction_(static_cast<float>(setup.parameters.real("min_distance"))),
        bias_fraction_(static_cast<float>(setup.parameters.real("shadow_bias"))),
        reuse_(setup.parameters.boolean("reuse")),
        compensation_(static_cast<int>(setup.parameters.integer("compensation"))),
        area_samples_(static_cast<int>(setup.parameters.integer("area_samples"))),
        cache_(IrradianceCacheOptions{
            .accuracy = static_cast<float>(setup.parameters.real("accuracy")),
            .min_spacing = static_cast<float>(setup.parameters.real("min_spacing")),
            .max_spacing = static_cast<float>(setup.parameters.real("max_spacing")),
            .hemisphere_rays = static_cast<int>(setup.parameters.integer("hemisphere_rays"))}) {}

  void process(graph::Context& context) override {
    const auto accel = context.input<accel::AccelState>("accel");
    const auto gbuffer = context.input<camera::GBuffer>("gbuffer");
    const auto tree = context.input<light::LightTree>("tree");
    const auto map = context.input<perceptual::ThresholdMap>("threshold");
    const auto dynamic = context.input<light::DynamicVpls>("dynamic_vpls");
    const auto direct = context.input<image::RadianceImage>("direct");

    const float diagonal = scene_diagonal(*accel);
    light::LightcutOptions lightcut{.min_distance = min_distance_fraction_ * diagonal,
                                    .relative_threshold = relative_threshold_,
                                    .max_cut = max_cut_,
                                    .stopping = stopping_,
                                    .error_scale = error_scale_,
                                    .looseness = looseness_};
    const float offset = bias_fraction_ * diagonal;
    const std::vector<float> thresholds = pixel_thresholds_from(map.get(), *gbuffer);
    // The cuts get this node's share of each ΔY (direct light may take the rest); the dumps
    // keep the whole ΔY, the pixel's budget that every error is measured against.
    std::vector<float> shared = thresholds;
    for (float& t : shared)
      if (t >= 0.0f) t *= threshold_share_;

    auto radiance = std::make_shared<image::RadianceImage>(gbuffer->width, gbuffer->height);
    std::vector<float> cut_sizes(gbuffer->pixel_count(), 0.0f);
    const std::span<const glm::vec3> direct_pixels = direct_radiance_of(direct.get(), *gbuffer);
    // Dynamic-object VPLs first: their light is part of the pixel a relative rule counts.
    // Per pixel under a map they are cut too, from a tree of their own, with at most a share of
    // each ΔY; the tree's cuts take what that cut left (ΔY² − its error², the cuts' errors
    // adding as a root-sum-square), so a dynamic cut refined to its single lights costs the
    // anchors nothing. Pixels under the relative rule take every dynamic VPL (a ΔY of 0).
    std::uint64_t dynamic_rays = 0;
    const bool cut_dynamic = per_pixel_ && dynamic_share_ > 0.0f && dynamic && !dynamic->lights.empty();
    if (cut_dynamic) {
      const light::LightTree dynamic_tree = light::LightTree::build(dynamic->lights, {.seed = 0});
      std::vector<float> dynamic_thresholds = shared;
      dynamic_thresholds.resize(gbuffer->pixel_count(), -1.0f);
      for (float& t : dynamic_thresholds) t = t >= 0.0f ? t * dynamic_share_ : 0.0f;
      light::LightcutOptions dynamic_cut = lightcut;
      dynamic_cut.max_cut = dynamic_tree.light_count();
      std::vector<float> dynamic_cut_sizes(gbuffer->pixel_count(), 0.0f);
      std::vector<float> dynamic_error(gbuffer->pixel_count(), 0.0f);
      PixelLightcutInputs inputs{accel.get(), gbuffer.get(), &dynamic_tree, dynamic_cut, offset,
                                 dynamic_thresholds, {}, context.band(), tile_};
      inputs.meets = dynamic_error;
      dynamic_rays = lightcut_pixels(inputs, radiance->pixels, dynamic_cut_sizes).shadow_rays;
      for (std::size_t i = 0; i < shared.size(); ++i)
        if (shared[i] >= 0.0f) {
          const float spent = std::clamp(dynamic_error[i], 0.0f, shared[i]);
          shared[i] = std::sqrt(std::max(0.0f, shared[i] * shared[i] - spent * spent));
        }
    } else {
      dynamic_rays = add_dynamic_vpls(*accel, *gbuffer, dynamic.get(), lightcut.min_distance, offset,
                                      radiance->pixels, context.band());
    }
    ShadingStatistics published;
    if (tree && !tree->empty()) {
      if (per_pixel_) {
        const std::vector<float> guesses = frontiers_.guesses_for(*gbuffer);
        // Pixels not cut this frame (reused) pass their guess on.
        std::vector<float> ratios = guesses;
        ratios.resize(gbuffer->pixel_count(), 0.0f);
        const std::uint64_t light_version = context.input_version("tree");
        const std::uint64_t geometry_version = accel->state().geometry_version;
        // Under a band split, a pixel's kept result is its previous band owner's, and bands move
        // between frames: one process would reuse what another shades afresh, and the video would
        // depend on the split. So reuse only when this process shades the whole frame.
        const bool whole_frame = context.band().clamped(gbuffer->height) == graph::RowBand{0, gbuffer->height};
        const std::vector<std::uint8_t> reused =
            reuse_ && whole_frame ? kept_.reusable(*gbuffer, light_version, geometry_version, shared, context.band())
                                  : std::vector<std::uint8_t>{};
        std::vector<glm::vec3> before = radiance->pixels;
        PixelLightcutInputs inputs{accel.get(), gbuffer.get(), tree.get(), lightcut, offset, shared,
                                   direct_pixels, context.band(), tile_, guesses, ratios};
        inputs.skip = reused;
        std::vector<float> meets(gbuffer->pixel_count(), -1.0f);
        inputs.meets = meets;
        published = lightcut_pixels(inputs, radiance->pixels, cut_sizes);
        kept_.apply(reused, radiance->pixels, cut_sizes);
        context.counter("pixels_reused", static_cast<double>(std::count(reused.begin(), reused.end(), 1)));
        for (std::size_t i = 0; i < before.size(); ++i) before[i] = radiance->pixels[i] - before[i];
        kept_.keep(gbuffer, light_version, geometry_version, shared, meets, reused, std::move(before), cut_sizes,
                   context.band());
        frontiers_.remember(gbuffer, std::move(ratios));
      } else {
        published = shade_cached(context, *accel, *gbuffer, *tree, lightcut, offset, shared, radiance->pixels,
                                 cut_sizes);
      }
    }

    std::uint64_t compensation_rays = 0;
    if (compensation_ > 0) {
      const LightArrays outside_tree = dynamic ? light_arrays_of(dynamic->lights) : LightArrays{};
      const std::vector<light::Vpl> emitter_samples = sample_emitters(accel->scene(), accel->state(), area_samples_);
      compensation_rays = compensate_clamp({accel.get(), gbuffer.get(), &outside_tree, tree.get(), lightcut,
                                            emitter_samples, lightcut.min_distance, offset, compensation_,
                                            context.band()},
                                           radiance->pixels);
    }
    context.counter("compensation_rays", static_cast<double>(compensation_rays));

    const std::vector<float> steering =
        context.dump_wanted(graph::DumpKind::aux, "threshold")
            ? steering_thresholds(thresholds, radiance->pixels, direct_pixels, relative_threshold_)
            : std::vector<float>{};
    publish_cut_statistics(context, published, dynamic_rays, *gbuffer, cut_sizes, steering,
                           static_cast<float>(max_cut_));
    context.output<image::RadianceImage>("radiance", std::move(radiance));
  }

  // Per pixel, a pixel's cut reads only its own G-buffer entry, threshold and direct light.
  // The cache's records are not: where one is placed depends on the records of the whole
  // frame and of earlier frames, so a band would place them differently; every process then
  // computes the whole frame.
  bool renders_by_band() const override { return per_pixel_; }

 private:
  ShadingStatistics shade_cached(graph::Context& context, const accel::AccelState& accel,
                                 const camera::GBuffer& gbuffer, const light::LightTree& tree,
                                 const light::LightcutOptions& lightcut, float offset,
                                 const std::vector<float>& thresholds, std::span<glm::vec3> radiance,
                                 std::span<float> cut_sizes) {
    // Records stay valid while nothing that lights or occludes them changed.
    const std::uint64_t tree_version = context.input_version("tree");
    const bool keep = reuse_ && cache_valid_ && tree_version == tree_version_ &&
                      accel.state().geometry_version == geometry_version_ && &accel.scene() == scene_;
    IrradianceCacheOptions options = cache_.options();
    options.ray_offset = offset;
    options.lightcut = lightcut;
    if (!keep) cache_ = IrradianceCache(options);
    std::vector<glm::vec3> irradiance(gbuffer.pixel_count());
    const CacheFrameStatistics statistics = cache_.shade(accel, gbuffer, tree, thresholds, keep, irradiance, cut_sizes);
    cache_valid_ = true;
    tree_version_ = tree_version;
    geometry_version_ = accel.state().geometry_version;
    scene_ = &accel.scene();
    for (std::size_t i = 0; i < irradiance.size(); ++i)
      radiance[i] += gbuffer.albedo[i] * std::numbers::inv_pi_v<float> * irradiance[i];
    context.counter("records_new", static_cast<double>(statistics.records_new));
    context.counter("records_reused", static_cast<double>(statistics.records_reused));
    context.counter("records", static_cast<double>(statistics.records_total));
    context.counter("hemisphere_rays", static_cast<double>(statistics.hemisphere_rays));
    ShadingStatistics published = statistics.in_view;
    published.shadow_rays = statistics.lightcuts.shadow_rays;
    return published;
  }

  bool per_pixel_;
  std::uint32_t max_cut_;
  float relative_threshold_;
  light::StoppingRule stopping_;
  float error_scale_;
  float looseness_;
  PixelLightcutInputs::Tile tile_;
  float threshold_share_;
  float dynamic_share_;
  float min_distance_fraction_;
  float bias_fraction_;
  bool reuse_;
  int compensation_;
  int area_samples_;
  IrradianceCache cache_;
  FrontierMemory frontiers_;  // where the per-pixel cuts ended, to start the next frame's there
  PixelReuse kept_;           // the per-pixel results, for pixels whose light cannot have changed
  bool cache_valid_ = false;
  std::uint64_t tree_version_ = 0;
  std::uint64_t geometry_version_ = 0;
  const scene::Scene* scene_ = nullptr;
};

}  // namespace

const graph::NodeDescriptor& cached_indirect_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "cached_indirect",
      .doc = "indirect light from the VPL light tree by threshold-steered lightcuts, irradiance-cached or per pixel",
      .inputs = {graph::port<accel::AccelState>("accel", "the scene's acceleration structure (shadow rays)"),
                 graph::port<camera::GBuffer>("gbuffer", "the visible points"),
                 graph::port<light::LightTree>("tree", "the light tree over the anchor VPLs"),
                 // Accepts a back-edge: the quantization-dependent strategy feeds the map computed
                 // after frame t straight into frame t+1, without reprojection.
                 graph::delayed_port<perceptual::ThresholdMap>(
                     "threshold", "per-pixel ΔY that stops the cuts; unconnected or empty: the relative rule",
                     "frame 0 has no map yet: the relative rule everywhere"),
                 graph::optional_port<light::DynamicVpls>(
                     "dynamic_vpls", "VPLs on dynamic objects, summed per pixel"),
                 graph::optional_port<image::RadianceImage>(
                     "direct", "direct radiance: counted in the pixel luminance of the relative rule (per_pixel)")},
      .outputs = {graph::port<image::RadianceImage>("radiance", "indirect radiance")},
      .parameters =
          {{.name = "strategy", .kind = graph::ParamKind::choice, .default_value = "irradiance_cache",
            .choices = {"irradiance_cache", "per_pixel"}, .doc = "cache records, or a lightcut per pixel"},
           {.name = "max_cut", .kind = graph::ParamKind::integer, .default_value = "1000", .min = 1, .max = 1000000,
            .doc = "most clusters in one cut"},
           {.name = "relative_threshold", .kind = graph::ParamKind::real, .default_value = "0.02", .min = 0, .max = 1,
            .doc = "the relative stopping rule where no threshold holds"},
           stopping_rule_parameter(),
           error_scale_parameter(),
           looseness_parameter(),
           tile_parameter(),
           {.name = "threshold_share", .kind = graph::ParamKind::real, .default_value = "1", .min = 0, .max = 1,
            .doc = "the share of the pixel's ΔY this node's cuts may take (direct_light may take the rest)"},
           {.name = "dynamic_share", .kind = graph::ParamKind::real, .default_value = "0.2", .min = 0, .max = 1,
            .doc = "per_pixel: most of ΔY a cut of the dynamic-object VPLs may take (0: all at every pixel)"},
           {.name = "min_distance", .kind = graph::ParamKind::real, .default_value = "0.01", .min = 0, .max = 1,
            .doc = "distance clamp as a fraction of the scene diagonal"},
           {.name = "shadow_bias", .kind = graph::ParamKind::real, .default_value = "1e-4", .min = 0, .max = 0.1,
            .doc = "ray origin offset, fraction of the scene diagonal"},
           {.name = "accuracy", .kind = graph::ParamKind::real, .default_value = "0.1", .min = 0.01, .max = 2,
            .doc = "Ward's a: record validity (smaller: more records)"},
           {.name = "min_spacing", .kind = graph::ParamKind::real, .default_value = "2", .min = 0.5, .max = 256,
            .doc = "smallest record radius a*R_i, pixels"},
           {.name = "max_spacing", .kind = graph::ParamKind::real, .default_value = "32", .min = 1, .max = 1024,
            .doc = "largest record radius a*R_i, pixels (also the coarsest placement stride)"},
           {.name = "hemisphere_rays", .kind = graph::ParamKind::integer, .default_value = "64", .min = 16,
            .max = 1024, .doc = "rays per record for the harmonic mean distance"},
           {.name = "reuse", .kind = graph::ParamKind::boolean, .default_value = "true",
            .doc = "keep records across frames while geometry and lighting are unchanged"},
           {.name = "compensation", .kind = graph::ParamKind::integer, .default_value = "0", .min = 0, .max = 4096,
            .doc = "bias-compensation rays per pixel: the energy the clamp takes, path traced (0: off)"},
           {.name = "area_samples", .kind = graph::ParamKind::integer, .default_value = "64", .min = 1, .max = 4096,
            .doc = "emitter samples for the compensation's direct light, as direct_light's"}},
      .roles = {graph::Role::lightcut_shader},
      .dumps = cut_dumps(),
      .create = &graph::create_node<CachedIndirect>,
      .check = [](const graph::NodeSetup& setup, std::vector<graph::ParameterProblem>& problems) {
        if (setup.parameters.real("min_spacing") > setup.parameters.real("max_spacing"))
          problems.push_back({"min_spacing", "min_spacing exceeds max_spacing"});
      }};
  return descriptor;
}

}  // namespace r2m::shade
