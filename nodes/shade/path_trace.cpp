// path_trace: the unbiased reference (shade::PathTracer, path_tracing.h): from every visible
// point of the G-buffer, paths with next-event estimation on the emissive triangles (multiple
// importance sampling against the bounce's cosine sampling) and on point, spot and directional
// lights, Russian roulette, no clamping anywhere. It outputs the whole image (emission seen
// directly, direct and indirect light), so it feeds tonemap's `direct` alone.
//
// Samples. Every frame adds `samples` paths per pixel. With `progressive`, a frame that shows
// the same picture as the one before (the same scene state, camera and size) keeps the
// earlier frames' paths and adds its own, sample indices continuing where they stopped, so N
// frames of a static scene give the image of N × samples paths, bit for bit. Each pixel's
// estimate is the mean of its own paths, summed in sample order in double: the same bits for
// any thread count.
//
// Noise. The node also estimates how far each pixel's mean may be from the converged value:
// the variance of the mean luminance, (Σy² − (Σy)²/n) / (n (n − 1)) over the pixel's n path
// luminances y, dumped as aux `variance` (+inf where n < 2; 0 where nothing is visible). A
// reference states its own noise with it, and counter relative_noise sums it up: the square root
// of the mean variance over the lit pixels, over their mean luminance.
//
// Bounces. `bounces` counts the indirect bounces between the light and the visible point: set
// it to photon_trace's `bounces` to get the paths instant radiosity sums (more bounces is the
// physically complete answer, which the VPL renderer lacks by the energy of those paths).
//
// | parameter      | type    | default | range      | doc                                                      |
// |----------------|---------|---------|------------|----------------------------------------------------------|
// | samples        | integer | 16      | 1..1000000 | paths per pixel per frame                                |
// | progressive    | boolean | true    |            | keep accumulating while the picture stays the same       |
// | bounces        | integer | 4       | 0..1024    | indirect bounces (photon_trace's `bounces` counts them alike) |
// | roulette_after | integer | 2       | 0..1024    | bounces before Russian roulette may end a path           |
// | shadow_bias    | real    | 1e-4    | 0..0.1     | ray origin offset, fraction of the scene diagonal        |
// | seed           | integer | 0       | 0..2^53    | varies every pixel's random streams                      |
//
// Inputs: accel (accel), gbuffer (gbuffer). Outputs: radiance (radiance).
// Counters: samples_per_pixel (accumulated), paths (this frame), rays, relative_noise.
// Dumps: `--dump aux` variance PFM.
//
// Example:
//   reference: {type: path_trace, samples: 256, bounces: 4}
//   edges: [accel -> reference.accel, eye.gbuffer -> reference.gbuffer, reference.radiance -> frame.direct]
#include "nodes/shade/path_trace.h"

#include <bit>
#include <cmath>
#include <limits>

#include "graph/node.h"
#include "nodes/accel/accel_payloads.h"
#include "nodes/camera/camera_payloads.h"
#include "nodes/image/image_payloads.h"
#include "nodes/shade/path_tracing.h"
#include "nodes/shade/shading_outputs.h"

namespace r2m::shade {
namespace {

// What decides the picture: while it stays the same, paths of earlier frames still count.
struct PictureKey {
  std::uint64_t scene_version = 0;
  int width = 0, height = 0;
  std::array<std::uint32_t, 10> camera{};
  bool operator==(const PictureKey&) const = default;
};

PictureKey picture_of(const accel::AccelState& accel, const camera::GBuffer& gbuffer) {
  PictureKey key;
  key.scene_version = accel.state().version ^ (gbuffer.scene_version * 0x9e3779b97f4a7c15ull);
  key.width = gbuffer.width;
  key.height = gbuffer.height;
  const scene::CameraState& c = gbuffer.camera;
  const float values[10] = {c.position.x, c.position.y, c.position.z, c.forward.x, c.forward.y,
                            c.forward.z,  c.up.x,       c.up.y,       c.up.z,      c.fov_y};
  for (int i = 0; i < 10; ++i) key.camera[i] = std::bit_cast<std::uint32_t>(values[i]);
  return key;
}

class PathTrace : public graph::Node {
 public:
  explicit PathTrace(const graph::NodeSetup& setup)
      : samples_(setup.parameters.integer("samples")),
        progressive_(setup.parameters.boolean("progressive")),
        bias_fraction_(static_cast<float>(setup.parameters.real("shadow_bias"))) {
    options_.max_bounces = static_cast<int>(setup.parameters.integer("bounces"));
    options_.roulette_after = static_cast<int>(setup.parameters.integer("roulette_after"));
    options_.seed = static_cast<std::uint64_t>(setup.parameters.integer("seed"));
  }

  void process(graph::Context& context) override {
    const auto accel = context.input<accel::AccelState>("accel");
    const auto gbuffer = context.input<camera::GBuffer>("gbuffer");
    const PictureKey key = picture_of(*accel, *gbuffer);
    const std::size_t pixels = gbuffer->pixel_count();
    if (!progressive_ || !(key == key_) || estimates_.sum.size() != pixels) {
      key_ = key;
      estimates_.reset(pixels);
    }
    PathTraceOptions options = options_;
    options.ray_offset = bias_fraction_ * scene_diagonal(*accel);
    const PathTracer tracer(*accel, options);
    const PathCounts counts = add_paths(tracer, *gbuffer, static_cast<std::uint64_t>(samples_), estimates_);

    auto radiance = std::make_shared<image::RadianceImage>(gbuffer->width, gbuffer->height);
    std::vector<float> variance(pixels, 0.0f);
    double lit_variance = 0, lit_luminance = 0;
    std::size_t lit = 0, visible = 0;
    for (std::size_t pixel = 0; pixel < pixels; ++pixel) {
      if (!gbuffer->hit(pixel)) continue;
      ++visible;
      radiance->pixels[pixel] = estimates_.mean(pixel);
      const double pixel_variance = estimates_.variance_of_mean(pixel);
      variance[pixel] = static_cast<float>(pixel_variance);
      const double y = image::luminance(radiance->pixels[pixel]);
      if (y > 0.0 && std::isfinite(pixel_variance)) {
        lit_variance += pixel_variance;
        lit_luminance += y;
        ++lit;
      }
    }
    context.counter("samples_per_pixel", static_cast<double>(estimates_.samples));
    context.counter("paths", static_cast<double>(visible) * static_cast<double>(samples_));
    context.counter("rays", static_cast<double>(counts.rays));
    if (lit && lit_luminance > 0.0)
      context.counter("relative_noise", std::sqrt(lit_variance / lit) / (lit_luminance / lit));
    if (context.dump_wanted(graph::DumpKind::aux, "variance"))
      context.dump(graph::DumpKind::aux, "variance", gbuffer->width, gbuffer->height, 1, std::move(variance));
    context.output<image::RadianceImage>("radiance", std::move(radiance));
  }

 private:
  std::int64_t samples_;
  bool progressive_;
  float bias_fraction_;
  PathTraceOptions options_;
  PictureKey key_;  // of the picture estimates_ accumulate
  PathEstimates estimates_;
};

}  // namespace

const graph::NodeDescriptor& path_trace_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "path_trace",
      .doc = "unbiased reference: path tracing with next-event estimation and MIS, progressive, with its noise",
      .inputs = {graph::port<accel::AccelState>("accel", "the scene's acceleration structure"),
                 graph::port<camera::GBuffer>("gbuffer", "the visible points, where paths start")},
      .outputs = {graph::port<image::RadianceImage>("radiance",
                                                    "the whole image: emission seen directly, direct and indirect light")},
      .parameters = {{.name = "samples", .kind = graph::ParamKind::integer, .default_value = "16", .min = 1,
                      .max = 1000000, .doc = "paths per pixel per frame"},
                     {.name = "progressive", .kind = graph::ParamKind::boolean, .default_value = "true",
                      .doc = "keep accumulating while the picture (scene state, camera, size) stays the same"},
                     {.name = "bounces", .kind = graph::ParamKind::integer, .default_value = "4", .min = 0,
                      .max = 1024, .doc = "indirect bounces after the visible point, as photon_trace's `bounces` counts them"},
                     {.name = "roulette_after", .kind = graph::ParamKind::integer, .default_value = "2", .min = 0,
                      .max = 1024, .doc = "bounces before Russian roulette may end a path"},
                     {.name = "shadow_bias", .kind = graph::ParamKind::real, .default_value = "1e-4", .min = 0,
                      .max = 0.1, .doc = "ray origin offset, fraction of the scene diagonal"},
                     {.name = "seed", .kind = graph::ParamKind::integer, .default_value = "0", .min = 0,
                      .max = 9007199254740992.0, .doc = "varies every pixel's random streams"}},
      // The accumulation spans frames: a frame whose inputs repeat still adds its paths.
      .stateful = true,
      .roles = {graph::Role::path_traced_reference},
      .dumps = {{"variance", graph::DumpKind::aux, "the variance of each pixel's mean"}},
      .create = &graph::create_node<PathTrace>};
  return descriptor;
}

}  // namespace r2m::shade
