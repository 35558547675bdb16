// direct_light: direct illumination of every visible point, with shadow rays through Embree.
//
// Area lights are sampled by a fixed set of points on the emitters shared by every pixel and
// every frame (see direct_lighting.h for why), point, spot and directional lights by one
// shadow ray each; emitter samples are traced as 16-wide occlusion packets. Emission seen
// directly (the light itself) is added here too, so `radiance` is the whole direct image.
// One task per 16x16 macroblock, like eye rays, so the work follows the encoder's grid.
// Under mpirun it renders by band: only the macroblock rows of Context::band() (README
// "Distributed runs").
//
// | parameter      | type    | default | range     | doc                                                   |
// |----------------|---------|---------|-----------|-------------------------------------------------------|
// | area_samples   | integer | 64      | 0..4096   | emitter samples shared by all pixels                   |
// | min_distance   | real    | 0.01    | 0..1      | distance clamp as a fraction of the scene diagonal     |
// | shadow_bias    | real    | 1e-4    | 0..0.1    | shadow-ray origin offset, fraction of the diagonal     |
//
// Inputs: accel (accel), gbuffer (gbuffer). Outputs: radiance (radiance).
// Counters: shadow_rays, emitter_samples.
//
// Example:
//   direct: {type: direct_light, area_samples: 64}
//   edges: [accel -> direct.accel, eye.gbuffer -> direct.gbuffer, direct -> frame.direct]
#include "nodes/shade/direct_light.h"

#include <atomic>

#include <oneapi/tbb/blocked_range2d.h>
#include <oneapi/tbb/parallel_for.h>

#include "graph/node.h"
#include "nodes/accel/accel_update.h"
#include "nodes/camera/eye_rays.h"
#include "nodes/image/images.h"
#include "nodes/shade/direct_lighting.h"

namespace r2m::shade {
namespace {

class DirectLight : public graph::Node {
 public:
  explicit DirectLight(const graph::NodeSetup& setup)
      : area_samples_(static_cast<int>(setup.parameters.integer("area_samples"))),
        min_distance_fraction_(static_cast<float>(setup.parameters.real("min_distance"))),
        bias_fraction_(static_cast<float>(setup.parameters.real("shadow_bias"))) {}

  void process(graph::Context& context) override {
    const auto accel = context.input<accel::AccelState>("accel");
    const auto gbuffer = context.input<camera::GBuffer>("gbuffer");
    // Emitter samples change only with the lights: reuse them while the accel's state keeps
    // the same light version.
    if (!samples_valid_ || accel->state().lights_version != samples_version_ ||
        accel->state().geometry_version != samples_geometry_) {
      emitter_samples_ = sample_emitters(accel->scene(), accel->state(), area_samples_);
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
          rays += direct_radiance(*accel, emitter_samples_, point, options, offset, reflected);
          radiance->pixels[i] = reflected + gbuffer->emission[i];
        }
      shadow_rays += rays;
    });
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
  std::vector<light::Vpl> emitter_samples_;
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
                 graph::port<camera::GBuffer>("gbuffer", "the visible points")},
      .outputs = {graph::port<image::RadianceImage>("radiance", "direct radiance plus directly seen emission")},
      .parameters = {{.name = "area_samples", .kind = graph::ParamKind::integer, .default_value = "64", .min = 0,
                      .max = 4096, .doc = "emitter samples shared by all pixels"},
                     {.name = "min_distance", .kind = graph::ParamKind::real, .default_value = "0.01", .min = 0,
                      .max = 1, .doc = "distance clamp as a fraction of the scene diagonal"},
                     {.name = "shadow_bias", .kind = graph::ParamKind::real, .default_value = "1e-4", .min = 0,
                      .max = 0.1, .doc = "shadow-ray origin offset, fraction of the scene diagonal"}},
      .create = &graph::create_node<DirectLight>};
  return descriptor;
}

}  // namespace r2m::shade
