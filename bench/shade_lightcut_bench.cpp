// shade_lightcut_bench: per-node times of the indirect shaders at 512x512 on the Cornell box
// (and Sponza / Sibenik when R2M_ASSETS is set), with the VPLs of the real photon stage
// (photon_trace -> light tree), mean cut sizes, and the shadow-ray throughput each shader
// achieved against Embree's raw occlusion throughput measured in the same run on the same
// scene (random G-buffer point -> anchor rays, 16-wide packets and rtcOccluded1M streams).
//
//   build-<you>/bench/shade_lightcut_bench [width] [repeats]
//
// Plain program (not Google Benchmark): a shader run takes seconds, and the figures that
// matter are ratios printed side by side.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <string>
#include <thread>

#include <sys/resource.h>

#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/parallel_for.h>

#include "graph/harness.h"
#include "nodes/accel/accel_update.h"
#include "nodes/camera/eye_rays.h"
#include "nodes/image/image_payloads.h"
#include "nodes/light/light_payloads.h"
#include "nodes/light/photon_trace.h"
#include "nodes/perceptual/perceptual_payloads.h"
#include "nodes/shade/cached_indirect.h"
#include "nodes/shade/direct_light.h"
#include "nodes/shade/indirect_lighting.h"
#include "nodes/shade/lightcut_constant.h"
#include "nodes/shade/shading_fixture.h"
#include "nodes/shade/shading_outputs.h"

namespace {

using namespace r2m;
using Clock = std::chrono::steady_clock;

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown CPU";
}

std::filesystem::path source_dir() {
  if (const char* dir = std::getenv("R2M_SOURCE_DIR")) return dir;
  return std::filesystem::path(__FILE__).parent_path().parent_path();
}

double ms_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// CPU time of the whole process (all threads), in ms: on a machine shared with other work it
// moves much less than wall time, so before/after comparisons across runs use it.
double cpu_ms() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  const auto ms = [](const timeval& t) { return t.tv_sec * 1e3 + t.tv_usec / 1e3; };
  return ms(usage.ru_utime) + ms(usage.ru_stime);
}

// Random shadow rays between G-buffer points and anchors, all on the same scene: what the
// shaders cast, without their bookkeeping.
struct RawThroughput {
  double packet_rays_per_second = 0, stream_rays_per_second = 0;
};

RawThroughput raw_occlusion(const accel::AccelState& accel, const camera::GBuffer& gbuffer,
                            const std::vector<light::Vpl>& anchors, std::size_t ray_count) {
  std::vector<std::size_t> hits;
  for (std::size_t i = 0; i < gbuffer.pixel_count(); ++i)
    if (gbuffer.hit(i)) hits.push_back(i);
  RawThroughput result;
  if (hits.empty() || anchors.empty()) return result;
  const float offset = 1e-4f * std::max(1e-6f, accel.scene().bounds(accel.state()).diagonal());
  const std::size_t batches = ray_count / 1024;
  std::vector<RTCRay> all(ray_count);
  std::mt19937_64 random(7);
  for (RTCRay& ray : all) {
    const std::size_t pixel = hits[random() % hits.size()];
    const light::Vpl& anchor = anchors[random() % anchors.size()];
    const glm::vec3 origin = gbuffer.position[pixel] + gbuffer.geometric_normal[pixel] * offset;
    const glm::vec3 direction = anchor.position - origin;
    ray = RTCRay{origin.x, origin.y, origin.z, 0.0f, direction.x, direction.y, direction.z, 0.0f,
                 0.999f, 0xFFFFFFFFu, 0, 0};
  }
  std::vector<RTCRay> stream = all;
  auto start = Clock::now();
  oneapi::tbb::parallel_for(std::size_t{0}, batches, [&](std::size_t batch) {
    accel.occluded_stream(&stream[batch * 1024], 1024);
  });
  result.stream_rays_per_second = batches * 1024 / (ms_since(start) / 1000.0);
  start = Clock::now();
  oneapi::tbb::parallel_for(std::size_t{0}, batches, [&](std::size_t batch) {
    alignas(64) int valid[16];
    alignas(64) RTCRay16 packet;
    for (std::size_t p = 0; p < 1024; p += 16) {
      for (int lane = 0; lane < 16; ++lane) {
        const RTCRay& ray = all[batch * 1024 + p + lane];
        valid[lane] = -1;
        packet.org_x[lane] = ray.org_x;
        packet.org_y[lane] = ray.org_y;
        packet.org_z[lane] = ray.org_z;
        packet.dir_x[lane] = ray.dir_x;
        packet.dir_y[lane] = ray.dir_y;
        packet.dir_z[lane] = ray.dir_z;
        packet.tnear[lane] = 0.0f;
        packet.tfar[lane] = ray.tfar;
        packet.time[lane] = 0.0f;
        packet.mask[lane] = 0xFFFFFFFFu;
        packet.id[lane] = 0;
        packet.flags[lane] = 0;
      }
      accel.occluded16(valid, packet);
    }
  });
  result.packet_rays_per_second = batches * 1024 / (ms_since(start) / 1000.0);
  return result;
}

bool tiles_only = false;
float threshold_scale = 1.0f;  // the map below, times this

struct ShaderRun {
  double ms = 0, cpu_ms = 0, mean_cut = 0, shadow_rays = 0;
  double records_new = -1;
};

ShaderRun run_shader(const graph::NodeDescriptor& descriptor, const std::map<std::string, std::string>& parameters,
                     const shade::fixture::Frame& frame, const std::shared_ptr<const light::LightTree>& tree,
                     const std::shared_ptr<const image::RadianceImage>& direct, int repeats) {
  ShaderRun best;
  for (int r = 0; r < repeats; ++r) {
    // A fresh node each time: the cache must not carry records from the previous repeat.
    graph::NodeHarness harness(descriptor, parameters);
    harness.set_input<accel::AccelState>("accel", frame.accel);
    harness.set_input<camera::GBuffer>("gbuffer", frame.gbuffer);
    harness.set_input<light::LightTree>("tree", tree);
    if (descriptor.find_input("threshold")) harness.set_empty_input("threshold");
    // As the pipelines wire it: the 2 % rule counts the pixel's direct light.
    if (descriptor.find_input("direct")) harness.set_input<image::RadianceImage>("direct", direct);
    const auto start = Clock::now();
    const double cpu_start = cpu_ms();
    harness.run(0);
    const double ms = ms_since(start);
    if (r == 0 || ms < best.ms) {
      best.ms = ms;
      best.cpu_ms = cpu_ms() - cpu_start;
      best.mean_cut = harness.counter("mean_cut_size");
      best.shadow_rays = harness.counter("shadow_rays");
      if (descriptor.type_name == "cached_indirect" && parameters.count("strategy") == 0)
        best.records_new = harness.counter("records_new");
    }
  }
  return best;
}

// With a threshold map (absolute ΔY) the cut does not depend on visibility, so
// shade::surface_lightcut picks it first and traces its rays as 16-wide packets; the
// sequential lightcut interleaves one ray per heap step. Same cuts, same rays: the ratio is
// the packets' and the decoupled loop's gain. ΔY here: 5 % of the pixel's direct luminance
// plus a floor, a map of the scale the perceptual model gives at middle qscales.
void packets_against_single_rays(const shade::fixture::Frame& frame, const light::LightTree& tree,
                                 const image::RadianceImage& direct) {
  const camera::GBuffer& gbuffer = *frame.gbuffer;
  const float diagonal = shade::scene_diagonal(*frame.accel);
  const light::LightcutOptions options{.min_distance = 0.01f * diagonal, .max_cut = 1000,
                                       .stopping = light::StoppingRule::cut_error};
  const float offset = 1e-4f * diagonal;
  double mean_direct = 0;
  for (const glm::vec3& p : direct.pixels) mean_direct += image::luminance(p);
  mean_direct /= std::max<std::size_t>(1, direct.pixels.size());
  std::vector<float> thresholds(gbuffer.pixel_count());
  for (std::size_t i = 0; i < thresholds.size(); ++i)
    thresholds[i] = threshold_scale * (0.05f * image::luminance(direct.pixels[i]) + 0.01f * static_cast<float>(mean_direct));
  std::vector<std::size_t> pixels;
  for (std::size_t i = 0; i < gbuffer.pixel_count(); ++i)
    if (gbuffer.hit(i)) pixels.push_back(i);
  std::vector<glm::vec3> sequential(gbuffer.pixel_count()), packets(gbuffer.pixel_count());
  std::atomic<std::uint64_t> sequential_rays{0}, packet_rays{0}, cut_sum{0};
  oneapi::tbb::enumerable_thread_specific<light::LightcutScratch> scratches;
  oneapi::tbb::enumerable_thread_specific<shade::LightcutWorkspace> workspaces;
  auto start = Clock::now();
  double cpu_start = cpu_ms();
  oneapi::tbb::parallel_for(std::size_t{0}, pixels.size(), [&](std::size_t k) {
    const std::size_t i = pixels[k];
    const shade::SurfaceVisibility visible(*frame.accel, gbuffer.geometric_normal[i], offset);
    const light::LightcutResult cut = light::evaluate_lightcut(tree, shade::shading_point(gbuffer, i), options,
                                                               thresholds[i], visible, scratches.local());
    sequential[i] = cut.radiance;
    sequential_rays += cut.shadow_rays;
    cut_sum += cut.cut_size;
  });
  const double sequential_ms = ms_since(start), sequential_cpu_ms = cpu_ms() - cpu_start;
  start = Clock::now();
  cpu_start = cpu_ms();
  oneapi::tbb::parallel_for(std::size_t{0}, pixels.size(), [&](std::size_t k) {
    const std::size_t i = pixels[k];
    const light::LightcutResult cut =
        shade::surface_lightcut(*frame.accel, tree, shade::shading_point(gbuffer, i), gbuffer.geometric_normal[i],
                                options, thresholds[i], offset, 0.0f, workspaces.local());
    packets[i] = cut.radiance;
    packet_rays += cut.shadow_rays;
  });
  const double packet_ms = ms_since(start), packet_cpu_ms = cpu_ms() - cpu_start;
  // The same cuts chosen by frontier search over 4x4 tiles (shade::TileLightcut), as the
  // per-pixel shaders run them: on one thread (CPU time is then the work's), best of three,
  // first with no guesses, then starting from the first run's frontiers as a next frame would.
  std::vector<glm::vec3> tiles(gbuffer.pixel_count(), glm::vec3(0.0f));
  std::vector<float> tile_cuts(gbuffer.pixel_count(), 0.0f);
  std::vector<float> ratios(gbuffer.pixel_count(), 0.0f), guesses;
  for (int guessed = 0; guessed < 2; ++guessed) {
    double best = 1e30;
    shade::ShadingStatistics tile_statistics;
    for (int repeat = 0; repeat < 3; ++repeat) {
      oneapi::tbb::global_control one(oneapi::tbb::global_control::max_allowed_parallelism, 1);
      std::fill(tiles.begin(), tiles.end(), glm::vec3(0.0f));
      const double cpu_start = cpu_ms();
      shade::PixelLightcutInputs inputs{frame.accel.get(), &gbuffer, &tree, options, offset, thresholds, {}};
      inputs.guesses = guesses;
      inputs.frontiers = ratios;
      tile_statistics = shade::lightcut_pixels(inputs, tiles, tile_cuts);
      best = std::min(best, cpu_ms() - cpu_start);
    }
    std::printf("  tiles of 4x4, frontier search, %s: cpu %.0f ms on one thread (%.0f rays, %.2f M rays per cpu-s, mean "
                "cut %.1f, %.2f walks per 16 pixels)\n",
                guessed ? "guessed from the last run" : "no guesses", best,
                static_cast<double>(tile_statistics.shadow_rays),
                static_cast<double>(tile_statistics.shadow_rays) / best / 1e3, tile_statistics.mean_cut_size(),
                16.0 * static_cast<double>(tile_statistics.walks) / std::max<double>(1, tile_statistics.shading_points));
    guesses = ratios;
  }
  double largest_difference = 0;
  for (std::size_t i : pixels)
    largest_difference = std::max<double>(largest_difference, std::abs(image::luminance(packets[i]) -
                                                                       image::luminance(sequential[i])) /
                                                                  std::max(1e-12f, image::luminance(sequential[i])));
  std::printf("  threshold map (absolute dY), mean cut %.1f: sequential lightcut %.0f ms (cpu %.0f ms, %.0f rays), cut "
              "first + 16-wide packets %.0f ms (cpu %.0f ms, %.0f rays): x%.2f; largest relative difference %.1e\n",
              static_cast<double>(cut_sum.load()) / std::max<std::size_t>(1, pixels.size()), sequential_ms,
              sequential_cpu_ms, static_cast<double>(sequential_rays.load()), packet_ms, packet_cpu_ms,
              static_cast<double>(packet_rays.load()), sequential_ms / packet_ms, largest_difference);
}

void bench_scene(const std::string& name, const std::filesystem::path& scene_file, int anchors, int photons,
                 int size, int repeats) {
  const auto scene = scene::load_scene(scene_file);
  accel::SceneAccel scene_accel(scene);
  const shade::fixture::Frame frame = shade::fixture::trace_frame(*scene, scene_accel, 0.0, size, size);

  graph::NodeHarness photon_node(light::photon_trace_descriptor(),
                                 {{"anchors", std::to_string(anchors)}, {"photons", std::to_string(photons)}});
  photon_node.set_input<accel::AccelState>("accel", frame.accel);
  auto start = Clock::now();
  photon_node.run(0);
  const double photon_ms = ms_since(start);
  const auto vpls = photon_node.output<light::AnchorVpls>("vpls");
  start = Clock::now();
  const auto tree = std::make_shared<const light::LightTree>(light::LightTree::build(vpls->lights, {.seed = 0}));
  const double tree_ms = ms_since(start);
  std::printf("\n%s: %dx%d, %zu anchor VPLs, %d photons: photon_trace %.0f ms, tree build %.0f ms\n", name.c_str(),
              size, size, vpls->lights.size(), photons, photon_ms, tree_ms);

  graph::NodeHarness direct_node(shade::direct_light_descriptor(), {{"area_samples", "64"}});
  direct_node.set_input<accel::AccelState>("accel", frame.accel);
  direct_node.set_input<camera::GBuffer>("gbuffer", frame.gbuffer);
  start = Clock::now();
  direct_node.run(0);
  const double direct_ms = ms_since(start);
  const auto direct = direct_node.output<image::RadianceImage>("radiance");
  std::printf("  direct_light (64 emitter samples, 16-wide occlusion packets): %.0f ms, %.0f shadow rays\n", direct_ms,
              direct_node.counter("shadow_rays"));

  const RawThroughput raw = raw_occlusion(*frame.accel, *frame.gbuffer, vpls->lights, 1 << 22);
  std::printf("  Embree raw occlusion (random point->anchor rays): packets16 %.1f M rays/s, stream %.1f M rays/s\n",
              raw.packet_rays_per_second / 1e6, raw.stream_rays_per_second / 1e6);

  struct Variant {
    const char* label;
    const graph::NodeDescriptor* descriptor;
    std::map<std::string, std::string> parameters;
  };
  const Variant variants[] = {
      {"cached_indirect per_pixel", &shade::cached_indirect_descriptor(), {{"strategy", "per_pixel"}}},
      {"cached_indirect irradiance_cache", &shade::cached_indirect_descriptor(), {}},
      {"lightcut_constant (2 %)", &shade::lightcut_constant_descriptor(), {}},
      {"lightcut_constant, Walter's rule", &shade::lightcut_constant_descriptor(), {{"stopping", "worst_cluster"}}},
  };
  if (tiles_only) {
    packets_against_single_rays(frame, *tree, *direct);
    return;
  }
  std::printf("  %-34s %10s %10s %10s %12s %12s %10s\n", "shader (2 % rule, no map)", "ms", "cpu ms", "mean cut",
              "shadow rays", "M rays/s", "records");
  double reference_ms = 0;
  for (const Variant& v : variants) {
    const ShaderRun run = run_shader(*v.descriptor, v.parameters, frame, tree, direct, repeats);
    if (v.descriptor == &shade::lightcut_constant_descriptor() && v.parameters.empty()) reference_ms = run.ms;
    std::printf("  %-34s %10.0f %10.0f %10.1f %12.0f %12.2f %10.0f\n", v.label, run.ms, run.cpu_ms, run.mean_cut,
                run.shadow_rays, run.shadow_rays / (run.ms / 1000.0) / 1e6, run.records_new);
  }
  std::printf("  (the lightcut_constant time %.0f ms is the 2 %% reference; shadow-ray throughput includes each "
              "shader's cut bookkeeping)\n",
              reference_ms);
  packets_against_single_rays(frame, *tree, *direct);
}

}  // namespace

int main(int argc, char** argv) {
  const int size = argc > 1 ? std::atoi(argv[1]) : 512;
  const int repeats = argc > 2 ? std::atoi(argv[2]) : 1;
  // "tiles": only the frontier-search timing on the Cornell box (a quick check of the walker).
  tiles_only = argc > 3 && std::string(argv[3]) == "tiles";
  if (argc > 4) threshold_scale = static_cast<float>(std::atof(argv[4]));
  std::printf("shade_lightcut_bench on %s, %u hardware threads\n", cpu_model().c_str(),
              std::thread::hardware_concurrency());
  const std::filesystem::path scenes = source_dir() / "scenes";
  bench_scene("cornell-box", scenes / "cornell-box-static.yaml", 2000, 300000, size, repeats);
  if (std::getenv("R2M_ASSETS")) {
    bench_scene("sponza", scenes / "sponza.yaml", 8900, 1000000, size, repeats);
    bench_scene("sibenik", scenes / "sibenik.yaml", 9100, 1000000, size, repeats);
  } else {
    std::printf("\nR2M_ASSETS unset: Sponza and Sibenik skipped\n");
  }
  return 0;
}
