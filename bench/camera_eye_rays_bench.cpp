// Eye-ray throughput on Sponza at 512x512: Embree packets (16/8/4 wide), streams
// (rtcIntersect1M) and single rays, each over 16x16 macroblocks. Two figures per mode:
//   intersect: Embree traversal only (rays/s), the number the paper's packet claim is about;
//   g-buffer:  the full eye_rays work (re-intersection, attribute interpolation, texture
//              filtering, G-buffer writes) through trace_eye_rays.
// Usage: camera_eye_rays_bench [scene.yaml] [width height] [repetitions]
// Needs R2M_ASSETS (Sponza); exits 0 with a message when it is absent.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "nodes/camera/eye_ray_tracing.h"
#include "bench/machine.h"

namespace {

using namespace r2m;

using r2m::bench::cpu_model;

// Traversal only: the same macroblock tiling as trace_eye_rays, discarding the hits.
std::uint64_t intersect_only(const accel::AccelState& accel, int width, int height, camera::TraceMode mode,
                             int packet_width) {
  const scene::CameraState camera = accel.state().camera;
  const int blocks_x = (width + 15) / 16, blocks_y = (height + 15) / 16;
  std::atomic<std::uint64_t> hits{0};
  tbb::parallel_for(tbb::blocked_range<int>(0, blocks_x * blocks_y), [&](const tbb::blocked_range<int>& range) {
    std::uint64_t local_hits = 0;
    for (int block = range.begin(); block != range.end(); ++block) {
      const int bx = (block % blocks_x) * 16, by = (block / blocks_x) * 16;
      if (mode == camera::TraceMode::packet && packet_width == 16) {
        for (int ty = 0; ty < 16; ty += 4) {
          for (int tx = 0; tx < 16; tx += 4) {
            alignas(64) int valid[16];
            alignas(64) RTCRayHit16 packet;
            for (int lane = 0; lane < 16; ++lane) {
              const int x = bx + tx + lane % 4, y = by + ty + lane / 4;
              valid[lane] = (x < width && y < height) ? -1 : 0;
              const glm::vec3 d = camera.ray_direction(x + 0.5f, y + 0.5f, width, height);
              packet.ray.org_x[lane] = camera.position.x;
              packet.ray.org_y[lane] = camera.position.y;
              packet.ray.org_z[lane] = camera.position.z;
              packet.ray.dir_x[lane] = d.x;
              packet.ray.dir_y[lane] = d.y;
              packet.ray.dir_z[lane] = d.z;
              packet.ray.tnear[lane] = 0.0f;
              packet.ray.tfar[lane] = 1e30f;
              packet.ray.time[lane] = 0.0f;
              packet.ray.mask[lane] = 0xffffffffu;
              packet.ray.id[lane] = lane;
              packet.ray.flags[lane] = 0;
              packet.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
              packet.hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
            }
            accel.intersect16(valid, packet, true);
            for (int lane = 0; lane < 16; ++lane) local_hits += valid[lane] && packet.hit.geomID[lane] != RTC_INVALID_GEOMETRY_ID;
          }
        }
      } else if (mode == camera::TraceMode::stream) {
        RTCRayHit rays[256];
        unsigned count = 0;
        for (int y = by; y < std::min(by + 16, height); ++y) {
          for (int x = bx; x < std::min(bx + 16, width); ++x, ++count) {
            const glm::vec3 d = camera.ray_direction(x + 0.5f, y + 0.5f, width, height);
            rays[count].ray = RTCRay{camera.position.x, camera.position.y, camera.position.z, 0.0f, d.x, d.y, d.z, 0.0f,
                                     1e30f, 0xffffffffu, count, 0};
            rays[count].hit.geomID = RTC_INVALID_GEOMETRY_ID;
            rays[count].hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
          }
        }
        accel.intersect_stream(rays, count, true);
        for (unsigned i = 0; i < count; ++i) local_hits += rays[i].hit.geomID != RTC_INVALID_GEOMETRY_ID;
      } else {
        for (int y = by; y < std::min(by + 16, height); ++y) {
          for (int x = bx; x < std::min(bx + 16, width); ++x) {
            const glm::vec3 d = camera.ray_direction(x + 0.5f, y + 0.5f, width, height);
            local_hits += accel.intersect(camera.position, d, 0.0f, 1e30f, nullptr, nullptr) ? 1 : 0;
          }
        }
      }
    }
    hits += local_hits;
  });
  return hits;
}

template <class Work>
double median_seconds(int repetitions, Work&& work) {
  std::vector<double> times;
  work();  // warm caches and Embree's lazy set-up
  for (int r = 0; r < repetitions; ++r) {
    const auto start = std::chrono::steady_clock::now();
    work();
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  std::sort(times.begin(), times.end());
  return times[times.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  const char* source = std::getenv("R2M_SOURCE_DIR");
  const fs::path scene_file = argc > 1 ? fs::path(argv[1]) : fs::path(source ? source : ".") / "scenes/sponza.yaml";
  const int width = argc > 3 ? std::atoi(argv[2]) : 512;
  const int height = argc > 3 ? std::atoi(argv[3]) : 512;
  const int repetitions = argc > 4 ? std::atoi(argv[4]) : 9;

  bool assets = false;
  for (const auto& root : scene::asset_search_path()) assets |= fs::exists(root / "sponza/sponza.obj");
  if (argc <= 1 && !assets) {
    std::printf("skipped: R2M_ASSETS does not hold sponza/sponza.obj (set R2M_ASSETS=/work/shared/scenes)\n");
    return 0;
  }
  std::printf("machine: %s, %u hardware threads\n", cpu_model().c_str(), std::thread::hardware_concurrency());
  const auto scene = scene::load_scene(scene_file);
  accel::SceneAccel accel(scene);
  const auto state = accel.update(scene->state_at(0.5));
  std::printf("scene: %s, %zu triangles, %dx%d, native packet width %d, median of %d runs\n", scene_file.c_str(),
              scene->triangle_count(), width, height, state->native_packet_width(), repetitions);
  const double rays = static_cast<double>(width) * height;

  struct Mode {
    const char* name;
    camera::TraceMode mode;
    int packet_width;
  };
  const Mode modes[] = {{"packet16", camera::TraceMode::packet, 16},
                        {"packet8", camera::TraceMode::packet, 8},
                        {"packet4", camera::TraceMode::packet, 4},
                        {"stream", camera::TraceMode::stream, 0},
                        {"single", camera::TraceMode::single, 0}};
  for (int threads : {1, static_cast<int>(std::thread::hardware_concurrency())}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
    std::printf("\nthreads: %d\n%-9s %16s %16s\n", threads, "mode", "intersect Mray/s", "g-buffer Mray/s");
    double single_intersect = 0.0, packet_intersect = 0.0, single_full = 0.0, packet_full = 0.0;
    camera::GBuffer gbuffer;
    for (const Mode& mode : modes) {
      double intersect = 0.0;
      if (mode.mode != camera::TraceMode::packet || mode.packet_width == 16)
        intersect = rays / median_seconds(repetitions, [&] { intersect_only(*state, width, height, mode.mode, mode.packet_width); });
      const double full = rays / median_seconds(repetitions, [&] {
        camera::trace_eye_rays(*state, camera::EyeRayOptions{width, height, mode.mode, mode.packet_width}, 0, gbuffer);
      });
      if (intersect > 0.0) std::printf("%-9s %16.1f %16.1f\n", mode.name, intersect / 1e6, full / 1e6);
      else std::printf("%-9s %16s %16.1f\n", mode.name, "-", full / 1e6);
      if (mode.mode == camera::TraceMode::single) {
        single_intersect = intersect;
        single_full = full;
      }
      if (mode.mode == camera::TraceMode::packet && mode.packet_width == 16) {
        packet_intersect = intersect;
        packet_full = full;
      }
    }
    std::printf("packet16 / single: %.2fx (intersect), %.2fx (g-buffer)\n", packet_intersect / single_intersect,
                packet_full / single_full);
  }
  return 0;
}
