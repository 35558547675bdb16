// brute_force: the ground truth for lightcut error: every VPL of the light tree at every
// pixel, each with its own shadow ray (16-wide Embree occlusion packets), summed in light
// order in double, which is exactly the sum a lightcut approximates. Dynamic-object VPLs are
// added the same way. Distances are clamped at min_distance × the scene diagonal, as in the
// lightcut shaders. Slow by design: pixels × VPLs shadow rays. Under mpirun it renders by
// band (README "Distributed runs").
//
// Bias compensation (Kollig and Keller 2004), off by default. The clamp takes from every VPL
// closer than d_min the share 1 − d²/d_min² of its light: the energy that would otherwise
// come as bright blotches in corners. With `compensation` rays per pixel that energy comes
// back, by path tracing instead of from the VPLs: cosine-distributed rays from the visible
// point, no longer than d_min (beyond it nothing was clamped), and at each surface y they find,
// the light y reflects (its direct light from the same emitter samples as direct_light and
// every VPL, clamped) times the share the clamp took, 1 − d²/d_min². What it still lacks: the
// clamp at y itself (one level, not recursive); what it adds: the light at y carries all the
// VPLs' bounces, so the compensated paths may have one bounce more than photon_trace's
// `bounces`. Its noise grows with d_min against the corners.
//
// | parameter    | type    | default | range   | doc                                                  |
// |--------------|---------|---------|---------|------------------------------------------------------|
// | min_distance | real    | 0.01    | 0..1    | distance clamp, fraction of the scene diagonal       |
// | shadow_bias  | real    | 1e-4    | 0..0.1  | ray origin offset, fraction of the scene diagonal    |
// | compensation | integer | 0       | 0..4096 | bias-compensation rays per pixel (0: the clamp only) |
// | area_samples | integer | 64      | 1..4096 | emitter samples for the compensation's direct light  |
//
// Inputs: accel (accel), gbuffer (gbuffer), tree (light_tree), dynamic_vpls (dynamic_vpls,
// optional). Outputs: radiance (radiance).
// Counters: mean_cut_size (the VPL count), max_cut_size, shadow_rays, compensation_rays; frame statistic
// mean_cut_size.
//
// Example:
//   indirect: {type: brute_force, min_distance: 0.01}
//   edges: [accel -> indirect.accel, eye.gbuffer -> indirect.gbuffer, tree.tree -> indirect.tree,
//           indirect.radiance -> frame.indirect]
#include "nodes/shade/brute_force.h"

#include "graph/node.h"
#include "nodes/accel/accel_payloads.h"
#include "nodes/camera/camera_payloads.h"
#include "nodes/image/image_payloads.h"
#include "nodes/light/light_payloads.h"
#include "nodes/shade/direct_lighting.h"
#include "nodes/shade/shading_outputs.h"

namespace r2m::shade {
namespace {

class BruteForce : public graph::Node {
 public:
  explicit BruteForce(const graph::NodeSetup& setup)
      : min_distance_fraction_(static_cast<float>(setup.parameters.real("min_distance"))),
        bias_fraction_(static_cast<float>(setup.parameters.real("shadow_bias"))),
        compensation_(static_cast<int>(setup.parameters.integer("compensation"))),
        area_samples_(static_cast<int>(setup.parameters.integer("area_samples"))) {}

  void process(graph::Context& context) override {
    const auto accel = context.input<accel::AccelState>("accel");
    const auto gbuffer = context.input<camera::GBuffer>("gbuffer");
    const auto tree = context.input<light::LightTree>("tree");
    const auto dynamic = context.input<light::DynamicVpls>("dynamic_vpls");
    const float diagonal = scene_diagonal(*accel);
    const float min_distance = min_distance_fraction_ * diagonal;
    const float offset = bias_fraction_ * diagonal;
    auto radiance = std::make_shared<image::RadianceImage>(gbuffer->width, gbuffer->height);
    ShadingStatistics statistics;
    if (tree && !tree->empty())
      statistics = all_lights_pixels(*accel, *gbuffer, light_arrays_of(*tree), min_distance, offset, radiance->pixels,
                                     context.band());
    const std::uint64_t dynamic_rays =
        add_dynamic_vpls(*accel, *gbuffer, dynamic.get(), min_distance, offset, radiance->pixels, context.band());
    std::uint64_t compensation_rays = 0;
    if (compensation_ > 0) {
      // The VPLs all light the hits: the anchors of the tree and the dynamic ones alike.
      LightArrays lights = tree && !tree->empty() ? light_arrays_of(*tree) : LightArrays{};
      if (dynamic) {
        const LightArrays more = light_arrays_of(dynamic->lights);
        lights.emitters.insert(lights.emitters.end(), more.emitters.begin(), more.emitters.end());
        lights.intensities.insert(lights.intensities.end(), more.intensities.begin(), more.intensities.end());
      }
      const std::vector<light::Vpl> emitter_samples =
          sample_emitters(accel->scene(), accel->state(), area_samples_);
      compensation_rays = compensate_clamp({accel.get(), gbuffer.get(), &lights, nullptr, {}, emitter_samples,
                                            min_distance, offset, compensation_, context.band()},
                                           radiance->pixels);
    }
    context.counter("compensation_rays", static_cast<double>(compensation_rays));
    context.counter("mean_cut_size", statistics.mean_cut_size());
    context.counter("max_cut_size", statistics.max_cut_size);
    context.counter("shadow_rays", static_cast<double>(statistics.shadow_rays + dynamic_rays));
    context.frame_stat("mean_cut_size", statistics.mean_cut_size());
    context.output<image::RadianceImage>("radiance", std::move(radiance));
  }

  // Every pixel from its own G-buffer entry and the whole tree.
  bool renders_by_band() const override { return true; }

 private:
  float min_distance_fraction_;
  float bias_fraction_;
  int compensation_;
  int area_samples_;
};

}  // namespace

const graph::NodeDescriptor& brute_force_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "brute_force",
      .doc = "ground truth: every VPL at every pixel with its own shadow ray",
      .inputs = {graph::port<accel::AccelState>("accel", "the scene's acceleration structure (shadow rays)"),
                 graph::port<camera::GBuffer>("gbuffer", "the visible points"),
                 graph::port<light::LightTree>("tree", "the light tree over the anchor VPLs (its leaves)"),
                 graph::optional_port<light::DynamicVpls>(
                     "dynamic_vpls", "VPLs on dynamic objects, summed per pixel")},
      .outputs = {graph::port<image::RadianceImage>("radiance", "indirect radiance")},
      .parameters = {{.name = "min_distance", .kind = graph::ParamKind::real, .default_value = "0.01", .min = 0,
                      .max = 1, .doc = "distance clamp as a fraction of the scene diagonal"},
                     {.name = "shadow_bias", .kind = graph::ParamKind::real, .default_value = "1e-4", .min = 0,
                      .max = 0.1, .doc = "ray origin offset, fraction of the scene diagonal"},
                     {.name = "compensation", .kind = graph::ParamKind::integer, .default_value = "0", .min = 0,
                      .max = 4096, .doc = "bias-compensation rays per pixel: the energy the clamp takes, path traced (0: off)"},
                     {.name = "area_samples", .kind = graph::ParamKind::integer, .default_value = "64", .min = 1,
                      .max = 4096, .doc = "emitter samples for the compensation's direct light, as direct_light's"}},
      .create = &graph::create_node<BruteForce>};
  return descriptor;
}

}  // namespace r2m::shade
