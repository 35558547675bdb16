// photon_trace cost: anchor placement (once per animation) and one frame of photon
// tracing + splatting, on the Cornell box (2,000 anchors, 3·10^5 photons) and, with
// R2M_ASSETS, Sponza (8,900 anchors, 10^6 photons) and Sibenik (9,100 anchors, 10^6 photons).
// Each frame figure is the median of `repetitions` runs, with all threads and with one, plus
// what the frame produced: hits per photon, the share of static hits that found no similar
// anchor within reach (their flux is lost: back sides of one-sided surfaces, sparse corners),
// dynamic VPLs, and the share of anchors that received any flux.
// Usage: light_photon_bench [repetitions [knn_max_distance]]   (run from the repository root or set R2M_SOURCE_DIR)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <oneapi/tbb/task_arena.h>

#include "nodes/light/photon_tracing.h"
#include "bench/machine.h"

namespace {

using namespace r2m;
namespace fs = std::filesystem;

using r2m::bench::cpu_model;

double milliseconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

struct Case {
  const char* name;
  const char* scene_file;  // relative to the source tree
  const char* asset;       // a file under R2M_ASSETS the scene needs ("" = self-contained)
  std::size_t anchors;
  std::uint64_t photons;
  double time;             // scene time of the frame traced
};

double median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

void run(const Case& c, const fs::path& source, int repetitions, float max_distance_fraction) {
  if (*c.asset) {
    bool found = false;
    for (const auto& root : scene::asset_search_path()) found |= fs::exists(root / c.asset);
    if (!found) {
      std::printf("%-12s skipped: R2M_ASSETS does not hold %s (set R2M_ASSETS=/work/shared/scenes)\n", c.name, c.asset);
      return;
    }
  }
  auto start = std::chrono::steady_clock::now();
  const auto scene = scene::load_scene(source / c.scene_file);
  accel::SceneAccel scene_accel(scene);
  const auto accel = scene_accel.update(scene->state_at(c.time));
  const double load_ms = milliseconds_since(start);

  start = std::chrono::steady_clock::now();
  const light::AnchorSet anchors = light::sample_anchors(*accel, c.anchors, 0);
  const double anchors_ms = milliseconds_since(start);

  // The node's defaults, with kernel sizes as fractions of the static geometry's diagonal.
  const float diagonal = std::max(anchors.static_bounds.diagonal(), 1e-6f);
  light::PhotonOptions options;
  options.photons = c.photons;
  options.radius = 0.05f * diagonal;
  options.max_distance = max_distance_fraction * diagonal;
  options.ray_offset = 1e-4f * diagonal;
  const light::HaltonSequence halton(0);

  light::PhotonResult result;
  // Wall time, and the process's CPU time: on a machine shared with other jobs the wall time
  // of the one-thread run overstates the cost, its CPU time does not.
  double cpu_ms = 0.0;
  auto frame_ms = [&](int threads) {
    std::vector<double> times, cpu_times;
    oneapi::tbb::task_arena arena(threads);
    for (int r = 0; r < repetitions; ++r) {
      arena.execute([&] {
        const std::clock_t cpu_begin = std::clock();
        const auto begin = std::chrono::steady_clock::now();
        result = light::trace_photons(*accel, anchors, halton, options);
        times.push_back(milliseconds_since(begin));
        cpu_times.push_back(1000.0 * static_cast<double>(std::clock() - cpu_begin) / CLOCKS_PER_SEC);
      });
    }
    cpu_ms = median(cpu_times);
    return median(times);
  };
  const int all_threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const double all_ms = frame_ms(all_threads);
  const double one_ms = frame_ms(1);
  const double one_cpu_ms = cpu_ms;

  double lit = 0.0;
  for (const glm::vec3& flux : result.anchor_flux) lit += light::luminance(flux) > 0.0f;
  std::printf(
      "%-12s %8zu tris  load+BVH %7.0f ms  anchors %5zu in %6.1f ms (spacing %.4f of the diagonal)  photons %8llu  frame %8.1f ms (%d thr) %8.1f ms "
      "(1 thr, %.1f ms CPU)  %5.2f Mphotons/s (1 thr CPU)  hits %8llu (%.2f/photon)  unsplatted %5.2f %%  back-face %5.2f %%  dynamic hits %6llu -> VPLs %5zu  "
      "lit anchors %5.1f %%\n",
      c.name, scene->triangle_count(), load_ms, anchors.anchors.size(), anchors_ms,
      std::sqrt(anchors.area_per_anchor()) / diagonal,
      static_cast<unsigned long long>(result.photons), all_ms, all_threads, one_ms, one_cpu_ms,
      static_cast<double>(result.photons) / one_cpu_ms * 1e-3, static_cast<unsigned long long>(result.hits),
      static_cast<double>(result.hits) / static_cast<double>(std::max<std::uint64_t>(1, result.photons)),
      100.0 * static_cast<double>(result.unsplatted_hits) / static_cast<double>(std::max<std::uint64_t>(1, result.hits)),
      100.0 * static_cast<double>(result.back_face_hits) / static_cast<double>(std::max<std::uint64_t>(1, result.hits)),
      static_cast<unsigned long long>(result.dynamic_hits), result.dynamic_vpls.size(),
      100.0 * lit / static_cast<double>(std::max<std::size_t>(1, result.anchor_flux.size())));
}

}  // namespace

int main(int argc, char** argv) {
  const char* source_env = std::getenv("R2M_SOURCE_DIR");
  const fs::path source = source_env ? fs::path(source_env) : fs::current_path();
  const int repetitions = argc > 1 ? std::max(1, std::atoi(argv[1])) : 3;
  const float max_distance_fraction = argc > 2 ? static_cast<float>(std::atof(argv[2])) : 0.1f;
  std::printf("machine: %s, %u hardware threads; median of %d runs per figure; knn_max_distance %g\n",
              cpu_model().c_str(), std::thread::hardware_concurrency(), repetitions, max_distance_fraction);
  const Case cases[] = {
      {"cornell-box", "scenes/cornell-box.yaml", "", 2000, 300000, 0.5},
      {"sponza", "scenes/sponza.yaml", "sponza/sponza.obj", 8900, 1000000, 0.5},
      {"sibenik", "scenes/sibenik.yaml", "sibenik/sibenik.obj", 9100, 1000000, 0.5},
  };
  for (const Case& c : cases) run(c, source, repetitions, max_distance_fraction);
  return 0;
}
