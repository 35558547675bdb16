#include "nodes/light/lightcut.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <random>

#include <numbers>

#include <gtest/gtest.h>

#include "nodes/light/synthetic_scene.h"

namespace r2m::light {
namespace {

bool all_finite(const glm::vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

float relative_error(const glm::vec3& estimate, const glm::vec3& truth) {
  const float reference = luminance(truth);
  const float difference = std::abs(luminance(estimate) - reference);
  if (reference <= 0.0f) return difference > 0.0f ? 1.0f : 0.0f;
  return difference / reference;
}

// Counts its calls, so tests can check the reported shadow-ray count.
template <class Inner>
struct CountingVisibility {
  Inner inner;
  std::uint32_t* calls;
  bool operator()(const glm::vec3& from, const glm::vec3& to) const {
    ++*calls;
    return inner(from, to);
  }
};

TEST(LightcutBounds, EveryClusterBoundDominatesItsLightsAndItsEstimate) {
  for (float omni_fraction : {0.0f, 0.2f}) {
    std::vector<Vpl> lights = synthetic::wall_vpls(400, 1.0f, 31, omni_fraction);
    std::mt19937_64 random(8);
    std::normal_distribution<float> normal(0.0f, 1.0f);
    for (std::size_t i = 0; i < lights.size(); i += 3)
      lights[i].normal = glm::normalize(glm::vec3(normal(random), normal(random), normal(random)));
    const LightTree tree = LightTree::build(lights, {.seed = 4});
    const float min_distance_squared = 1e-4f;
    // Points on the walls and inside the box, with random normals: bounds must hold anywhere.
    std::vector<ShadingPoint> points = synthetic::wall_points(40, 1.0f, 77);
    for (int i = 0; i < 40; ++i) {
      std::uniform_real_distribution<float> unit(0.0f, 1.0f);
      points.push_back({{unit(random), unit(random), unit(random)},
                        glm::normalize(glm::vec3(normal(random), normal(random), normal(random))),
                        glm::vec3(0.5f)});
    }
    for (const ShadingPoint& point : points) {
      const Frame frame(point.normal);
      const glm::vec3 weighted_albedo = point.albedo / 3.14159265f * kLuminanceWeights;
      std::vector<double> exact(tree.node_count());
      for (std::uint32_t i = 0; i < tree.node_count(); ++i) {
        const LightTreeNode& node = tree.node(i);
        if (tree.is_leaf(i)) {
          exact[i] = glm::dot(weighted_albedo, node.intensity) *
                     unshadowed_geometry(point.position, point.normal, tree.emitter(i),
                                                 min_distance_squared);
          continue;
        }
        exact[i] = exact[node.first_child] + exact[node.second_child];
        const float bound =
            error_bound(node, point.position, frame, weighted_albedo, min_distance_squared);
        const double estimate =
            glm::dot(weighted_albedo, node.intensity) *
            unshadowed_geometry(point.position, point.normal,
                                        tree.emitter(node.representative), min_distance_squared);
        EXPECT_GE(bound * (1.0 + 1e-4) + 1e-12, exact[i]) << "node " << i;
        EXPECT_GE(bound * (1.0 + 1e-4) + 1e-12, estimate) << "node " << i;
      }
    }
  }
}

// The walk bounds both children of a record at once (vector lanes), with cone frames computed
// at build time; the cuts stay those of the node-by-node bound only if both give the same bits.
TEST(LightcutBounds, WalkRecordsGiveTheNodesBoundsBitForBit) {
  std::vector<Vpl> lights = synthetic::wall_vpls(600, 1.0f, 33, 0.1f);
  std::mt19937_64 random(12);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  for (std::size_t i = 0; i < lights.size(); i += 4)
    lights[i].normal = glm::normalize(glm::vec3(normal(random), normal(random), normal(random)));
  LightTree tree = LightTree::build(lights, {.seed = 5});
  std::vector<glm::vec3> dimmer(lights.size());
  for (std::size_t i = 0; i < lights.size(); ++i) dimmer[i] = lights[i].intensity * (i % 3 == 0 ? 0.1f : 1.0f);
  for (int update = 0; update < 2; ++update) {
    if (update == 1) {
      ASSERT_GT(tree.update_intensities(dimmer), 0u) << "the records must follow swaps";
    }
    for (const ShadingPoint& point : synthetic::wall_points(30, 1.0f, 34)) {
      const Frame frame(point.normal);
      const glm::vec3 weighted_albedo = point.albedo * std::numbers::inv_pi_v<float> * kLuminanceWeights;
      const auto bound_of_node = [&](std::uint32_t index) {
        return error_bound(tree.node(index), point.position, frame, weighted_albedo, 1e-4f);
      };
      const BoundPoint at{point.position, frame, weighted_albedo, 1e-4f};
      const auto same_bits = [](float a, float b) { return std::bit_cast<std::uint32_t>(a) == std::bit_cast<std::uint32_t>(b); };
      float bounds[2];
      children_error_bounds(tree.root_record(), at, bounds);
      EXPECT_EQ(tree.root_record().node[0], tree.root());
      EXPECT_TRUE(same_bits(bounds[0], bound_of_node(tree.root()))) << bounds[0] << " " << bound_of_node(tree.root());
      for (std::uint32_t i = tree.light_count(); i < tree.node_count(); ++i) {
        const LightTreeNode& node = tree.node(i);
        const NodeChildren& children = tree.children_of(i);
        ASSERT_EQ(children.node[0], node.first_child);
        ASSERT_EQ(children.node[1], node.second_child);
        EXPECT_EQ(children.node_intensity, node.intensity);
        const EmitterGeometry& second = tree.emitter(tree.node(node.second_child).representative);
        EXPECT_EQ(children.second_emitter.position, second.position);
        EXPECT_EQ(children.second_emitter.normal, second.normal);
        EXPECT_EQ(children.second_emitter.kind, second.kind);
        children_error_bounds(children, at, bounds);
        for (int c = 0; c < 2; ++c) {
          EXPECT_EQ(children.child_intensity(c), tree.node(children.node[c]).intensity);
          EXPECT_TRUE(same_bits(bounds[c], bound_of_node(children.node[c])))
              << "node " << children.node[c] << ": " << bounds[c] << " against " << bound_of_node(children.node[c]);
        }
      }
    }
  }
}

// The cut's priority queue pops in the order "largest bound first, ties to the smaller node",
// whatever the sequence of pushes and pops (ties, zeros of both signs, a heap that empties).
TEST(LightcutHeap, PopsInBoundThenNodeOrder) {
  std::mt19937_64 random(21);
  std::uniform_int_distribution<int> coarse(0, 6);
  std::uniform_real_distribution<float> fine(0.0f, 1e3f);
  detail::CutHeap heap;
  for (int round = 0; round < 50; ++round) {
    heap.reset(400);
    std::vector<std::pair<float, std::uint32_t>> reference;  // what should be in the heap
    std::uint32_t next_node = 0;
    for (int step = 0; step < 600; ++step) {
      if (reference.size() < 400 && (reference.empty() || random() % 3 != 0)) {
        const int kind = coarse(random);
        const float bound = kind == 0 ? -0.0f : kind == 1 ? 0.0f : kind == 2 ? 1.5f : fine(random);
        const std::uint32_t node = (next_node++ * 7919u) % 100000u;
        heap.push({detail::CutHeap::key(bound, node), node});
        reference.push_back({bound, node});
        continue;
      }
      const auto best = std::min_element(reference.begin(), reference.end(), [](const auto& a, const auto& b) {
        return a.first > b.first || (a.first == b.first && a.second < b.second);
      });
      ASSERT_EQ(detail::CutHeap::bound_of(heap.top()), best->first);
      const detail::CutHeap::Entry popped = heap.pop();
      ASSERT_EQ(detail::CutHeap::node_of(popped), best->second);
      EXPECT_EQ(popped.geometry_slot, best->second);
      reference.erase(best);
      ASSERT_EQ(heap.size(), reference.size());
    }
  }
}

struct AccuracyCase {
  const char* name;
  float scale;
  bool occluded;
  float omni_fraction;
  TreeBuild build;
};

struct ErrorStatistics {
  float median = 0.0f, p98 = 0.0f;
  double mean_cut = 0.0;
};

ErrorStatistics lightcut_errors(const AccuracyCase& c, float relative_threshold) {
  const std::vector<Vpl> lights = synthetic::wall_vpls(3000, c.scale, 5, c.omni_fraction);
  const LightTree tree = LightTree::build(lights, {.method = c.build, .seed = 3});
  const std::vector<ShadingPoint> points = synthetic::wall_points(400, c.scale, 6);
  const LightcutOptions options{.min_distance = 0.01f * tree.diagonal(),
                                .relative_threshold = relative_threshold};
  const synthetic::SphereOccluder sphere{glm::vec3(0.5f * c.scale), 0.25f * c.scale};
  const auto visible = [&](const glm::vec3& from, const glm::vec3& to) {
    return !c.occluded || sphere(from, to);
  };
  LightcutScratch scratch;
  std::vector<float> errors;
  ErrorStatistics statistics;
  for (const ShadingPoint& point : points) {
    std::uint32_t calls = 0;
    const LightcutResult cut =
        evaluate_lightcut(tree, point, options, kRelativeThreshold,
                          CountingVisibility<decltype(visible)>{visible, &calls}, scratch);
    const LightcutResult truth = evaluate_brute_force(tree, point, options.min_distance, visible);
    EXPECT_TRUE(all_finite(cut.radiance));
    EXPECT_EQ(cut.shadow_rays, calls);
    EXPECT_LE(cut.shadow_rays, cut.cut_size) << "one new shadow ray per refinement at most";
    EXPECT_LE(cut.cut_size, options.max_cut);
    errors.push_back(relative_error(cut.radiance, truth.radiance));
    statistics.mean_cut += cut.cut_size;
  }
  std::sort(errors.begin(), errors.end());
  statistics.median = errors[errors.size() / 2];
  statistics.p98 = errors[errors.size() * 98 / 100];
  statistics.mean_cut /= static_cast<double>(points.size());
  // A cut that simply enumerated the lights would be exact; it must stay far smaller.
  EXPECT_LT(statistics.mean_cut, 0.25 * lights.size()) << c.name;
  return statistics;
}

class LightcutAccuracy : public ::testing::TestWithParam<AccuracyCase> {};

// Errors against brute force over the same VPLs. The 2 % rule bounds each cluster's error
// by 2 % of the estimate, not the sum over the cut: on these scenes (every point lit by
// thousands of comparable VPLs) the median error is about 1 %, but the 98th percentile is
// 3–5 % (see bench/light_tree_bench). A 0.5 % rule brings 98 % of points within 2 %.
TEST_P(LightcutAccuracy, ErrorsStayNearTheThreshold) {
  const AccuracyCase& c = GetParam();
  const ErrorStatistics weber = lightcut_errors(c, 0.02f);
  EXPECT_LE(weber.median, 0.02f) << c.name;
  EXPECT_LE(weber.p98, 0.06f) << c.name;
  const ErrorStatistics strict = lightcut_errors(c, 0.005f);
  EXPECT_LE(strict.p98, 0.02f) << c.name;
  EXPECT_GT(strict.mean_cut, weber.mean_cut) << c.name;
}

INSTANTIATE_TEST_SUITE_P(
    Scenes, LightcutAccuracy,
    ::testing::Values(AccuracyCase{"open", 1.0f, false, 0.0f, TreeBuild::greedy},
                      AccuracyCase{"occluded", 1.0f, true, 0.0f, TreeBuild::greedy},
                      AccuracyCase{"occluded_top_down", 1.0f, true, 0.0f, TreeBuild::top_down},
                      AccuracyCase{"omni_mix", 1.0f, true, 0.1f, TreeBuild::greedy},
                      AccuracyCase{"huge", 1e5f, true, 0.0f, TreeBuild::greedy},
                      AccuracyCase{"tiny", 1e-3f, true, 0.0f, TreeBuild::greedy}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(Lightcut, AbsoluteThresholdsAndMaxCutSteerTheCut) {
  const std::vector<Vpl> lights = synthetic::wall_vpls(2000, 1.0f, 15);
  const LightTree tree = LightTree::build(lights, {.seed = 1});
  const std::vector<ShadingPoint> points = synthetic::wall_points(50, 1.0f, 16);
  LightcutScratch scratch;
  const LightcutOptions options{.min_distance = 0.01f * tree.diagonal()};
  const synthetic::Unoccluded visible;
  for (const ShadingPoint& point : points) {
    const LightcutResult truth = evaluate_brute_force(tree, point, options.min_distance, visible);
    const float reference = luminance(truth.radiance);
    std::uint32_t previous_cut = 0xffffffffu;
    for (float fraction : {0.001f, 0.01f, 0.1f, 1.0f}) {
      const LightcutResult cut =
          evaluate_lightcut(tree, point, options, fraction * reference, visible, scratch);
      EXPECT_LE(cut.cut_size, previous_cut) << "a looser threshold never needs a larger cut";
      previous_cut = cut.cut_size;
    }
    const LightcutResult exhaustive = evaluate_lightcut(
        tree, point, {.min_distance = options.min_distance, .max_cut = 100000}, 0.0f, visible, scratch);
    EXPECT_LE(relative_error(exhaustive.radiance, truth.radiance), 1e-4f)
        << "a zero threshold refines until only exact clusters are left";
    const LightcutResult capped = evaluate_lightcut(
        tree, point, {.min_distance = options.min_distance, .max_cut = 10}, 0.0f, visible, scratch);
    EXPECT_EQ(capped.cut_size, 10u);
  }
}

// shade::surface_lightcut picks an absolute threshold's cut first and traces it afterwards:
// that is only the same lightcut if select_cut picks exactly evaluate_lightcut's clusters,
// under both stopping rules, whatever the occluders.
TEST(Lightcut, SelectCutPicksTheSequentialCut) {
  const std::vector<Vpl> lights = synthetic::wall_vpls(2000, 1.0f, 25);
  const LightTree tree = LightTree::build(lights, {.seed = 3});
  const std::vector<ShadingPoint> points = synthetic::wall_points(60, 1.0f, 26);
  const synthetic::SphereOccluder sphere{glm::vec3(0.5f), 0.2f};
  const float min_distance = 0.01f * tree.diagonal();
  const float min_distance_squared = clamp_distance_squared(min_distance);
  LightcutScratch sequential_scratch, selected;
  for (StoppingRule stopping : {StoppingRule::worst_cluster, StoppingRule::cut_error}) {
    const LightcutOptions options{.min_distance = min_distance, .max_cut = 400, .stopping = stopping};
    for (const ShadingPoint& point : points) {
      const float reference = luminance(evaluate_brute_force(tree, point, min_distance, sphere).radiance);
      for (float fraction : {0.0f, 0.003f, 0.02f, 0.3f}) {
        const LightcutResult sequential =
            evaluate_lightcut(tree, point, options, fraction * reference, sphere, sequential_scratch);
        const std::uint32_t size = select_cut(tree, point, options, fraction * reference, selected);
        ASSERT_EQ(size, sequential.cut_size);
        ASSERT_EQ(selected.cut.size(), size);
        glm::dvec3 total(0.0);
        for (std::uint32_t node : selected.cut) {
          const EmitterGeometry& emitter = tree.emitter(tree.node(node).representative);
          float g = unshadowed_geometry(point.position, point.normal, emitter, min_distance_squared);
          if (g > 0.0f && !sphere(point.position, emitter.position)) g = 0.0f;
          total += static_cast<double>(g) * glm::dvec3(tree.node(node).intensity);
        }
        const glm::vec3 radiance = point.albedo * std::numbers::inv_pi_v<float> * glm::vec3(total);
        EXPECT_LE(relative_error(radiance, sequential.radiance), 1e-4f);
      }
    }
  }
}

TEST(Lightcut, SameTreeSameSeedSameResults) {
  const std::vector<Vpl> lights = synthetic::wall_vpls(2000, 1.0f, 41);
  const std::vector<ShadingPoint> points = synthetic::wall_points(100, 1.0f, 42);
  const synthetic::SphereOccluder sphere{glm::vec3(0.5f), 0.2f};
  const auto run = [&](std::uint64_t seed) {
    const LightTree tree = LightTree::build(lights, {.seed = seed});
    LightcutScratch scratch;
    std::vector<LightcutResult> results;
    for (const ShadingPoint& point : points)
      results.push_back(evaluate_lightcut(tree, point, {.min_distance = 0.01f * tree.diagonal()},
                                          kRelativeThreshold, sphere, scratch));
    return results;
  };
  const auto first = run(9), second = run(9), other = run(10);
  int differing = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    EXPECT_EQ(first[i].radiance, second[i].radiance);
    EXPECT_EQ(first[i].cut_size, second[i].cut_size);
    EXPECT_EQ(first[i].shadow_rays, second[i].shadow_rays);
    differing += first[i].radiance != other[i].radiance;
  }
  EXPECT_GT(differing, 0) << "the seed is what decorrelates representatives";
}

TEST(Lightcut, DegenerateInputsStayFinite) {
  const synthetic::SphereOccluder sphere{glm::vec3(0.5f), 0.2f};
  std::vector<std::vector<Vpl>> scenes;
  scenes.push_back(std::vector<Vpl>(500, Vpl{{0.5f, 0.0f, 0.5f}, {0, 1, 0}, {1, 1, 1}}));
  scenes.push_back(std::vector<Vpl>(500, Vpl{{0.5f, 0.0f, 0.5f}, {0, 1, 0}, {0, 0, 0}}));
  std::vector<Vpl> mixed = synthetic::wall_vpls(500, 1.0f, 3, 0.1f);
  for (std::size_t i = 0; i < mixed.size(); i += 2) mixed[i].intensity = glm::vec3(0.0f);
  scenes.push_back(mixed);
  scenes.push_back({});

  for (const auto& lights : scenes) {
    const LightTree tree = LightTree::build(lights, {.seed = 2});
    std::vector<ShadingPoint> points = synthetic::wall_points(50, 1.0f, 4);
    // Shading points exactly on VPLs, facing them or not, and on the coincident cluster.
    for (std::size_t i = 0; i < std::min<std::size_t>(lights.size(), 20); ++i)
      points.push_back({lights[i].position, lights[i].normal, glm::vec3(0.7f)});
    points.push_back({{0.5f, 0.0f, 0.5f}, {0, 1, 0}, glm::vec3(1.0f)});
    points.push_back({{0.5f, 0.0f, 0.5f}, {0, -1, 0}, glm::vec3(1.0f)});
    LightcutScratch scratch;
    for (float min_distance : {0.01f, 0.0f}) {
      for (const ShadingPoint& point : points) {
        const LightcutResult cut =
            evaluate_lightcut(tree, point, {.min_distance = min_distance}, kRelativeThreshold,
                              sphere, scratch);
        const LightcutResult truth = evaluate_brute_force(tree, point, min_distance, sphere);
        EXPECT_TRUE(all_finite(cut.radiance) && all_finite(truth.radiance));
        EXPECT_TRUE(glm::all(glm::greaterThanEqual(cut.radiance, glm::vec3(0.0f))));
        if (min_distance > 0.0f) {
          EXPECT_LE(relative_error(cut.radiance, truth.radiance), 0.1f);
        }
      }
    }
  }
}

TEST(Lightcut, LooseVplsMatchTheTreeBruteForce) {
  const std::vector<Vpl> lights = synthetic::wall_vpls(300, 1.0f, 51, 0.2f);
  const LightTree tree = LightTree::build(lights, {.seed = 1});
  const synthetic::SphereOccluder sphere{glm::vec3(0.5f), 0.2f};
  for (const ShadingPoint& point : synthetic::wall_points(30, 1.0f, 52)) {
    const LightcutResult from_tree = evaluate_brute_force(tree, point, 0.01f, sphere);
    const LightcutResult loose = evaluate_vpls(lights, point, 0.01f, sphere);
    EXPECT_EQ(from_tree.radiance, loose.radiance);
    EXPECT_EQ(from_tree.shadow_rays, loose.shadow_rays);
  }
}

}  // namespace
}  // namespace r2m::light
