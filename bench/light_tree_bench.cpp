// Light tree and lightcut study: build time of the greedy and top-down builders,
// per-frame update time, lightcut throughput and mean cut size, and the lightcut error against
// brute force, for VPL counts of the Cornell box (2,000), Sponza/Sibenik (9,000) and a large
// set (150,000). Synthetic scene: VPLs and shading points on the walls of an open box, with an
// analytic sphere occluder. Plain program; run it without arguments (optional: VPL counts).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "nodes/light/light_tree.h"
#include "nodes/light/lightcut.h"
#include "nodes/light/synthetic_scene.h"
#include "bench/machine.h"

namespace {

using namespace r2m::light;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

using r2m::bench::cpu_model;

struct CutFigures {
  double evaluations_per_second = 0.0;
  double evaluations_per_second_one_thread = 0.0;
  double mean_cut = 0.0;
  double mean_shadow_rays = 0.0;
  double within_two_percent = 0.0;  // fraction of points with relative error <= 2 %
  double median_error = 0.0, p98_error = 0.0;
};

CutFigures measure_cuts(const LightTree& tree, const std::vector<ShadingPoint>& points,
                        std::size_t error_points, const synthetic::SphereOccluder& occluder) {
  const LightcutOptions options{.min_distance = 0.01f * tree.diagonal()};
  CutFigures figures;
  std::vector<LightcutResult> results(points.size());
  tbb::enumerable_thread_specific<LightcutScratch> scratches;
  const auto start = Clock::now();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, points.size(), 64),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      LightcutScratch& scratch = scratches.local();
                      for (std::size_t i = range.begin(); i != range.end(); ++i)
                        results[i] = evaluate_lightcut(tree, points[i], options, kRelativeThreshold,
                                                       occluder, scratch);
                    });
  figures.evaluations_per_second = static_cast<double>(points.size()) / seconds_since(start);
  {
    LightcutScratch scratch;
    const std::size_t count = std::min<std::size_t>(points.size(), 5000);
    const auto single = Clock::now();
    for (std::size_t i = 0; i < count; ++i)
      results[i] = evaluate_lightcut(tree, points[i], options, kRelativeThreshold, occluder, scratch);
    figures.evaluations_per_second_one_thread = static_cast<double>(count) / seconds_since(single);
  }
  for (const LightcutResult& result : results) {
    figures.mean_cut += result.cut_size;
    figures.mean_shadow_rays += result.shadow_rays;
  }
  figures.mean_cut /= static_cast<double>(results.size());
  figures.mean_shadow_rays /= static_cast<double>(results.size());

  std::vector<double> errors(error_points);
  tbb::parallel_for(std::size_t{0}, error_points, [&](std::size_t i) {
    const LightcutResult truth = evaluate_brute_force(tree, points[i], options.min_distance, occluder);
    const double reference = luminance(truth.radiance);
    const double difference = std::abs(luminance(results[i].radiance) - reference);
    errors[i] = reference > 0.0 ? difference / reference : (difference > 0.0 ? 1.0 : 0.0);
  });
  std::sort(errors.begin(), errors.end());
  figures.within_two_percent =
      static_cast<double>(std::upper_bound(errors.begin(), errors.end(), 0.02) - errors.begin()) /
      static_cast<double>(errors.size());
  figures.median_error = errors[errors.size() / 2];
  figures.p98_error = errors[errors.size() * 98 / 100];
  return figures;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::size_t> counts = {2000, 9000, 150000};
  if (argc > 1) {
    counts.clear();
    for (int i = 1; i < argc; ++i) counts.push_back(std::stoul(argv[i]));
  }
  std::printf("machine: %s, %u hardware threads\n", cpu_model().c_str(),
              std::thread::hardware_concurrency());
  std::printf("scene: VPLs and shading points on the 5 walls of a unit box, sphere occluder r=0.25,"
              " d_min = 1%% of the diagonal, 2%% rule, max cut 1000\n\n");
  std::printf("%8s %-9s %9s %10s %8s %12s %12s %9s %9s %8s %8s %8s\n", "VPLs", "build", "build_ms",
              "update_ms", "swaps", "cuts/s", "cuts/s(1t)", "mean_cut", "rays", "<=2%", "median",
              "p98");
  const synthetic::SphereOccluder occluder{glm::vec3(0.5f), 0.25f};
  const std::vector<ShadingPoint> points = synthetic::wall_points(20000, 1.0f, 2);
  for (std::size_t count : counts) {
    const std::vector<Vpl> lights = synthetic::wall_vpls(count, 1.0f, 1);
    for (TreeBuild method : {TreeBuild::greedy, TreeBuild::top_down}) {
      const auto build_start = Clock::now();
      LightTree tree = LightTree::build(lights, {.method = method, .seed = 7});
      const double build_ms = 1e3 * seconds_since(build_start);

      // Updates as photon splatting would produce them: every intensity drifts a little.
      std::mt19937_64 random(5);
      std::uniform_real_distribution<float> drift(0.9f, 1.1f);
      std::vector<glm::vec3> intensities(lights.size());
      constexpr int kUpdates = 20;
      double update_seconds = 0.0;
      std::uint64_t swaps = 0;
      for (int update = 0; update < kUpdates; ++update) {
        for (std::size_t i = 0; i < lights.size(); ++i) intensities[i] = lights[i].intensity * drift(random);
        const auto update_start = Clock::now();
        swaps += tree.update_intensities(intensities);
        update_seconds += seconds_since(update_start);
      }
      tree.update_intensities(std::vector<glm::vec3>(intensities.size()));  // reset below
      for (std::size_t i = 0; i < lights.size(); ++i) intensities[i] = lights[i].intensity;
      tree.update_intensities(intensities);

      const std::size_t error_points = count >= 100000 ? 300 : 2000;
      const CutFigures figures = measure_cuts(tree, points, error_points, occluder);
      std::printf("%8zu %-9s %9.1f %10.3f %8.0f %12.0f %12.0f %9.1f %9.1f %7.1f%% %7.2f%% %7.2f%%\n",
                  count, method == TreeBuild::greedy ? "greedy" : "top_down", build_ms,
                  1e3 * update_seconds / kUpdates, static_cast<double>(swaps) / kUpdates,
                  figures.evaluations_per_second, figures.evaluations_per_second_one_thread,
                  figures.mean_cut, figures.mean_shadow_rays, 100.0 * figures.within_two_percent,
                  100.0 * figures.median_error, 100.0 * figures.p98_error);
      std::fflush(stdout);
    }
  }
  std::printf("\nupdate_ms and swaps: mean per update over %d updates with ±10%% drift of every"
              " intensity; <=2%%, median, p98: relative luminance error against brute force.\n", 20);
  return 0;
}
