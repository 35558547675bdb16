#include "nodes/light/photon_trace.h"

#include <cmath>
#include <cstring>
#include <numbers>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <oneapi/tbb/task_arena.h>

#include "graph/harness.h"
#include "nodes/accel/accel_payloads.h"
#include "nodes/light/light_payloads.h"
#include "nodes/light/photon_tracing.h"

namespace r2m::light {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;

struct BoxOptions {
  std::string albedo = "0.5";
  std::string emission = "[2, 1, 0.5]";
  bool emitter = true;
  bool dynamic_cube = false;  // a 0.2 cube on the floor sliding from x = 0.3 to 0.7 over 2 s
  std::string cube_albedo = "0.5";
  std::string extra_lights;
};

// A closed unit box, every wall facing inwards, all of albedo `albedo`; the ceiling is tiled
// 3x3 and its centre tile [0.4, 0.6]² is the emitter (area 0.04), so no photon can leave or
// reach a surface's back side.
std::string closed_box(const BoxOptions& options) {
  std::string yaml = fmt::format(
      "materials:\n"
      "  wall: {{albedo: {}}}\n"
      "  lamp: {{albedo: {}, emission: {}}}\n"
      "  cube: {{albedo: {}}}\n"
      "objects:\n"
      "  - {{name: floor, quad: {{corners: [[0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 0]]}}, material: wall}}\n"
      "  - {{name: back, quad: {{corners: [[0, 0, 1], [0, 1, 1], [1, 1, 1], [1, 0, 1]]}}, material: wall}}\n"
      "  - {{name: front, quad: {{corners: [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]}}, material: wall}}\n"
      "  - {{name: right, quad: {{corners: [[1, 0, 0], [1, 0, 1], [1, 1, 1], [1, 1, 0]]}}, material: wall}}\n"
      "  - {{name: left, quad: {{corners: [[0, 0, 0], [0, 1, 0], [0, 1, 1], [0, 0, 1]]}}, material: wall}}\n",
      options.albedo, options.albedo, options.emitter ? options.emission : "[0, 0, 0]", options.cube_albedo);
  const float edges[4] = {0.0f, 0.4f, 0.6f, 1.0f};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const float x0 = edges[i], x1 = edges[i + 1], z0 = edges[j], z1 = edges[j + 1];
      yaml += fmt::format(
          "  - {{name: ceiling_{}_{}, quad: {{corners: [[{}, 1, {}], [{}, 1, {}], [{}, 1, {}], [{}, 1, {}]]}}, "
          "material: {}}}\n",
          i, j, x0, z0, x1, z0, x1, z1, x0, z1, i == 1 && j == 1 ? "lamp" : "wall");
    }
  if (options.dynamic_cube)
    yaml +=
        "  - name: cube\n"
        "    box: {min: [-0.1, 0, -0.1], max: [0.1, 0.2, 0.1]}\n"
        "    material: cube\n"
        "    animation: {keys: [{time: 0, translate: [0.3, 0, 0.5]}, {time: 2, translate: [0.7, 0, 0.5]}]}\n";
  if (!options.extra_lights.empty()) yaml += "lights:\n" + options.extra_lights;
  yaml += "camera:\n  keys: [{time: 0, position: [0.5, 0.5, 0.1], target: [0.5, 0.5, 1]}]\n";
  return yaml;
}

struct Fixture {
  std::shared_ptr<const scene::Scene> scene;
  std::unique_ptr<accel::SceneAccel> accel;
  explicit Fixture(const BoxOptions& options) {
    scene::LoadOptions load;
    load.require_light_source = options.emitter;  // the dark box tests a scene without light
    scene = scene::load_scene_from_string(closed_box(options), "photon_trace_test.yaml", load);
    accel = std::make_unique<accel::SceneAccel>(scene);
  }
  std::shared_ptr<const accel::AccelState> at(double time) const { return accel->update(scene->state_at(time)); }
};

glm::dvec3 anchor_power(const std::vector<Vpl>& lights) {
  glm::dvec3 sum(0.0);
  for (const Vpl& vpl : lights) sum += glm::dvec3(vpl.intensity) * static_cast<double>(kPi);
  return sum;
}

// Field by field: a Vpl ends in padding after its one-byte kind, and those bytes are whatever
// the stack held (they differed between two identical traces in the address-sanitizer build).
bool same_bits(const std::vector<Vpl>& a, const std::vector<Vpl>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::memcmp(&a[i].position, &b[i].position, sizeof(glm::vec3)) != 0 ||
        std::memcmp(&a[i].normal, &b[i].normal, sizeof(glm::vec3)) != 0 ||
        std::memcmp(&a[i].intensity, &b[i].intensity, sizeof(glm::vec3)) != 0 || a[i].kind != b[i].kind)
      return false;
  }
  return true;
}

PhotonOptions small_options(std::uint64_t photons, int bounces) {
  PhotonOptions options;
  options.photons = photons;
  options.bounces = bounces;
  options.max_distance = 0.35f;
  options.radius = 0.2f;
  return options;
}

// The power of the emitter tile: pi * radiance * area.
const glm::dvec3 kEmitted = glm::dvec3(2.0, 1.0, 0.5) * (std::numbers::pi * 0.04);

TEST(PhotonTracing, OneBounceInAClosedBoxCarriesTheEmittedPowerTimesTheAlbedo) {
  const Fixture box(BoxOptions{});
  const auto accel = box.at(0.0);
  const AnchorSet anchors = sample_anchors(*accel, 600, 0);
  ASSERT_EQ(anchors.anchors.size(), 600u);
  const HaltonSequence halton(0);
  for (SplatKernel kernel : {SplatKernel::nearest, SplatKernel::radius}) {
    PhotonOptions options = small_options(20000, 1);
    options.splat = kernel;
    const PhotonResult result = trace_photons(*accel, anchors, halton, options);
    EXPECT_EQ(result.unsplatted_hits, 0u) << (kernel == SplatKernel::radius ? "radius" : "knn");
    EXPECT_EQ(result.hits, 20000u) << "the box is closed: every photon lands";
    EXPECT_EQ(result.back_face_hits, 0u) << "every wall faces inwards";
    const glm::dvec3 power = anchor_power(anchor_lights(anchors, result.anchor_flux));
    // Every photon's flux is split with normalised weights: only float rounding remains.
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(power[c] / (kEmitted[c] * 0.5), 1.0, 1e-4) << "channel " << c;
  }
}

TEST(PhotonTracing, BouncesSumTheGeometricSeriesOfTheAlbedo) {
  struct Case {
    std::string albedo;
    glm::dvec3 a;
  };
  for (const Case& c : {Case{"0.5", glm::dvec3(0.5)}, Case{"[0.7, 0.4, 0.2]", glm::dvec3(0.7, 0.4, 0.2)}}) {
    SCOPED_TRACE(c.albedo);
    BoxOptions box_options;
    box_options.albedo = c.albedo;
    const Fixture box(box_options);
    const auto accel = box.at(0.0);
    const AnchorSet anchors = sample_anchors(*accel, 600, 0);
    const int bounces = 4;
    const PhotonResult result = trace_photons(*accel, anchors, HaltonSequence(0), small_options(40000, bounces));
    const glm::dvec3 power = anchor_power(anchor_lights(anchors, result.anchor_flux));
    for (int channel = 0; channel < 3; ++channel) {
      double series = 0.0, term = 1.0;
      for (int b = 0; b < bounces; ++b) series += (term *= c.a[channel]);
      // Russian roulette is the only estimator left, driven by its own Halton dimension: with
      // 40,000 paths measured 0.019 % off (grey) and under 0.001 % (coloured); allowed 0.2 %.
      EXPECT_NEAR(power[channel] / (kEmitted[channel] * series), 1.0, 0.002) << "channel " << channel;
    }
  }
}

TEST(PhotonTracing, DynamicVplsCarryTheFluxThatLandsOnMovingObjects) {
  BoxOptions box_options;
  box_options.dynamic_cube = true;
  const Fixture box(box_options);
  const auto accel = box.at(0.5);
  const AnchorSet anchors = sample_anchors(*accel, 600, 0);
  PhotonOptions options = small_options(20000, 1);
  options.dynamic_photons = options.photons;
  const PhotonResult result = trace_photons(*accel, anchors, HaltonSequence(0), options);
  ASSERT_GT(result.dynamic_vpls.size(), 100u);
  EXPECT_EQ(result.dynamic_vpls.size(), result.dynamic_hits);
  const glm::dvec3 total = anchor_power(anchor_lights(anchors, result.anchor_flux)) + anchor_power(result.dynamic_vpls);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(total[c] / (kEmitted[c] * 0.5), 1.0, 1e-4) << "channel " << c;

  // With fewer VPL-making photons the estimate stays unbiased: their flux is scaled up.
  options.dynamic_photons = 2000;
  const PhotonResult subset = trace_photons(*accel, anchors, HaltonSequence(0), options);
  EXPECT_LT(subset.dynamic_vpls.size(), result.dynamic_vpls.size() / 5);
  const double full = anchor_power(result.dynamic_vpls).y, sampled = anchor_power(subset.dynamic_vpls).y;
  EXPECT_NEAR(sampled / full, 1.0, 0.1) << "measured 2.3 % off with 2,000 of 20,000 photons";
}

TEST(PhotonTracing, SameBitsOnOneAndTwoThreads) {
  BoxOptions box_options;
  box_options.dynamic_cube = true;
  box_options.extra_lights = "  - {name: bulb, type: point, position: [0.2, 0.8, 0.3], intensity: [1, 2, 3]}\n";
  const Fixture box(box_options);
  const auto accel = box.at(1.0);
  const AnchorSet anchors = sample_anchors(*accel, 500, 3);
  const HaltonSequence halton(3);
  const PhotonOptions options = small_options(30000, 4);
  PhotonResult one, two;
  oneapi::tbb::task_arena(1).execute([&] { one = trace_photons(*accel, anchors, halton, options); });
  oneapi::tbb::task_arena(2).execute([&] { two = trace_photons(*accel, anchors, halton, options); });
  ASSERT_EQ(one.anchor_flux.size(), two.anchor_flux.size());
  EXPECT_EQ(std::memcmp(one.anchor_flux.data(), two.anchor_flux.data(), one.anchor_flux.size() * sizeof(glm::vec3)), 0);
  EXPECT_TRUE(same_bits(one.dynamic_vpls, two.dynamic_vpls));
  EXPECT_GT(one.dynamic_vpls.size(), 0u);
  EXPECT_EQ(one.hits, two.hits);
}

// One frame traced twice: with `cache` on two threads and from scratch on one, and the check
// that path reuse changed no bit of the result.
void expect_reuse_gives_a_full_trace(const accel::AccelState& accel, const AnchorSet& anchors,
                                     const HaltonSequence& halton, const PhotonOptions& options,
                                     PhotonPathCache& cache, PhotonResult& cached, PhotonResult& full) {
  oneapi::tbb::task_arena(2).execute([&] { cached = trace_photons(accel, anchors, halton, options, &cache); });
  oneapi::tbb::task_arena(1).execute([&] { full = trace_photons(accel, anchors, halton, options); });
  ASSERT_EQ(cached.anchor_flux.size(), full.anchor_flux.size());
  EXPECT_EQ(std::memcmp(cached.anchor_flux.data(), full.anchor_flux.data(), full.anchor_flux.size() * sizeof(glm::vec3)),
            0);
  EXPECT_TRUE(same_bits(cached.dynamic_vpls, full.dynamic_vpls));
  EXPECT_EQ(cached.hits, full.hits);
  EXPECT_EQ(cached.unsplatted_hits, full.unsplatted_hits);
  EXPECT_EQ(cached.dynamic_hits, full.dynamic_hits);
  EXPECT_EQ(cached.back_face_hits, full.back_face_hits);
  EXPECT_EQ(full.retraced_paths, options.photons);
}

TEST(PhotonTracing, ReusedPathsGiveTheBitsOfAFullTrace) {
  BoxOptions box_options;
  box_options.dynamic_cube = true;
  box_options.extra_lights = "  - {name: bulb, type: point, position: [0.2, 0.8, 0.3], intensity: [1, 2, 3]}\n";
  const Fixture box(box_options);
  const AnchorSet anchors = sample_anchors(*box.at(0.0), 500, 0);
  const HaltonSequence halton(0);
  for (SplatKernel kernel : {SplatKernel::nearest, SplatKernel::radius}) {
    SCOPED_TRACE(kernel == SplatKernel::radius ? "radius" : "knn");
    PhotonOptions options = small_options(30000, 4);
    options.splat = kernel;
    PhotonPathCache cache;
    // The cube moves, moves again, stands still, moves back; then the options change.
    const double times[] = {0.0, 0.1, 0.3, 0.3, 0.05};
    for (int frame = 0; frame < 6; ++frame) {
      SCOPED_TRACE(frame);
      if (frame == 5) options.bounces = 3;
      const auto accel = box.at(times[std::min(frame, 4)]);
      PhotonResult cached, full;
      expect_reuse_gives_a_full_trace(*accel, anchors, halton, options, cache, cached, full);
      EXPECT_GT(full.dynamic_vpls.size(), 0u);
      if (frame == 0 || frame == 5) {
        EXPECT_EQ(cached.retraced_paths, options.photons) << "nothing to reuse";
      } else {
        // Measured: about a quarter of the paths come near the cube.
        EXPECT_GT(cached.retraced_paths, 0u);
        EXPECT_LT(cached.retraced_paths, options.photons / 2);
      }
    }
  }
}

// A light that moves makes stale only the paths that left it: with the area light still and a
// bulb moving, the bulb's photons are traced again and the area light's kept, and the result
// has the bits of a full trace.
TEST(PhotonTracing, PathsOfAMovingLightAloneAreTracedAgain) {
  BoxOptions box_options;
  box_options.extra_lights =
      "  - {name: bulb, type: point, position: [0.3, 0.8, 0.3], intensity: [0.004, 0.004, 0.004],\n"
      "     animation: {keys: [{time: 0, translate: [0, 0, 0]}, {time: 1, translate: [0.4, 0, 0.4]}]}}\n";
  const Fixture box(box_options);
  const AnchorSet anchors = sample_anchors(*box.at(0.0), 500, 0);
  const HaltonSequence halton(0);
  const PhotonOptions options = small_options(30000, 4);
  PhotonPathCache cache;
  const double times[] = {0.0, 0.2, 0.5, 0.5};
  std::uint64_t first_moving_retrace = 0;
  for (int frame = 0; frame < 4; ++frame) {
    SCOPED_TRACE(frame);
    const auto accel = box.at(times[frame]);
    PhotonResult cached, full;
    expect_reuse_gives_a_full_trace(*accel, anchors, halton, options, cache, cached, full);
    if (frame == 0) {
      EXPECT_EQ(cached.retraced_paths, options.photons);
    } else if (frame == 3) {
      EXPECT_EQ(cached.retraced_paths, 0u) << "nothing moved";
    } else {
      // The bulb's share of the photons: every one of its paths, none of the area light's.
      EXPECT_GT(cached.retraced_paths, 0u);
      EXPECT_LT(cached.retraced_paths, options.photons / 2);
      if (frame == 1) first_moving_retrace = cached.retraced_paths;
      else EXPECT_EQ(cached.retraced_paths, first_moving_retrace) << "the same photon indices pick the bulb";
    }
  }
}

TEST(PhotonTracing, AnchorsAreSpreadByArea) {
  const Fixture box(BoxOptions{});
  const AnchorSet anchors = sample_anchors(*box.at(0.0), 1200, 0);
  EXPECT_NEAR(anchors.static_area, 6.0f, 1e-4f);
  int floor = 0, lamp = 0;
  for (const Anchor& anchor : anchors.anchors) {
    if (anchor.normal.y > 0.99f) ++floor;
    if (anchor.position.y > 0.999f && std::abs(anchor.position.x - 0.5f) < 0.1f && std::abs(anchor.position.z - 0.5f) < 0.1f)
      ++lamp;
    EXPECT_NEAR(anchor.albedo.x, 0.5f, 1e-6f);
  }
  // Stratified over the area CDF: each wall gets its share to within one anchor per triangle.
  EXPECT_NEAR(floor, 200, 2);
  EXPECT_NEAR(lamp, 8, 2) << "the emitter tile reflects too and holds its share";
  // Placement is a pure function of (scene, count, seed).
  const AnchorSet again = sample_anchors(*box.at(1.0), 1200, 0);
  for (std::size_t i = 0; i < anchors.anchors.size(); ++i)
    ASSERT_EQ(std::memcmp(&anchors.anchors[i], &again.anchors[i], sizeof(Anchor)), 0) << i;
}

// --- the node --------------------------------------------------------------------------------

std::map<std::string, std::string> node_parameters() {
  return {{"anchors", "400"}, {"photons", "20000"}, {"knn_max_distance", "0.3"}};
}

TEST(PhotonTraceNode, StaticSceneGivesBitIdenticalFramesAndVersions) {
  const Fixture box(BoxOptions{});
  graph::NodeHarness harness(photon_trace_descriptor(), node_parameters());
  harness.set_input<accel::AccelState>("accel", box.at(0.0));
  harness.run(0);
  const graph::Value first = harness.output_value("vpls");
  const graph::Value first_dynamic = harness.output_value("dynamic_vpls");
  EXPECT_EQ(harness.counter("anchors"), 400.0);
  EXPECT_EQ(harness.counter("photons"), 20000.0);
  EXPECT_GE(harness.counter("photon_hits"), 20000.0);
  EXPECT_EQ(harness.counter("dynamic_vpls"), 0.0);
  // A new accel state (a new version, as after a change the scene undid) traces again.
  harness.set_input<accel::AccelState>("accel", box.at(1.0));
  harness.run(1);
  const graph::Value second = harness.output_value("vpls");
  EXPECT_NE(second.data, first.data) << "traced again";
  EXPECT_TRUE(same_bits(second.as<AnchorVpls>()->lights, first.as<AnchorVpls>()->lights));
  EXPECT_EQ(second.version, first.version) << "equal lighting publishes the same version";
  EXPECT_EQ(harness.output_value("dynamic_vpls").version, first_dynamic.version);
  EXPECT_GT(anchor_power(first.as<AnchorVpls>()->lights).y, 0.0);
}

TEST(PhotonTraceNode, MovingObjectKeepsAnchorsAndChangesOnlyNearbyIntensities) {
  BoxOptions box_options;
  box_options.dynamic_cube = true;
  const Fixture box(box_options);
  auto parameters = node_parameters();
  parameters["photons"] = "60000";
  parameters["anchors"] = "800";
  graph::NodeHarness harness(photon_trace_descriptor(), parameters);
  std::vector<std::vector<Vpl>> frames;
  std::vector<std::uint64_t> versions;
  // The cube slides 0.02 per frame along x at y 0..0.2, z 0.4..0.6.
  for (int frame = 0; frame < 3; ++frame) {
    harness.set_input<accel::AccelState>("accel", box.at(0.1 * frame));
    harness.run(frame);
    frames.push_back(harness.output<AnchorVpls>("vpls")->lights);
    versions.push_back(harness.output_value("vpls").version);
    EXPECT_GT(harness.counter("dynamic_vpls"), 0.0);
  }
  EXPECT_NE(versions[0], versions[1]);
  for (std::size_t i = 0; i < frames[0].size(); ++i) {
    ASSERT_EQ(frames[1][i].position, frames[0][i].position) << "anchors never move";
    ASSERT_EQ(frames[1][i].normal, frames[0][i].normal);
  }
  // Mean change of intensity (luminance) near the cube's path and far from it, relative to
  // the mean intensity.
  double near_change = 0.0, far_change = 0.0, mean = 0.0;
  int near_count = 0, far_count = 0;
  for (std::size_t i = 0; i < frames[0].size(); ++i) {
    const glm::vec3 p = frames[0][i].position;
    const double change = std::abs(luminance(frames[1][i].intensity) - luminance(frames[0][i].intensity));
    mean += luminance(frames[0][i].intensity);
    const float distance = glm::length(glm::vec2(p.x - 0.31f, p.z - 0.5f));
    if (p.y < 0.35f && distance < 0.25f) {
      near_change += change;
      ++near_count;
    } else if (distance > 0.45f || p.y > 0.6f) {
      far_change += change;
      ++far_count;
    }
  }
  mean /= static_cast<double>(frames[0].size());
  near_change /= near_count;
  far_change /= far_count;
  ASSERT_GT(near_count, 10);
  ASSERT_GT(far_count, 100);
  // Measured: near anchors change 26 times as much as far ones.
  EXPECT_GT(near_change, 4.0 * far_change) << "near " << near_change << " far " << far_change;
  EXPECT_LT(far_change, 0.05 * mean) << "far anchors change by a few percent at most";
  // Smooth: a second step of the same size changes about as much as the first, not more.
  double step_one = 0.0, step_two = 0.0;
  for (std::size_t i = 0; i < frames[0].size(); ++i) {
    step_one += std::abs(luminance(frames[1][i].intensity) - luminance(frames[0][i].intensity));
    step_two += std::abs(luminance(frames[2][i].intensity) - luminance(frames[1][i].intensity));
  }
  EXPECT_LT(step_two, 2.0 * step_one);
  EXPECT_LT(step_one / frames[0].size(), 0.1 * mean);
}

TEST(PhotonTraceNode, NoLightsOrZeroAlbedoGiveZeroIntensitiesAndNoNan) {
  BoxOptions dark;
  dark.emitter = false;
  dark.dynamic_cube = true;
  BoxOptions black;
  black.albedo = "0";
  black.cube_albedo = "0";
  black.dynamic_cube = true;
  for (const BoxOptions& options : {dark, black}) {
    const Fixture box(options);
    graph::NodeHarness harness(photon_trace_descriptor(), node_parameters());
    harness.set_input<accel::AccelState>("accel", box.at(0.0));
    harness.run(0);
    const auto vpls = harness.output<AnchorVpls>("vpls");
    ASSERT_EQ(vpls->lights.size(), 400u) << "anchors stay in the list";
    for (const Vpl& vpl : vpls->lights) {
      EXPECT_EQ(vpl.intensity, glm::vec3(0.0f));
      EXPECT_TRUE(std::isfinite(vpl.position.x) && std::isfinite(vpl.normal.y));
    }
    for (const Vpl& vpl : harness.output<DynamicVpls>("dynamic_vpls")->lights) EXPECT_EQ(vpl.intensity, glm::vec3(0.0f));
  }
  // Black walls stop every path at its first hit.
  const Fixture box(black);
  graph::NodeHarness harness(photon_trace_descriptor(), node_parameters());
  harness.set_input<accel::AccelState>("accel", box.at(0.0));
  harness.run(0);
  EXPECT_EQ(harness.counter("photon_hits"), 20000.0);
}

TEST(PhotonTraceNode, SceneWithoutStaticSurfacesHasNoAnchors) {
  const char* yaml = R"(
materials:
  lamp: {albedo: 0.5, emission: 1}
objects:
  - {name: ball, sphere: {radius: 0.5}, material: lamp, animation: {keys: [{time: 0, translate: [0, 0, 0]}, {time: 1, translate: [1, 0, 0]}]}}
camera:
  keys: [{time: 0, position: [0, 0, 3], target: [0, 0, 0]}]
)";
  const auto scene = scene::load_scene_from_string(yaml, "no_static.yaml");
  accel::SceneAccel accel(scene);
  graph::NodeHarness harness(photon_trace_descriptor(), node_parameters());
  harness.set_input<accel::AccelState>("accel", accel.update(scene->state_at(0.0)));
  harness.run(0);
  EXPECT_TRUE(harness.output<AnchorVpls>("vpls")->lights.empty());
  EXPECT_EQ(harness.counter("anchors"), 0.0);
}

}  // namespace
}  // namespace r2m::light
