// brute_force: the ground truth for lightcut error: every VPL of the light tree at every
// pixel, each with its own shadow ray (16-wide Embree occlusion packets), summed in light
// order in double, which is exactly the sum a lightcut approximates. Dynamic-object VPLs are
// added the same way. Distances are clamped at min_distance × the scene diagonal, as in the
// lightcut shaders. Slow by design: pixels × VPLs shadow rays. Under mpirun it renders by
// band (README "Distributed runs").
//
// | parameter    | type | default | range  | doc                                               |
// |--------------|------|---------|--------|---------------------------------------------------|
// | min_distance | real | 0.01    | 0..1   | distance clamp, fraction of the scene diagonal    |
// | shadow_bias  | real | 1e-4    | 0..0.1 | ray origin offset, fraction of the scene diagonal |
//
// Inputs: accel (accel), gbuffer (gbuffer), tree (light_tree), dynamic_vpls (dynamic_vpls,
// optional). Outputs: radiance (radiance).
// Counters: mean_cut_size (the VPL count), max_cut_size, shadow_rays; frame statistic
// mean_cut_size.
//
// Example:
//   indirect: {type: brute_force, min_distance: 0.01}
//   edges: [accel -> indirect.accel, eye.gbuffer -> indirect.gbuffer, tree.tree -> indirect.tree,
//           indirect.radiance -> frame.indirect]
#include "nodes/shade/brute_force.h"

#include "graph/node.h"
#include "nodes/accel/accel_update.h"
#include "nodes/camera/eye_rays.h"
#include "nodes/image/images.h"
#include "nodes/light/light_payloads.h"
#include "nodes/shade/shading_outputs.h"

namespace r2m::shade {
namespace {

class BruteForce : public graph::Node {
 public:
  explicit BruteForce(const graph::NodeSetup& setup)
      : min_distance_fraction_(static_cast<float>(setup.parameters.real("min_distance"))),
        bias_fraction_(static_cast<float>(setup.parameters.real("shadow_bias"))) {}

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
                      .max = 0.1, .doc = "ray origin offset, fraction of the scene diagonal"}},
      .create = &graph::create_node<BruteForce>};
  return descriptor;
}

}  // namespace r2m::shade
