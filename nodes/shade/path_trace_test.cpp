// The path tracer against what is known exactly: a closed furnace whose radiance is a
// geometric series in its albedo, a point light's inverse-square law, the 1/√n fall of the
// error that an unbiased Monte Carlo estimate must show (with the node's own variance
// estimate predicting its size), and the determinism the node promises.
#include "nodes/shade/path_trace.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>

#include <unistd.h>

#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>

#include "graph/harness.h"
#include "nodes/accel/accel_payloads.h"
#include "nodes/camera/camera_payloads.h"
#include "nodes/image/image_payloads.h"
#include "nodes/shade/path_tracing.h"
#include "nodes/shade/shading_fixture.h"

namespace r2m::shade {
namespace {

std::filesystem::path source_dir() {
  const char* dir = std::getenv("R2M_SOURCE_DIR");
  return dir ? dir : R2M_SOURCE_DIR_FALLBACK;
}

// A closed box of albedo `albedo` whose every face emits radiance 1 inward, seen from inside.
// The loader's boxes face outward: the winding is turned around so that the emitting, front
// side is the inside.
std::shared_ptr<const scene::Scene> furnace(float albedo) {
  const std::string yaml = R"(
scene: furnace
materials:
  glow: {albedo: )" + std::to_string(albedo) + R"(, emission: [1, 1, 1]}
objects:
  - name: box
    box: {min: [-1, -1, -1], max: [1, 1, 1]}
    material: glow
camera:
  keys:
    - {time: 0, position: [0.1, 0.2, -0.3], target: [0.5, 0.3, 1], fov: 100}
)";
  auto scene = std::make_shared<scene::Scene>(*scene::load_scene_from_string(yaml, "furnace.yaml"));
  for (scene::Object& object : scene->objects) {
    for (glm::uvec3& triangle : object.mesh.triangles) std::swap(triangle.y, triangle.z);
    for (glm::vec3& normal : object.mesh.normals) normal = -normal;
  }
  scene->index_emitters();
  return scene;
}

struct Rendered {
  fixture::Frame frame;
  PathEstimates estimates;
};

Rendered render(const std::shared_ptr<const scene::Scene>& scene, int size, std::uint64_t samples,
                PathTraceOptions options) {
  accel::SceneAccel scene_accel(scene);
  Rendered rendered{fixture::trace_frame(*scene, scene_accel, 0.0, size, size), {}};
  options.ray_offset = 1e-4f * scene->bounds(rendered.frame.accel->state()).diagonal();
  const PathTracer tracer(*rendered.frame.accel, options);
  add_paths(tracer, *rendered.frame.gbuffer, samples, rendered.estimates);
  return rendered;
}

TEST(PathTrace, WhiteFurnaceIsTheGeometricSeriesOfTheAlbedo) {
  // Every point of a closed box with albedo a and emission 1 sees radiance 1 + a + a² + ...,
  // one term per vertex a path may have: the visible point's own emission, then one per bounce
  // (bounces + 1 reflections, the last at the vertex next to the light).
  const float albedo = 0.6f;
  for (int bounces : {0, 3, 1024}) {
    SCOPED_TRACE(bounces);
    double expected = 0, term = 1;
    for (int k = 0; k <= bounces + 1 && term > 1e-12; ++k, term *= albedo) expected += term;
    const Rendered r = render(furnace(albedo), 16, 256, {.max_bounces = bounces});
    double sum = 0, variance = 0;
    int far = 0;
    const std::size_t pixels = r.estimates.sum.size();
    for (std::size_t p = 0; p < pixels; ++p) {
      ASSERT_TRUE(r.frame.gbuffer->hit(p));
      const double y = image::luminance(r.estimates.mean(p));
      const double v = r.estimates.variance_of_mean(p);
      sum += y;
      variance += v;
      if (std::fabs(y - expected) > 4.0 * std::sqrt(v)) ++far;
    }
    const double mean = sum / pixels, standard_error = std::sqrt(variance) / pixels;
    // The image mean within four of its standard errors (which are about 0.1 %) of the series:
    // a bias of a few tenths of a percent would show.
    EXPECT_NEAR(mean, expected, 4.0 * standard_error);
    EXPECT_LT(standard_error, 0.003 * expected);
    // And each pixel within four of its own: the variance estimate is no smaller than the spread.
    EXPECT_LE(far, static_cast<int>(pixels / 50)) << "pixels off by more than 4 sigma";
  }
}

TEST(PathTrace, WhiteFurnaceWithoutLightSamplingIsExactInEveryPath) {
  // Found by the bounce rays alone, the emission of a closed furnace is the same 1 in every
  // direction, so every path of b bounces without roulette carries exactly 1 + a + ... + a^(b+1):
  // every pixel is the series to rounding, with no variance at all. A bounce lost to a crack,
  // a throughput off by a factor or a vertex too many or too few shows at once.
  for (float albedo : {1.0f, 0.6f}) {
    for (int bounces : {0, 3, 12}) {
      SCOPED_TRACE(testing::Message() << "albedo " << albedo << ", bounces " << bounces);
      double expected = 0, term = 1;
      for (int k = 0; k <= bounces + 1; ++k, term *= albedo) expected += term;
      const Rendered r = render(furnace(albedo), 16, 16,
                                {.max_bounces = bounces, .roulette_after = 1024, .light_sampling = false});
      for (std::size_t p = 0; p < r.estimates.sum.size(); ++p) {
        ASSERT_TRUE(r.frame.gbuffer->hit(p));
        const glm::vec3 got = r.estimates.mean(p);
        for (int c = 0; c < 3; ++c) ASSERT_NEAR(got[c], expected, 1e-5 * expected) << "pixel " << p;
        ASSERT_LE(r.estimates.variance_of_mean(p), 1e-10 * expected * expected) << "pixel " << p;
      }
    }
  }
}

TEST(PathTrace, LightSamplingAndBounceRaysAloneAgree) {
  // Multiple importance sampling only reweighs the two ways of finding an area light: with the
  // weights wrong, the image with light sampling drifts away from the one without. An open
  // box of coloured walls under a large light (a small one would leave the bounce rays alone
  // too noisy to tell), seen from the open side, lit directly and over two bounces.
  const auto scene = scene::load_scene_from_string(R"(
scene: big-light-box
materials:
  white: {albedo: [0.7, 0.7, 0.7]}
  red: {albedo: [0.6, 0.1, 0.1]}
  green: {albedo: [0.1, 0.5, 0.1]}
  light: {albedo: [0.5, 0.5, 0.5], emission: [3, 2.5, 2]}
objects:
  - {name: floor, quad: {corners: [[0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 0]]}, material: white}
  - {name: ceiling, quad: {corners: [[0, 1, 0], [1, 1, 0], [1, 1, 1], [0, 1, 1]]}, material: white}
  - {name: back, quad: {corners: [[0, 0, 1], [0, 1, 1], [1, 1, 1], [1, 0, 1]]}, material: white}
  - {name: red, quad: {corners: [[1, 0, 0], [1, 0, 1], [1, 1, 1], [1, 1, 0]]}, material: red}
  - {name: green, quad: {corners: [[0, 0, 0], [0, 1, 0], [0, 1, 1], [0, 0, 1]]}, material: green}
  - {name: lamp, quad: {corners: [[0.1, 0.99, 0.1], [0.9, 0.99, 0.1], [0.9, 0.99, 0.9], [0.1, 0.99, 0.9]]}, material: light}
camera:
  keys:
    - {time: 0, position: [0.5, 0.5, -1.2], target: [0.5, 0.5, 0.5], fov: 45}
)",
                                                   "big-light-box.yaml");
  double means[2] = {0, 0}, errors[2] = {0, 0};
  for (int with = 0; with < 2; ++with) {
    const Rendered r = render(scene, 16, 512, {.max_bounces = 2, .seed = 7, .light_sampling = with == 1});
    double variance = 0;
    std::size_t lit = 0;
    for (std::size_t p = 0; p < r.estimates.sum.size(); ++p) {
      if (!r.frame.gbuffer->hit(p)) continue;
      means[with] += image::luminance(r.estimates.mean(p));
      variance += r.estimates.variance_of_mean(p);
      ++lit;
    }
    means[with] /= lit;
    errors[with] = std::sqrt(variance) / lit;
  }
  EXPECT_LT(errors[1], errors[0]) << "light sampling should be the less noisy";
  EXPECT_NEAR(means[1], means[0], 4.0 * std::hypot(errors[0], errors[1]))
      << "light sampling " << means[1] << ", bounce rays alone " << means[0];
  EXPECT_LT(std::hypot(errors[0], errors[1]), 0.005 * means[1]) << "too noisy to tell a 2 % bias";
}

TEST(PathTrace, PointLightWithoutBouncesIsTheInverseSquareLawExactly) {
  // No emitter to sample, one point light: every path gives the same value, the exact one.
  const auto scene = scene::load_scene_from_string(R"(
scene: point-over-floor
materials:
  grey: {albedo: [0.5, 0.4, 0.3]}
objects:
  - name: floor
    quad: {corners: [[-5, 0, -5], [-5, 0, 5], [5, 0, 5], [5, 0, -5]]}
    material: grey
lights:
  - {type: point, position: [0.3, 1.5, 0.2], intensity: [4, 5, 6]}
camera:
  keys:
    - {time: 0, position: [0, 2, -3], target: [0, 0, 0], fov: 40}
)",
                                                   "point-over-floor.yaml");
  const Rendered r = render(scene, 16, 8, {.max_bounces = 0});
  const camera::GBuffer& g = *r.frame.gbuffer;
  int checked = 0;
  for (std::size_t p = 0; p < g.pixel_count(); ++p) {
    if (!g.hit(p)) continue;
    const glm::vec3 to_light = glm::vec3(0.3f, 1.5f, 0.2f) - g.position[p];
    const float d2 = glm::dot(to_light, to_light);
    const glm::vec3 expected = g.albedo[p] / std::numbers::pi_v<float> * glm::vec3(4, 5, 6) *
                               (glm::dot(g.shading_normal[p], to_light) / std::sqrt(d2) / d2);
    const glm::vec3 got = r.estimates.mean(p);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(got[c], expected[c], 1e-5f * expected[c]) << p;
    EXPECT_LT(r.estimates.variance_of_mean(p), 1e-12 * glm::dot(expected, expected));
    ++checked;
  }
  EXPECT_GT(checked, 100);
}

TEST(PathTrace, ErrorFallsAsOneOverTheRootOfTheSamples) {
  // The Cornell box (area light, interreflection, a textured floor): the squared error of n
  // paths against an independent 2048-path reference, less the reference's own variance, must
  // fall as 1/n, and be what the per-pixel variance estimate predicts.
  const auto scene = scene::load_scene(source_dir() / "scenes/cornell-box.yaml");
  const int size = 24;
  const Rendered reference = render(scene, size, 2048, {.seed = 99});
  const std::size_t pixels = reference.estimates.sum.size();
  double reference_variance = 0;
  for (std::size_t p = 0; p < pixels; ++p)
    if (reference.frame.gbuffer->hit(p)) reference_variance += reference.estimates.variance_of_mean(p);
  std::vector<double> errors, predictions;
  const std::vector<std::uint64_t> counts = {16, 64, 256};
  for (std::uint64_t n : counts) {
    const Rendered r = render(scene, size, n, {.seed = 1});
    double squared = 0, predicted = 0;
    for (std::size_t p = 0; p < pixels; ++p) {
      if (!r.frame.gbuffer->hit(p)) continue;
      const double d = image::luminance(r.estimates.mean(p)) - image::luminance(reference.estimates.mean(p));
      squared += d * d;
      predicted += r.estimates.variance_of_mean(p);
    }
    errors.push_back(squared - reference_variance);
    predictions.push_back(predicted);
  }
  for (std::size_t i = 0; i < counts.size(); ++i) {
    SCOPED_TRACE(counts[i]);
    ASSERT_GT(errors[i], 0.0);
    EXPECT_NEAR(errors[i] / predictions[i], 1.0, 0.3) << "the variance estimate mispredicts the error";
  }
  // log(error²) against log(n) over 16 ... 256 paths: slope -1, i.e. the error ∝ 1/√n.
  const double slope = std::log(errors.back() / errors.front()) / std::log(256.0 / 16.0);
  EXPECT_NEAR(slope, -1.0, 0.15);
}

// The node over `frames` frames of `samples` paths each, on a scene at frame f / 30 s.
struct NodeRun {
  std::vector<glm::vec3> pixels;
  double samples_per_pixel = 0;
};

NodeRun run_node(const char* scene_file, int frames, int samples, int threads) {
  const oneapi::tbb::global_control limit(oneapi::tbb::global_control::max_allowed_parallelism, threads);
  const auto scene = scene::load_scene(source_dir() / scene_file);
  accel::SceneAccel scene_accel(scene);
  graph::NodeHarness harness(path_trace_descriptor(), {{"samples", std::to_string(samples)}});
  for (int f = 0; f < frames; ++f) {
    const fixture::Frame frame = fixture::trace_frame(*scene, scene_accel, f / 30.0, 24, 24, f);
    harness.set_input<accel::AccelState>("accel", frame.accel);
    harness.set_input<camera::GBuffer>("gbuffer", frame.gbuffer);
    harness.run(f);
  }
  return {harness.output<image::RadianceImage>("radiance")->pixels, harness.counter("samples_per_pixel")};
}

TEST(PathTrace, ProgressiveFramesAddUpToOneFrameOfAllTheirPaths) {
  const NodeRun three = run_node("scenes/cornell-box-static.yaml", 3, 8, 2);
  const NodeRun one = run_node("scenes/cornell-box-static.yaml", 1, 24, 2);
  EXPECT_EQ(three.samples_per_pixel, 24);
  EXPECT_EQ(three.pixels, one.pixels);
}

TEST(PathTrace, APictureThatChangesStartsAfresh) {
  // The camera of the default scene moves from frame to frame.
  EXPECT_EQ(run_node("scenes/cornell-box.yaml", 2, 8, 2).samples_per_pixel, 8);
}

TEST(PathTrace, SameBitsForAnyThreadCount) {
  EXPECT_EQ(run_node("scenes/cornell-box-static.yaml", 1, 16, 1).pixels,
            run_node("scenes/cornell-box-static.yaml", 1, 16, 4).pixels);
}

TEST(PathTrace, DumpsEachPixelsVariance) {
  const auto scene = scene::load_scene(source_dir() / "scenes/cornell-box-static.yaml");
  accel::SceneAccel scene_accel(scene);
  const fixture::Frame frame = fixture::trace_frame(*scene, scene_accel, 0.0, 16, 16);
  const std::filesystem::path folder =
      std::filesystem::temp_directory_path() / ("r2m-path-trace-" + std::to_string(::getpid()));
  graph::OutputFiles files(folder, {.aux = true});
  graph::NodeHarness harness(path_trace_descriptor(), {{"samples", "4"}}, {}, &files);
  harness.set_input<accel::AccelState>("accel", frame.accel);
  harness.set_input<camera::GBuffer>("gbuffer", frame.gbuffer);
  harness.run(0);
  EXPECT_TRUE(std::filesystem::exists(folder / "aux" / "0000_variance.pfm"));
  EXPECT_GT(harness.counter("relative_noise"), 0.0);
  EXPECT_GT(harness.counter("rays"), 0.0);
  std::filesystem::remove_all(folder);
}

}  // namespace
}  // namespace r2m::shade
