// direct_light: direct illumination of every visible point, with shadow rays through Embree.
//
// Area lights are sampled by a fixed set of points on the emitters shared by every pixel and
// every frame (see direct_lighting.h for why), point, spot and directional lights by one
// shadow ray each; emitter samples are traced as 16-wide occlusion packets. Emission seen
// directly (the light itself) is added here too, so `radiance` is the whole direct image.
// With a threshold map on `threshold`, the emitter samples are a light tree of their own (the
// original lightcuts treat an area light so) and each pixel takes a lightcut over them that
// stops at threshold_share × its ΔY (the indirect light's cut takes the rest of the pixel's
// budget: the shares' squares should add to 1), so direct light costs less as qscale rises;
// the samples stay fixed, so soft shadows stay stable. Pixels the map does not cover sum every
// sample, as without a map.
// One task per 16x16 macroblock, like eye rays, so the work follows the encoder's grid.
// Under mpirun it renders by band: only the macroblock rows of Context::band() (README
// "Distributed runs").
//
// | parameter      | type    | default | range     | doc                                                   |
// |----------------|---------|---------|-----------|-------------------------------------------------------|
// | area_samples   | integer | 64      | 0..4096   | emitter samples shared by all pixels                   |
// | min_distance   | real    | 0.01    | 0..1      | distance clamp as a fraction of the scene diagonal     |
// | shadow_bias    | real    | 1e-4    | 0..0.1    | shadow-ray origin offset, fraction of the diagonal     |
// | threshold_share | real   | 0.6     | 0..1      | the share of the pixel's ΔY the area-light cut may take |
// | stopping       | choice  | cut_error | cut_error, worst_cluster | as cached_indirect's            |
// | error_scale    | real    | 1.3     | 0.1..100  | as cached_indirect's                                   |
// | looseness      | real    | 0.5     | 0..1      | as cached_indirect's                                   |
// | tile           | choice  | 4x4     | 4x4, 8x2, 16x1, 1x1 | pixels cut together (speed only)             |
//
// Inputs: accel (accel), gbuffer (gbuffer), threshold (threshold_map, optional).
// Outputs: radiance (radiance).
// Counters: shadow_rays, emitter_samples, and with a map mean_area_cut (samples per cut).
//
// Example:
//   direct: {type: direct_light, area_samples: 64, threshold_share: 0.6}
//   edges: [accel -> direct.accel, eye.gbuffer -> direct.gbuffer, reproject.map -> direct.threshold,
//           direct -> frame.direct]
#include "nodes/shade/direct_light.h"

#include <atomic>

#include <oneapi/tbb/blocked_range2d.h>
#include <oneapi/tbb/parallel_for.h>

#include "graph/node.h"
#include "nodes/accel/accel_payloads.h"
#include "nodes/camera/camera_payloads.h"
#include "nodes/image/image_payloads.h"
#include "nodes/light/light_tree.h"
#include "nodes/perceptual/perceptual_payloads.h"
#include "nodes/shade/direct_lighting.h"
#include "nodes/shade/frontier_memory.h"
#include "nodes/shade/indirect_lighting.h"
#include "nodes/shade/shading_outputs.h"

namespace r2m::shade {
namespace {

class DirectLight : public graph::Node {
 public:
  explicit DirectLight(const graph::NodeSetup& setup)
      : area_samples_(static_cast<int>(setup.parameters.integer("area_samples"))),
        min_distance_fraction_(static_cast<float>(setup.parameters.real("min_distance"))),
        bias_fraction_(static_cast<float>(setup.parameters.real("shadow_bias"))),
        threshold_share_(static_cast<float>(setup.parameters.real("threshold_share"))),
        stopping_(stopping_rule_named(setup.parameters.string("stopping"))),
        error_scale_(static_cast<float>(setup.parameters.real("error_scale"))),
        looseness_(static_cast<float>(setup.parameters.real("looseness"))),
        tile_(tile_named(setup.parameters.string("tile"))) {}

  void process(graph::Context& context) override {
    const auto accel = context.input<accel::AccelState>("accel");
    const auto gbuffer = context.input<camera::GBuffer>("gbuffer");
    // Emitter samples change only with the lights: reuse them while the accel's state keeps
    // the same light version.
    if (!samples_valid_ || accel->state().lights_version != samples_version_ ||
        accel->state().geometry_version != samples_geometry_) {
      emitter_samples_ = sample_emitters(accel->scene(), accel->state(), area_samples_);
      sample_tree_ = emitter_samples_.empty()
                         ? nullptr
                         : std::make_shared<const light::LightTree>(light::LightTree::build(emitter_samples_, {.seed = 0}));
      samples_version_ = accel->state().lights_version;
      samples_geometry_ = accel->state().geometry_version;
      samples_valid_ = true;
    }
    const scene::Scene& scene = accel->scene();
    const float diagonal = std::max(1e-6f, accel->scene().bounds(accel->state()).diagonal());
    DirectLightingOptions options;
    options.area_samples = area_samples_;
    options.min_distance = min_distance_fraction_ * diagonal;
    options.directional_distance = 4.0f * diagonal;
    const float offset = bias_fraction_ * diagonal;

    auto radiance = std::make_shared<image::RadianceImage>(gbuffer->width, gbuffer->height);
    // With a map, the area lights go to the lightcut below: here only emission and the other lights.
    const auto map = context.input<perceptual::ThresholdMap>("threshold");
    std::vector<float> thresholds = sample_tree_ ? pixel_thresholds_from(map.get(), *gbuffer) : std::vector<float>{};
    const bool cut = !thresholds.empty();
    const std::span<const light::Vpl> summed = cut ? std::span<const light::Vpl>{} : std::span<const light::Vpl>(emitter_samples_);
    std::atomic<std::uint64_t> shadow_rays{0};
    const graph::RowBand rows = context.band().clamped(gbuffer->height);
    const int macroblocks_x = (gbuffer->width + 15) / 16;
    const int first_row = rows.begin / 16;
    const int macroblocks_y = std::max(0, (rows.end + 15) / 16 - first_row);
    oneapi::tbb::parallel_for(0, macroblocks_x * macroblocks_y, [&](int macroblock) {
      const int x0 = (macroblock % macroblocks_x) * 16, y0 = (first_row + macroblock / macroblocks_x) * 16;
      std::uint64_t rays = 0;
      for (int y = y0; y < std::min(y0 + 16, gbuffer->height); ++y)
        for (int x = x0; x < std::min(x0 + 16, gbuffer->width); ++x) {
          const std::size_t i = static_cast<std::size_t>(y) * gbuffer->width + x;
          if (!gbuffer->hit(i)) continue;
          SurfacePoint point{gbuffer->position[i], gbuffer->shading_normal[i], gbuffer->albedo[i]};
          // A Blinn-Phong lobe where the eye sees the surface directly (through a mirror the
          // G-buffer holds another object's ids and the viewer is elsewhere: diffuse only).
          if (gbuffer->specular_bounces[i] == 0) {
            const scene::Object& object = scene.objects[gbuffer->object_id[i]];
            const scene::Material& material = scene.materials[object.mesh.triangle_materials[gbuffer->primitive_id[i]]];
            if (material.shininess > 0.0f || material.glossy != glm::vec3(0.0f)) {
              point.glossy = material.glossy;
              point.shininess = material.shininess;
              point.to_viewer = glm::normalize(gbuffer->camera.position - point.position);
            }
          }
          glm::vec3 reflected(0.0f);
          rays += direct_radiance(*accel, summed, point, options, offset, reflected);
          radiance->pixels[i] = reflected + gbuffer->emission[i];
        }
      shadow_rays += rays;
    });
    if (cut) {
      // Where the map holds no ΔY, no error: every sample (a threshold of 0 refines to all).
      for (float& t : thresholds) t = t >= 0.0f ? threshold_share_ * t : 0.0f;
      const light::LightcutOptions lightcut{.min_distance = options.min_distance,
                                            .max_cut = static_cast<std::uint32_t>(emitter_samples_.size()),
                                            .stopping = stopping_,
                                            .error_scale = error_scale_,
                                            .looseness = looseness_};
      const std::vector<float> guesses = frontiers_.guesses_for(*gbuffer);
      std::vector<float> ratios(gbuffer->pixel_count(), 0.0f);
      std::vector<float> cut_sizes(gbuffer->pixel_count(), 0.0f);
      // The emitted light seen directly is in `radiance` already; a relative rule would count
      // it, but no pixel here uses one.
      const ShadingStatistics statistics =
          lightcut_pixels({accel.get(), gbuffer.get(), sample_tree_.get(), lightcut, offset, thresholds, {},
                           context.band(), tile_, guesses, ratios},
                          radiance->pixels, cut_sizes);
      frontiers_.remember(gbuffer, std::move(ratios));
      shadow_rays += statistics.shadow_rays;
      context.counter("mean_area_cut", statistics.mean_cut_size());
    }
    context.counter("shadow_rays", static_cast<double>(shadow_rays.load()));
    context.counter("emitter_samples", static_cast<double>(emitter_samples_.size()));
    context.output<image::RadianceImage>("radiance", std::move(radiance));
  }

  // Each pixel from its own G-buffer entry and the shared emitter samples.
  bool renders_by_band() const override { return true; }

 private:
  int area_samples_;
  float min_distance_fraction_;
  float bias_fraction_;
  float threshold_share_;
  light::StoppingRule stopping_;
  float error_scale_;
  float looseness_;
  PixelLightcutInputs::Tile tile_;
  std::vector<light::Vpl> emitter_samples_;
  std::shared_ptr<const light::LightTree> sample_tree_;  // over emitter_samples_
  FrontierMemory frontiers_;
  bool samples_valid_ = false;
  std::uint64_t samples_version_ = 0;
  std::uint64_t samples_geometry_ = 0;
};

}  // namespace

const graph::NodeDescriptor& direct_light_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "direct_light",
      .doc = "direct illumination from area, point, spot and directional lights with shadow rays",
      .inputs = {graph::port<accel::AccelState>("accel", "the scene's acceleration structure at this frame"),
                 graph::port<camera::GBuffer>("gbuffer", "the visible points"),
                 graph::delayed_port<perceptual::ThresholdMap>(
                     "threshold", "per-pixel ΔY: the area lights are cut per pixel by a share of it; unconnected "
                     "or empty: every emitter sample",
                     "frame 0 has no map yet: every emitter sample")},
      .outputs = {graph::port<image::RadianceImage>("radiance", "direct radiance plus directly seen emission")},
      .parameters = {{.name = "area_samples", .kind = graph::ParamKind::integer, .default_value = "64", .min = 0,
                      .max = 4096, .doc = "emitter samples shared by all pixels"},
                     {.name = "min_distance", .kind = graph::ParamKind::real, .default_value = "0.01", .min = 0,
                      .max = 1, .doc = "distance clamp as a fraction of the scene diagonal"},
                     {.name = "shadow_bias", .kind = graph::ParamKind::real, .default_value = "1e-4", .min = 0,
                      .max = 0.1, .doc = "shadow-ray origin offset, fraction of the scene diagonal"},
                     {.name = "threshold_share", .kind = graph::ParamKind::real, .default_value = "0.6", .min = 0,
                      .max = 1, .doc = "the share of the pixel's ΔY the area-light cut may take"},
                     stopping_rule_parameter(),
                     error_scale_parameter(),
                     looseness_parameter(),
                     tile_parameter()},
      .create = &graph::create_node<DirectLight>};
  return descriptor;
}

}  // namespace r2m::shade
