// brute_force's bias compensation: the energy the distance clamp takes from the VPLs next to
// a point comes back by path tracing, so that a clamp wide enough to remove the corner
// blotches no longer darkens the corners.
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>

#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>

#include "graph/harness.h"
#include "nodes/accel/accel_payloads.h"
#include "nodes/camera/camera_payloads.h"
#include "nodes/image/image_payloads.h"
#include "nodes/light/halton.h"
#include "nodes/light/light_payloads.h"
#include "nodes/light/light_tree.h"
#include "nodes/light/photon_tracing.h"
#include "nodes/shade/brute_force.h"
#include "nodes/shade/cached_indirect.h"
#include "nodes/shade/shading_fixture.h"

namespace r2m::shade {
namespace {

std::filesystem::path source_dir() {
  const char* dir = std::getenv("R2M_SOURCE_DIR");
  return dir ? dir : R2M_SOURCE_DIR_FALLBACK;
}

struct Lit {
  std::shared_ptr<const scene::Scene> scene;
  std::unique_ptr<accel::SceneAccel> scene_accel;
  fixture::Frame frame;
  std::shared_ptr<const light::LightTree> tree;
};

Lit cornell_box(int size, int anchors) {
  Lit lit;
  lit.scene = scene::load_scene(source_dir() / "scenes/cornell-box-static.yaml");
  lit.scene_accel = std::make_unique<accel::SceneAccel>(lit.scene);
  lit.frame = fixture::trace_frame(*lit.scene, *lit.scene_accel, 0.0, size, size);
  // Photon-traced anchors over four bounces, as the pipelines have them: the compensation finds
  // the light of a surface as all of its bounces, which only VPLs of all bounces match (the
  // fixture's one-bounce anchors would leave the compensation a bounce more than the clamp took).
  const light::AnchorSet set = light::sample_anchors(*lit.frame.accel, static_cast<std::size_t>(anchors), 0);
  light::PhotonOptions options;
  options.photons = 200000;
  options.bounces = 4;
  const light::PhotonResult photons = light::trace_photons(*lit.frame.accel, set, light::HaltonSequence(0), options);
  lit.tree = std::make_shared<light::LightTree>(
      light::LightTree::build(light::anchor_lights(set, photons.anchor_flux), {.seed = 0}));
  return lit;
}

// The mean indirect luminance over the visible pixels, and the largest pixel's.
struct Level {
  double mean = 0, max = 0;
};

Level shade(const graph::NodeDescriptor& descriptor, const Lit& lit, std::map<std::string, std::string> parameters) {
  graph::NodeHarness harness(descriptor, parameters);
  harness.set_input<accel::AccelState>("accel", lit.frame.accel);
  harness.set_input<camera::GBuffer>("gbuffer", lit.frame.gbuffer);
  harness.set_input<light::LightTree>("tree", lit.tree);
  if (descriptor.find_input("threshold")) harness.set_empty_input("threshold");
  harness.run(0);
  const auto image = harness.output<image::RadianceImage>("radiance");
  Level level;
  std::size_t visible = 0;
  for (std::size_t p = 0; p < image->pixels.size(); ++p) {
    if (!lit.frame.gbuffer->hit(p)) continue;
    const double y = image::luminance(image->pixels[p]);
    level.mean += y;
    level.max = std::max(level.max, y);
    ++visible;
  }
  level.mean /= static_cast<double>(visible);
  return level;
}

Level brute_force(const Lit& lit, const std::string& min_distance, const std::string& compensation) {
  return shade(brute_force_descriptor(), lit, {{"min_distance", min_distance}, {"compensation", compensation}});
}

TEST(BiasCompensation, AWideClampLosesNoEnergy) {
  const Lit lit = cornell_box(32, 1500);
  const Level narrow = brute_force(lit, "0.005", "0");
  const Level wide = brute_force(lit, "0.1", "0");
  const Level compensated = brute_force(lit, "0.1", "64");
  std::cout << "mean indirect luminance: clamp 0.005 " << narrow.mean << ", clamp 0.1 " << wide.mean
            << ", clamp 0.1 compensated " << compensated.mean << "\n";
  // The wide clamp alone takes a share that shows; the compensation gives it back.
  EXPECT_LT(wide.mean, 0.97 * narrow.mean);
  EXPECT_NEAR(compensated.mean / narrow.mean, 1.0, 0.015);
}

TEST(BiasCompensation, LightcutsCompensateAsTheBruteForceSumDoes) {
  // In cached_indirect the light at each compensation hit is a lightcut (the relative rule),
  // not every VPL: within the lightcut's own error of the brute-force compensation.
  const Lit lit = cornell_box(32, 1500);
  const Level narrow = brute_force(lit, "0.005", "0");
  const Level truth = brute_force(lit, "0.1", "32");
  for (const char* strategy : {"per_pixel", "irradiance_cache"}) {
    SCOPED_TRACE(strategy);
    const Level wide = shade(cached_indirect_descriptor(), lit, {{"strategy", strategy}, {"min_distance", "0.1"}});
    const Level cut = shade(cached_indirect_descriptor(), lit,
                            {{"strategy", strategy}, {"min_distance", "0.1"}, {"compensation", "32"}});
    EXPECT_LT(wide.mean, 0.97 * narrow.mean);
    EXPECT_NEAR(cut.mean / truth.mean, 1.0, 0.02);
    EXPECT_NEAR(cut.mean / narrow.mean, 1.0, 0.025);
  }
}

TEST(BiasCompensation, SameBitsForAnyThreadCount) {
  const Lit lit = cornell_box(16, 300);
  std::vector<glm::vec3> images[2];
  for (int threads : {1, 2}) {
    const oneapi::tbb::global_control limit(oneapi::tbb::global_control::max_allowed_parallelism, threads);
    graph::NodeHarness harness(brute_force_descriptor(), {{"min_distance", "0.1"}, {"compensation", "8"}});
    harness.set_input<accel::AccelState>("accel", lit.frame.accel);
    harness.set_input<camera::GBuffer>("gbuffer", lit.frame.gbuffer);
    harness.set_input<light::LightTree>("tree", lit.tree);
    harness.run(0);
    images[threads - 1] = harness.output<image::RadianceImage>("radiance")->pixels;
  }
  EXPECT_EQ(images[0], images[1]);
}

}  // namespace
}  // namespace r2m::shade
