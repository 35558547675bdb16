// lightcut_budget_bench: how much of its error budget a lightcut stopping rule spends, and
// what it costs, in the shipped pipelines. Per scene, the built r2m runs one after the other in
// this process's session:
//   brute force  pipelines/<scene>-groundtruth.yaml: every VPL at every pixel (the truth)
//   2 % rule     pipelines/<scene>-reference.yaml: lightcut_constant, per pixel
//   map q2/16/48 pipelines/<scene>.yaml with one lightcut per pixel steered by the threshold map
//                (indirect.strategy=per_pixel, the direct light counted in its 2 % fallback)
// each with every stopping rule asked for ("cut_error:1.3:0.5" = stopping cut_error, error_scale
// 1.3, looseness 0.5).
// Printed per run, over the frames a map steers (1..): the indirect node's CPU time per frame
// (its thread time, so other work on the machine moves it little), the speed-up over brute
// force, the mean cut, the actual error |Y - Y_truth| against the ΔY that steered the pixel
// (p50, p99 and the share of pixels over it), and the lightcut shadow rays per CPU-second of
// the node against raw Embree occlusion per CPU-second measured here on the same scene
// (random visible point -> anchor rays, 16-wide packets, one thread).
//
//   build/bench/lightcut_budget_bench [size=512] [frames=3] [scenes=cornell-box,sponza,sibenik,conference]
//                                     [rules=worst_cluster:1:0,cut_error:1:0,...] [threads=1]
//
// Conference runs with 150,000 anchor VPLs (the paper's Fig. 6a/7a study) and 2,000,000
// photons; the other scenes with their pipelines' own VPL counts.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <sys/resource.h>

#include <nlohmann/json.hpp>
#include <oneapi/tbb/global_control.h>
#include <yaml-cpp/yaml.h>

#include "app/compare/image_files.h"
#include "bench/pipeline_rewrite.h"
#include "bench/arguments.h"
#include "bench/machine.h"
#include "nodes/accel/accel.h"
#include "nodes/shade/shading_fixture.h"

namespace {

namespace fs = std::filesystem;

using r2m::bench::asset_present;
using r2m::bench::source_dir;
using r2m::bench::load_pipeline;
using r2m::bench::write_pipeline;
using namespace r2m;
using r2m::bench::split;

// The run's aux buffer, as r2m compare reads it; empty when the run did not write it.
std::vector<float> read_pfm(const fs::path& path) {
  std::optional<app::FloatImage> image = app::read_pfm(path);
  return image ? std::move(image->pixels) : std::vector<float>{};
}

fs::path aux(const fs::path& run, int frame, const std::string& name) {
  char stem[16];
  std::snprintf(stem, sizeof stem, "%04d_", frame);
  return run / "aux" / (stem + name + ".pfm");
}

struct Run {
  bool ok = false;
  fs::path out;
  double cpu_ms = 0, wall_ms = 0, cut = 0, rays = 0;  // the indirect node, per steered frame
};

Run run(const fs::path& pipeline, const std::string& arguments, const fs::path& out) {
  const std::string command = "cd '" + source_dir().string() + "' && '" R2M_BINARY "' run '" + pipeline.string() +
                              "' --quiet --dump aux " + arguments + " --out '" + out.string() + "' > '" +
                              out.string() + ".log' 2>&1";
  Run result;
  result.out = out;
  if (std::system(command.c_str()) != 0) {
    std::printf("  run failed: %s %s (log %s.log)\n", pipeline.c_str(), arguments.c_str(), out.c_str());
    return result;
  }
  std::ifstream in(out / "stats.json");
  const nlohmann::json stats = nlohmann::json::parse(in);
  const auto& frames = stats.at("frames");
  int counted = 0;
  for (std::size_t f = 1; f < frames.size(); ++f, ++counted) {
    const auto& node = frames[f].at("nodes").at("indirect");
    result.cpu_ms += node.value("cpu_ms", node.value("ms", 0.0));
    result.wall_ms += node.value("ms", 0.0);
    result.rays += node.at("counters").value("shadow_rays", 0.0);
    result.cut += node.at("counters").value("mean_cut_size", 0.0);
  }
  if (counted) {
    for (double* v : {&result.cpu_ms, &result.wall_ms, &result.rays, &result.cut}) *v /= counted;
  }
  result.ok = true;
  return result;
}

struct Budget {
  double p50 = NAN, p99 = NAN, outliers = NAN;
};

// |Y - Y_truth| / ΔY over the lit pixels of frames 1.. (ΔY the threshold that steered each).
Budget budget(const Run& test, const Run& truth, int frames) {
  std::vector<float> ratios;
  std::size_t over = 0;
  for (int frame = 1; frame < frames; ++frame) {
    const auto y = read_pfm(aux(test.out, frame, "luminance"));
    const auto t = read_pfm(aux(truth.out, frame, "luminance"));
    const auto threshold = read_pfm(aux(test.out, frame, "threshold"));
    for (std::size_t i = 0; i < t.size() && i < y.size() && i < threshold.size(); ++i) {
      if (!(t[i] > 0.0f) || !(threshold[i] > 0.0f)) continue;
      const float ratio = std::abs(y[i] - t[i]) / threshold[i];
      ratios.push_back(ratio);
      if (ratio > 1.0f) ++over;
    }
  }
  Budget b;
  if (ratios.empty()) return b;
  const auto at = [&](double p) {
    auto it = ratios.begin() + static_cast<std::ptrdiff_t>(p * static_cast<double>(ratios.size() - 1));
    std::nth_element(ratios.begin(), it, ratios.end());
    return static_cast<double>(*it);
  };
  b.p50 = at(0.5);
  b.p99 = at(0.99);
  b.outliers = static_cast<double>(over) / static_cast<double>(ratios.size());
  return b;
}

double cpu_seconds() {
  rusage usage{};
  getrusage(RUSAGE_THREAD, &usage);
  const auto s = [](const timeval& t) { return static_cast<double>(t.tv_sec) + t.tv_usec / 1e6; };
  return s(usage.ru_utime) + s(usage.ru_stime);
}

// Embree's own occlusion rate on the scene at frame `time`, per CPU-second of one thread: random
// visible points to random anchors (direct-lit, as many as the pipeline's), 16-wide packets.
double raw_occlusion_per_cpu_second(const fs::path& scene_file, int anchors, double time) {
  const auto scene = scene::load_scene(scene_file);
  accel::SceneAccel scene_accel(scene);
  const shade::fixture::Frame frame = shade::fixture::trace_frame(*scene, scene_accel, time, 256, 256);
  const std::vector<light::Vpl> lights = shade::fixture::direct_lit_anchors(*frame.accel, std::min(anchors, 20000), 16);
  std::vector<std::size_t> hits;
  for (std::size_t i = 0; i < frame.gbuffer->pixel_count(); ++i)
    if (frame.gbuffer->hit(i)) hits.push_back(i);
  if (hits.empty() || lights.empty()) return NAN;
  const float offset = 1e-4f * std::max(1e-6f, scene->bounds(frame.accel->state()).diagonal());
  std::mt19937_64 random(7);
  constexpr int packets = 1 << 17;
  std::vector<RTCRay16> all(packets);
  for (RTCRay16& packet : all)
    for (int lane = 0; lane < 16; ++lane) {
      const std::size_t pixel = hits[random() % hits.size()];
      const light::Vpl& light = lights[random() % lights.size()];
      const glm::vec3 origin = frame.gbuffer->position[pixel] + frame.gbuffer->geometric_normal[pixel] * offset;
      const glm::vec3 direction = light.position - origin;
      packet.org_x[lane] = origin.x, packet.org_y[lane] = origin.y, packet.org_z[lane] = origin.z;
      packet.dir_x[lane] = direction.x, packet.dir_y[lane] = direction.y, packet.dir_z[lane] = direction.z;
      packet.tnear[lane] = 0.0f, packet.tfar[lane] = 1.0f - offset / glm::length(direction);
      packet.time[lane] = 0.0f, packet.mask[lane] = 0xFFFFFFFFu, packet.id[lane] = 0, packet.flags[lane] = 0;
    }
  alignas(64) int valid[16];
  std::fill(valid, valid + 16, -1);
  const double start = cpu_seconds();
  for (RTCRay16& packet : all) frame.accel->occluded16(valid, packet);
  return packets * 16.0 / (cpu_seconds() - start);
}

// "stopping[:error_scale[:looseness]]", the nodes' defaults for what is left out.
std::string rule_arguments(const std::string& rule) {
  const std::vector<std::string> parts = split(rule, ':');
  std::string arguments = " --set indirect.stopping=" + parts.at(0);
  if (parts.size() > 1) arguments += " --set indirect.error_scale=" + parts[1];
  if (parts.size() > 2) arguments += " --set indirect.looseness=" + parts[2];
  return arguments;
}

}  // namespace

int main(int argc, char** argv) {
  const int size = argc > 1 ? std::atoi(argv[1]) : 512;
  const int frames = argc > 2 ? std::max(2, std::atoi(argv[2])) : 3;
  std::vector<std::string> scenes = split(argc > 3 ? argv[3] : "cornell-box,sponza,sibenik,conference", ',');
  // Walter's rule, the root-sum-square of the bounds at ΔY (the rule before), the same scaled,
  // and the default: scaled, and relaxed where the bounds are loose.
  const std::vector<std::string> rules =
      split(argc > 4 ? argv[4] : "worst_cluster:1:0,cut_error:1:0,cut_error:2:0,cut_error:1.3:0.5", ',');
  // One thread by default: a node's cpu_ms is its calling thread's, exact only when it has no helpers.
  const int threads = argc > 5 ? std::atoi(argv[5]) : 1;
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  const fs::path folder = fs::temp_directory_path() / ("r2m-budget-bench-" + std::to_string(std::random_device{}()));
  fs::create_directories(folder);
  std::printf("lightcut_budget_bench: %dx%d, %d frames per run (figures over frames 1..%d), threads %s\n", size, size,
              frames, frames - 1, threads ? std::to_string(threads).c_str() : "all");
  std::printf("machine: %s, %u hardware threads\n", bench::cpu_model().c_str(), std::thread::hardware_concurrency());
  std::printf("err/dY: |Y - Y_brute_force| / the dY that steered the pixel (2 %% rule: 2 %% of the pixel's Y)\n");

  for (const std::string& scene : scenes) {
    if (scene != "cornell-box" && !asset_present(scene)) {
      std::printf("\n%s: not in R2M_ASSETS, skipped\n", scene.c_str());
      continue;
    }
    std::string common = " --frames " + std::to_string(frames) + " --resolution " + std::to_string(size) + "x" +
                         std::to_string(size) + (threads ? " --threads " + std::to_string(threads) : "");
    int anchors = YAML::LoadFile((source_dir() / "pipelines" / (scene + ".yaml")).string())["nodes"]["photons"]
                                ["anchors"].as<int>();
    if (scene == "conference") {
      anchors = 150000;
      common += " --set photons.anchors=150000 --set photons.photons=2000000";
    }
    const fs::path scene_file =
        (source_dir() / "pipelines" /
         YAML::LoadFile((source_dir() / "pipelines" / (scene + ".yaml")).string())["scene"].as<std::string>())
            .lexically_normal();
    std::printf("\n%s, %d anchor VPLs\n", scene.c_str(), anchors);
    double raw = NAN;
    {
      oneapi::tbb::global_control one(oneapi::tbb::global_control::max_allowed_parallelism, 1);
      raw = raw_occlusion_per_cpu_second(scene_file, anchors, 1.0 / 30.0);
    }
    std::printf("  raw Embree occlusion: %.2f M rays per CPU-second (16-wide packets, random point -> anchor)\n",
                raw / 1e6);
    const Run truth = run(source_dir() / "pipelines" / (scene + "-groundtruth.yaml"), common, folder / (scene + "-truth"));
    if (!truth.ok) continue;
    std::printf("  %-28s %10s %8s %8s %7s %7s %9s %10s %8s\n", "run", "cpu ms", "x brute", "cut", "p50", "p99",
                "outliers", "Mrays/cpu-s", "x raw");
    const auto row = [&](const std::string& label, const Run& r) {
      if (!r.ok) return;
      const Budget b = &r == &truth ? Budget{} : budget(r, truth, frames);
      const double rate = r.rays / (r.cpu_ms / 1000.0);
      std::printf("  %-28s %10.0f %8.2f %8.1f %7.2f %7.2f %8.2f%% %10.2f %8.2f\n", label.c_str(), r.cpu_ms,
                  truth.cpu_ms / r.cpu_ms, r.cut, b.p50, b.p99, 100.0 * b.outliers, rate / 1e6, rate / raw);
    };
    row("brute force", truth);
    const fs::path reference_yaml = source_dir() / "pipelines" / (scene + "-reference.yaml");
    YAML::Node per_pixel = load_pipeline(scene, scene + "-per-pixel");
    per_pixel["nodes"]["indirect"]["strategy"] = "per_pixel";
    // The default pipelines count the direct light in the 2 % fallback already; older ones not.
    bool counted = false;
    for (const auto& edge : per_pixel["edges"]) counted = counted || edge.as<std::string>() == "direct -> indirect.direct";
    if (!counted) per_pixel["edges"].push_back("direct -> indirect.direct");
    const fs::path per_pixel_yaml = write_pipeline(per_pixel, folder);
    for (const std::string& rule : rules) {
      std::string tag = scene + "-" + rule;
      std::replace(tag.begin(), tag.end(), ':', '-');
      row("2 % rule, " + rule, run(reference_yaml, common + rule_arguments(rule), folder / (tag + "-reference")));
      for (int qscale : {2, 16, 48})
        row("map q" + std::to_string(qscale) + ", " + rule,
            run(per_pixel_yaml, common + rule_arguments(rule) + " --set encode.qscale=" + std::to_string(qscale),
                folder / (tag + "-q" + std::to_string(qscale))));
    }
  }
  std::error_code ignored;
  fs::remove_all(folder, ignored);
  return 0;
}
