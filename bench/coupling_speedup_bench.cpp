// coupling_speedup_bench: what the perceptual coupling buys (paper Table 1). For each
// scene at 512x512 (the Cornell box; Sponza and Sibenik when R2M_ASSETS has them) and qscale
// 2 and 48, the built r2m runs, one after the other in this process:
//   adaptive      pipelines/<scene>.yaml: cached_indirect steered by the threshold map
//   per-pixel     the same with one lightcut per pixel (indirect.strategy=per_pixel, direct light
//                 counted in the 2 % fallback as in the reference): the paper's "speedup only LC"
//   cache 2 %     <scene>.yaml with the coupling removed (no dct_threshold, no reproject,
//                 cached_indirect's threshold input unconnected: its 2 % rule)
//   constant 2 %  pipelines/<scene>-reference.yaml: lightcut_constant, per pixel (the reference)
//   ground truth  pipelines/<scene>-groundtruth.yaml: brute_force, every VPL at every pixel
// The three runs whose rendering does not depend on qscale (cache 2 %, constant 2 %, ground
// truth) run once with a second encoder beside the first (qscale 2 and 48 from the same frames;
// the second encoder's time is left out of the frame time). Printed, over frames 1.. (frame 0
// has no map yet): the mean lightcut-node time, the mean whole-frame work (sum of node times),
// shadow rays (the lightcut work, whatever the load), the mean relative threshold and cut size,
// the luma PSNR of the coded video against the coded ground truth (same encoder, same frames,
// same GOP) and against the coded 2 % reference, and the speed-ups over the references, next to
// the paper's Table 1. Then, optionally, on the Cornell box, the three map strategies side by
// side at a small size: the cost of the perceptual model per frame and its accuracy against
// brute force (fraction of lit pixels whose error exceeds the threshold that steered them,
// per-pixel lightcuts) and PSNR of the coded video against the coded ground truth.
//
//   build/bench/coupling_speedup_bench [size=512] [frames=4] [accuracy_size=96, 0: skip]
//                                      [truth=1, 0: no ground truth at `size`]
//
// Keep `frames` a whole number of anchor distances plus one (4, 7, ...: I B B P ...) so that no
// run ends on a B-picture coded as P. Times are ratios within one run of this program on a
// shared machine: each set of runs that a ratio compares ran back to back, under similar load.
#include <algorithm>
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
#include <tuple>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include "app/compare/image_files.h"
#include "nodes/sink/video_decoder.h"
#include "bench/pipeline_rewrite.h"
#include "bench/machine.h"

namespace {

namespace fs = std::filesystem;

using r2m::bench::asset_present;
using r2m::bench::source_dir;
using r2m::bench::load_pipeline;
using r2m::bench::write_pipeline;

using r2m::bench::cpu_model;

struct Figures {
  bool ok = false;
  double indirect_ms = 0, frame_ms = 0, threshold_ms = 0, relative_threshold = 0, cut_size = 0, psnr_y = 0;
  double shadow_rays = 0;  // of the indirect node: its work, whatever the machine's load
  fs::path out;
};

// Node names of the second encoder that runs beside the first (see with_second_encoder).
constexpr const char* second_encoder = "encode_q48";
constexpr const char* second_mux = "out_q48";
constexpr const char* second_video = "video-q48.mpg";
constexpr int second_qscale = 48;

Figures run(const fs::path& pipeline, int size, int frames, int qscale, const fs::path& out, const std::string& extra) {
  const std::string command = "cd '" + source_dir().string() + "' && '" R2M_BINARY "' run '" + pipeline.string() +
                              "' --quiet --frames " + std::to_string(frames) + " --resolution " +
                              std::to_string(size) + "x" + std::to_string(size) + " --set encode.qscale=" +
                              std::to_string(qscale) + " " + extra + " --out '" + out.string() + "' > '" +
                              (out.string() + ".log") + "' 2>&1";
  Figures figures;
  figures.out = out;
  if (std::system(command.c_str()) != 0) {
    std::printf("  run failed: %s (log %s.log)\n", pipeline.c_str(), out.c_str());
    return figures;
  }
  std::ifstream in(out / "stats.json");
  const nlohmann::json stats = nlohmann::json::parse(in);
  const auto& all = stats.at("frames");
  int counted = 0;
  for (std::size_t frame = 1; frame < all.size(); ++frame, ++counted) {
    const auto& f = all[frame];
    for (const auto& [name, node] : f.at("nodes").items()) {
      if (name == second_encoder || name == second_mux) continue;  // not part of the pipeline measured
      const double ms = node.at("ms").get<double>();
      figures.frame_ms += ms;
      const std::string type = node.at("type").get<std::string>();
      if (name == "indirect") {
        figures.indirect_ms += ms;
        figures.shadow_rays += node.at("counters").value("shadow_rays", 0.0);
      }
      if (type == "dct_threshold" || type == "reproject") figures.threshold_ms += ms;
    }
    figures.relative_threshold += f.value("mean_relative_threshold", 0.0);
    figures.cut_size += f.value("mean_cut_size", 0.0);
    figures.psnr_y += f.value("psnr_y", 0.0);
  }
  if (counted > 0) {
    for (double* value : {&figures.indirect_ms, &figures.frame_ms, &figures.threshold_ms, &figures.relative_threshold,
                          &figures.cut_size, &figures.psnr_y, &figures.shadow_rays})
      *value /= counted;
  }
  figures.ok = true;
  return figures;
}

// <scene>.yaml without the coupling: the nodes dct_threshold and reproject and every edge that
// touches them go, so cached_indirect's threshold input is unconnected (its 2 % rule).
YAML::Node uncoupled_pipeline(const std::string& scene) {
  YAML::Node pipeline = load_pipeline(scene, scene + "-cache-2pct");
  YAML::Node nodes = pipeline["nodes"];
  std::vector<std::string> removed;
  for (const auto& node : nodes) {
    const std::string type = node.second["type"].as<std::string>();
    if (type == "dct_threshold" || type == "reproject") removed.push_back(node.first.as<std::string>());
  }
  for (const auto& name : removed) nodes.remove(name);
  YAML::Node edges(YAML::NodeType::Sequence);
  for (const auto& edge : pipeline["edges"]) {
    const std::string text = edge.as<std::string>();
    bool touches = false;
    for (const auto& name : removed)
      if (text.find(name + ".") != std::string::npos || text.find(name + " ") != std::string::npos) touches = true;
    if (!touches) edges.push_back(text);
  }
  pipeline["edges"] = edges;
  return pipeline;
}

// <scene>.yaml with one lightcut per pixel and the direct light counted in its 2 % fallback
// (frame 0, pixels without a carried threshold), as the reference counts it.
YAML::Node per_pixel_pipeline(const std::string& scene) {
  YAML::Node pipeline = load_pipeline(scene, scene + "-per-pixel");
  pipeline["nodes"]["indirect"]["strategy"] = "per_pixel";
  bool counted = false;  // the default pipelines count it already
  for (const auto& edge : pipeline["edges"]) counted = counted || edge.as<std::string>() == "direct -> indirect.direct";
  if (!counted) pipeline["edges"].push_back("direct -> indirect.direct");
  return pipeline;
}

// A second encoder at qscale 48 on the same frames, into its own file: for the runs whose
// rendering does not depend on the encoder's qscale (no map steers them).
YAML::Node with_second_encoder(YAML::Node pipeline) {
  YAML::Node encoder = YAML::Clone(pipeline["nodes"]["encode"]);
  encoder["qscale"] = second_qscale;
  pipeline["nodes"][second_encoder] = encoder;
  YAML::Node mux = YAML::Clone(pipeline["nodes"]["out"]);
  mux["path"] = second_video;
  pipeline["nodes"][second_mux] = mux;
  pipeline["edges"].push_back(std::string("frame -> ") + second_encoder + ".frame");
  pipeline["edges"].push_back(std::string("eye.motion -> ") + second_encoder + ".motion");
  pipeline["edges"].push_back(std::string(second_encoder) + ".stream -> " + second_mux);
  return pipeline;
}

// Fraction of lit pixels whose |Y - Y_truth| exceeds the threshold that steered them, frames 1..
double exceeding_fraction(const fs::path& run, const fs::path& truth, int frames) {
  const auto read = [](const fs::path& path) {
    std::optional<r2m::app::FloatImage> image = r2m::app::read_pfm(path);
    return image ? std::move(image->pixels) : std::vector<float>{};
  };
  std::size_t lit = 0, exceeding = 0;
  for (int frame = 1; frame < frames; ++frame) {
    char stem[16];
    std::snprintf(stem, sizeof stem, "%04d_", frame);
    const auto y = read(run / "aux" / (std::string(stem) + "luminance.pfm"));
    const auto t = read(truth / "aux" / (std::string(stem) + "luminance.pfm"));
    const auto threshold = read(run / "aux" / (std::string(stem) + "threshold.pfm"));
    for (std::size_t i = 0; i < t.size() && i < y.size() && i < threshold.size(); ++i) {
      if (t[i] <= 0.0f) continue;
      ++lit;
      if (std::abs(y[i] - t[i]) > threshold[i]) ++exceeding;
    }
  }
  return lit ? static_cast<double>(exceeding) / static_cast<double>(lit) : 0.0;
}

fs::path video_of(const fs::path& out) {
  for (const auto& entry : fs::directory_iterator(out))
    if ((entry.path().extension() == ".mpg" || entry.path().extension() == ".m2v") &&
        entry.path().filename() != second_video)
      return entry.path();
  return out / "video.mpg";
}

// The video a run coded at `qscale`: the second encoder's for a two-encoder run at 48.
fs::path video_at(const Figures& run, int qscale, bool two_encoders) {
  return two_encoders && qscale == second_qscale ? run.out / second_video : video_of(run.out);
}

// Mean luma PSNR of `test` against `truth` over frames first.. (frame 0 is not steered).
double coded_psnr(const fs::path& test_video, const fs::path& truth_video, std::size_t first = 1) {
  const auto test = r2m::sink::decode_video_file(test_video.string());
  const auto truth = r2m::sink::decode_video_file(truth_video.string());
  if (test.size() != truth.size()) return std::nan("");  // GOPs would not line up
  double sum = 0;
  std::size_t count = 0;
  for (std::size_t i = first; i < truth.size(); ++i, ++count) sum += r2m::sink::luma_psnr(truth[i], test[i]);
  return count ? sum / static_cast<double>(count) : std::nan("");
}

template <typename... Values>
std::string fmt(const char* format, Values... values) {
  char text[64];
  std::snprintf(text, sizeof text, format, values...);
  return text;
}

std::string decibels(double value) { return std::isnan(value) ? "-" : fmt("%.2fdB", value); }

}  // namespace

int main(int argc, char** argv) {
  const int size = argc > 1 ? std::atoi(argv[1]) : 512;
  const int frames = argc > 2 ? std::atoi(argv[2]) : 4;
  const int accuracy_size = argc > 3 ? std::atoi(argv[3]) : 96;
  const bool truth_at_size = argc > 4 ? std::atoi(argv[4]) != 0 : true;
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // progress shows while the runs go
  const fs::path folder = fs::temp_directory_path() / ("r2m-coupling-bench-" + std::to_string(std::random_device{}()));
  fs::create_directories(folder);
  std::printf("coupling_speedup_bench: %dx%d, %d frames per run (means over frames 1..%d)\n", size, size, frames,
              frames - 1);
  std::printf("machine: %s, %u hardware threads\n\n", cpu_model().c_str(), std::thread::hardware_concurrency());

  std::vector<std::string> scenes = {"cornell-box"};
  if (asset_present("sponza")) scenes.push_back("sponza");
  if (asset_present("sibenik")) scenes.push_back("sibenik");

  std::printf("%-12s %3s  %-12s %11s %11s %12s %8s %7s %11s %11s\n", "scene", "q", "run", "indirect ms", "frame ms",
              "shadow rays", "dY/Y", "cut", "PSNR vs GT", "vs 2 % ref");
  for (const std::string& scene : scenes) {
    // qscale-independent renderings: once, coded at both qscales.
    const std::string base = scene + "-both";
    const Figures truth =
        truth_at_size ? run(write_pipeline(with_second_encoder(load_pipeline(scene + "-groundtruth", scene + "-truth")),
                                           folder),
                            size, frames, 2, folder / (base + "-truth"), "")
                      : Figures{};
    const Figures constant =
        run(write_pipeline(with_second_encoder(load_pipeline(scene + "-reference", scene + "-constant")), folder), size,
            frames, 2, folder / (base + "-constant"), "");
    const Figures cache =
        run(write_pipeline(with_second_encoder(uncoupled_pipeline(scene)), folder), size, frames, 2,
            folder / (base + "-cache"), "");
    const fs::path per_pixel_yaml = write_pipeline(per_pixel_pipeline(scene), folder);
    for (int qscale : {2, 48}) {
      const std::string tag = scene + "-q" + std::to_string(qscale);
      const Figures adaptive = run(source_dir() / "pipelines" / (scene + ".yaml"), size, frames, qscale,
                                   folder / (tag + "-adaptive"), "");
      const Figures per_pixel = run(per_pixel_yaml, size, frames, qscale, folder / (tag + "-per-pixel"), "");
      const auto row = [&](const char* name, const Figures& f, bool two_encoders) {
        if (!f.ok) return;
        const fs::path video = video_at(f, qscale, two_encoders);
        const double vs_truth = truth.ok ? coded_psnr(video, video_at(truth, qscale, true)) : std::nan("");
        const double vs_constant = constant.ok && &f != &constant ? coded_psnr(video, video_at(constant, qscale, true))
                                                                  : std::nan("");
        // The references have no map (no relative threshold of theirs in stats.json).
        const std::string threshold = f.relative_threshold > 0 ? fmt("%7.1f%%", 100.0 * f.relative_threshold) : "      -";
        std::printf("%-12s %3d  %-12s %11.1f %11.1f %12.0f %8s %7.1f %11s %11s\n", scene.c_str(), qscale, name,
                    f.indirect_ms, f.frame_ms, f.shadow_rays, threshold.c_str(), f.cut_size, decibels(vs_truth).c_str(),
                    decibels(vs_constant).c_str());
      };
      row("adaptive", adaptive, false);
      row("per-pixel", per_pixel, false);
      row("cache 2 %", cache, true);
      row("constant 2 %", constant, true);
      const std::tuple<const char*, const Figures*, const char*, const Figures*> ratios[] = {
          {"adaptive", &adaptive, "constant 2 %", &constant},
          {"adaptive", &adaptive, "cache 2 %", &cache},
          {"per-pixel", &per_pixel, "constant 2 %", &constant}};
      for (const auto& [name, steered, reference_name, reference] : ratios) {
        if (!steered->ok || !reference->ok) continue;
        std::printf("%-12s %3d  %-9s over %-12s lightcut stage %.2fx (shadow rays %.2fx), whole frame %.2fx\n",
                    scene.c_str(), qscale, name, reference_name, reference->indirect_ms / steered->indirect_ms,
                    reference->shadow_rays / steered->shadow_rays, reference->frame_ms / steered->frame_ms);
      }
    }
  }
  std::printf("\npaper, Table 1: lightcut speed-up 1.5-1.9x at qscale 2, 3.1-5.2x at 48; mean relative threshold\n"
              "~6-8 %% at qscale 2, 13-15 %% at 48; mean cut 281 -> 152 lights at qscale 16 (textured conference).\n");
  if (accuracy_size <= 0) {
    std::error_code ignored;
    fs::remove_all(folder, ignored);
    return 0;
  }

  // The three strategies on the Cornell box: cost of the perceptual model and accuracy.
  std::printf("\nstrategies on the Cornell box, %dx%d, per-pixel lightcuts steered by the map, %d frames, against "
              "brute force on the same VPLs:\n",
              accuracy_size, accuracy_size, frames);
  std::printf("%3s  %-24s %12s %11s %9s %9s %10s %12s\n", "q", "strategy", "model+carry", "indirect ms", "dY/Y", "cut",
              "exceeding", "PSNR vs GT");
  for (int qscale : {16, 48}) {
    const std::string tag = "accuracy-q" + std::to_string(qscale);
    const Figures truth = run(source_dir() / "pipelines/cornell-box-groundtruth.yaml", accuracy_size, frames, qscale,
                              folder / (tag + "-truth"), "--dump aux");
    const Figures constant = run(source_dir() / "pipelines/cornell-box-reference.yaml", accuracy_size, frames, qscale,
                                 folder / (tag + "-constant"), "--dump aux");
    if (truth.ok && constant.ok)
      std::printf("%3d  %-24s %12s %11.1f %9s %9.1f %10s %10.2fdB\n", qscale, "constant 2 % (reference)", "",
                  constant.indirect_ms, "", constant.cut_size, "", coded_psnr(video_of(constant.out), video_of(truth.out)));
    const std::pair<const char*, const char*> strategies[] = {
        {"cornell-box", "motion_compensated"},
        {"cornell-box-quantization-dependent", "quantization_dependent"},
        {"cornell-box-intra-propagated", "intra_propagated"}};
    for (const auto& [pipeline, strategy] : strategies) {
      const Figures f = run(source_dir() / "pipelines" / (std::string(pipeline) + ".yaml"), accuracy_size, frames,
                            qscale, folder / (tag + "-" + pipeline), "--dump aux --set indirect.strategy=per_pixel");
      if (!f.ok || !truth.ok) continue;
      std::printf("%3d  %-24s %10.2fms %11.1f %8.1f%% %9.1f %9.2f%% %10.2fdB\n", qscale, strategy,
                  f.threshold_ms, f.indirect_ms, 100.0 * f.relative_threshold, f.cut_size,
                  100.0 * exceeding_fraction(f.out, truth.out, frames), coded_psnr(video_of(f.out), video_of(truth.out)));
    }
  }
  std::error_code ignored;
  fs::remove_all(folder, ignored);
  return 0;
}
