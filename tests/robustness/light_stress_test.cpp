// Extremely bright VPLs (robustness), the case the light stage's own degenerate
// tests (coincident, zero-energy, broken normals) leave out: intensities near the top of the
// float range, thirty decades of dynamic range in one tree, and a tree updated a thousand
// times between blinding and dark. Cluster sums, error bounds and cuts must stay finite and
// the cut must stay as accurate as it is at ordinary brightness.
#include <cmath>

#include <gtest/gtest.h>

#include "nodes/light/light_tree.h"
#include "nodes/light/lightcut.h"
#include "nodes/light/synthetic_scene.h"

namespace r2m::light {
namespace {

bool all_finite(const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

float relative_error(const glm::vec3& estimate, const glm::vec3& truth) {
  const float truth_luminance = luminance(truth);
  const float difference = std::abs(luminance(estimate) - truth_luminance);
  return truth_luminance > 0 ? difference / truth_luminance : difference;
}

void expect_finite_tree(const LightTree& tree) {
  for (const LightTreeNode& node : tree.nodes()) {
    ASSERT_TRUE(all_finite(node.intensity)) << "cluster intensity overflowed";
    ASSERT_TRUE(all_finite(node.lower) && all_finite(node.upper));
  }
  EXPECT_TRUE(std::isfinite(tree.total_cost()));
}

// Lightcuts against brute force at every shading point, with the 2 % rule and the distance
// clamp the shaders use; returns the worst relative error.
float worst_cut_error(const LightTree& tree, const std::vector<ShadingPoint>& points) {
  const synthetic::SphereOccluder sphere{glm::vec3(0.5f), 0.2f};
  LightcutScratch scratch;
  float worst = 0;
  for (const ShadingPoint& point : points) {
    const LightcutResult cut = evaluate_lightcut(tree, point, {.min_distance = 0.01f}, kRelativeThreshold, sphere, scratch);
    const LightcutResult truth = evaluate_brute_force(tree, point, 0.01f, sphere);
    EXPECT_TRUE(all_finite(cut.radiance)) << "cut radiance";
    EXPECT_TRUE(all_finite(truth.radiance)) << "brute-force radiance";
    worst = std::max(worst, relative_error(cut.radiance, truth.radiance));
  }
  return worst;
}

std::vector<Vpl> scaled(std::vector<Vpl> lights, float factor) {
  for (Vpl& light : lights) light.intensity *= factor;
  return lights;
}

TEST(BrightVpls, IntensitiesNearTheFloatLimitKeepTheirAccuracy) {
  const std::vector<Vpl> ordinary = synthetic::wall_vpls(800, 1.0f, 11);
  const std::vector<ShadingPoint> points = synthetic::wall_points(200, 1.0f, 12);
  const LightTree reference = LightTree::build(ordinary, {.seed = 3});
  const float ordinary_error = worst_cut_error(reference, points);
  // 1e30 W/sr per unit: the summed tree intensity and the radiance at the clamp distance
  // (1e4 times the intensity) both stay below FLT_MAX (3.4e38).
  for (float factor : {1e20f, 1e30f}) {
    SCOPED_TRACE(factor);
    const LightTree tree = LightTree::build(scaled(ordinary, factor), {.seed = 3});
    expect_finite_tree(tree);
    EXPECT_LE(worst_cut_error(tree, points), std::max(0.1f, 2 * ordinary_error));
  }
}

TEST(BrightVpls, ThirtyDecadesInOneTree) {
  std::vector<Vpl> lights = synthetic::wall_vpls(800, 1.0f, 21);
  for (std::size_t i = 0; i < lights.size(); ++i) lights[i].intensity *= i % 3 == 0 ? 1e15f : i % 3 == 1 ? 1e-15f : 0.0f;
  const LightTree tree = LightTree::build(lights, {.seed = 5});
  expect_finite_tree(tree);
  EXPECT_LE(worst_cut_error(tree, synthetic::wall_points(200, 1.0f, 22)), 0.1f);
}

TEST(BrightVpls, CoincidentBlindingLightsOnAShadingPoint) {
  // 400 lights in one spot, each bright enough that the sum is within a factor 100 of FLT_MAX,
  // and shading points on that spot facing it and facing away.
  const std::vector<Vpl> lights(400, Vpl{{0.5f, 0.0f, 0.5f}, {0, 1, 0}, glm::vec3(1e34f)});
  const LightTree tree = LightTree::build(lights, {.seed = 1});
  expect_finite_tree(tree);
  std::vector<ShadingPoint> points = synthetic::wall_points(50, 1.0f, 7);
  points.push_back({{0.5f, 0.0f, 0.5f}, {0, 1, 0}, glm::vec3(0.8f)});
  points.push_back({{0.5f, 0.0f, 0.5f}, {0, -1, 0}, glm::vec3(0.8f)});
  points.push_back({{0.5f, 1.0f, 0.5f}, {0, -1, 0}, glm::vec3(0.8f)});
  LightcutScratch scratch;
  for (const ShadingPoint& point : points) {
    const LightcutResult cut =
        evaluate_lightcut(tree, point, {.min_distance = 0.01f}, kRelativeThreshold, synthetic::Unoccluded{}, scratch);
    EXPECT_TRUE(all_finite(cut.radiance));
    EXPECT_TRUE(glm::all(glm::greaterThanEqual(cut.radiance, glm::vec3(0.0f))));
  }
}

TEST(BrightVpls, ThousandUpdatesBetweenBlindingAndDarkStayExact) {
  const std::vector<Vpl> lights = synthetic::wall_vpls(600, 1.0f, 31);
  LightTree tree = LightTree::build(lights, {.seed = 4});
  std::vector<glm::vec3> intensities(lights.size());
  for (int update = 0; update < 1000; ++update) {
    // Alternate which half of the lights is blinding and which is dark, so that every update
    // swaps representatives and subtracts huge sums from huge sums.
    for (std::size_t i = 0; i < lights.size(); ++i)
      intensities[i] = (i + update) % 2 == 0 ? lights[i].intensity * 1e30f : glm::vec3(0.0f);
    tree.update_intensities(intensities);
  }
  expect_finite_tree(tree);
  // Back to ordinary intensities: the cluster sums must hold no residue of the blinding ones.
  std::vector<glm::vec3> ordinary(lights.size());
  for (std::size_t i = 0; i < lights.size(); ++i) ordinary[i] = lights[i].intensity;
  tree.update_intensities(ordinary);
  glm::dvec3 sum(0.0);
  for (const glm::vec3& value : ordinary) sum += glm::dvec3(value);
  const glm::vec3 root = tree.node(tree.root()).intensity;
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(root[c], sum[c], 1e-5 * sum[c]) << "channel " << c;
  EXPECT_LE(worst_cut_error(tree, synthetic::wall_points(200, 1.0f, 32)), 0.1f);
}

}  // namespace
}  // namespace r2m::light
