#pragma once
// Runs of the coupled pipelines through the built r2m at test size, and what the coupling
// tests read back from them: stats.json per frame, aux PFMs, the decoded video.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "app/compare/image_files.h"
#include "nodes/sink/video_decoder.h"
#include "tests/test_support.h"

namespace r2m::coupling {

// Small enough that a run takes seconds on a loaded machine: 64x64, four frames (I B B P with
// the default GOP), a tenth of the default photons (the same VPL set in every run at a scene).
struct RunSettings {
  int frames = 4;
  int size = 64;
  int photons = 30000;
  int qscale = 16;
  bool dump_aux = false;
  bool save_frames = false;  // frames/NNNN.png: the uncoded displayed frames
  std::string extra;  // further --set options
};

struct Run {
  std::filesystem::path out;
  testing::CommandResult result;
  nlohmann::json stats;

  bool ok() const { return result.exit_code == 0; }
  const nlohmann::json& frame(int index) const { return stats.at("frames").at(index); }
  int frame_count() const { return static_cast<int>(stats.at("frames").size()); }
  std::filesystem::path video() const {
    for (const auto& entry : std::filesystem::directory_iterator(out))
      if (entry.path().extension() == ".mpg" || entry.path().extension() == ".m2v") return entry.path();
    return out / "video.mpg";
  }
};

inline Run run_pipeline(const std::string& pipeline, const RunSettings& settings, const std::filesystem::path& out) {
  Run run;
  run.out = out;
  const std::string size = std::to_string(settings.size);
  // A bare name is one of the repository's pipelines; a path (a rewritten pipeline) as it is.
  const std::string file = std::filesystem::path(pipeline).is_absolute() ? pipeline : "pipelines/" + pipeline;
  std::string arguments = "run '" + file + "' --quiet --frames " + std::to_string(settings.frames) +
                          " --resolution " + size + "x" + size + " --set encode.qscale=" +
                          std::to_string(settings.qscale) + " --set photons.photons=" +
                          std::to_string(settings.photons) + " " + settings.extra + " --out '" + out.string() + "'";
  if (settings.dump_aux) arguments += " --dump aux";
  if (settings.save_frames) arguments += " --save-frames";
  run.result = testing::run_r2m(arguments);
  if (run.ok()) run.stats = testing::read_json(out / "stats.json");
  return run;
}

// An aux buffer the run must have written, as r2m compare reads it.
inline std::vector<float> read_pfm(const std::filesystem::path& path) {
  std::optional<app::FloatImage> image = app::read_pfm(path);
  if (!image) throw std::runtime_error("missing PFM: " + path.string());
  return std::move(image->pixels);
}

inline std::filesystem::path aux(const Run& run, int frame, const std::string& name) {
  char stem[16];
  std::snprintf(stem, sizeof stem, "%04d", frame);
  return run.out / "aux" / (std::string(stem) + "_" + name + ".pfm");
}

// Mean over frames [first, end) of a per-frame statistic.
inline double mean_statistic(const Run& run, const std::string& name, int first = 1) {
  double sum = 0;
  int count = 0;
  for (int frame = first; frame < run.frame_count(); ++frame) {
    sum += run.frame(frame).at(name).get<double>();
    ++count;
  }
  return count > 0 ? sum / count : 0.0;
}

// How much of its budget a run spent: over the lit pixels of frames 1.. (frame 0 has no map),
// the actual error |Y - Y_truth| of the total luminance against the ΔY that steered the pixel
// (the shading node's aux `threshold`, the 2 % fallback applied).
struct BudgetSpent {
  std::size_t pixels = 0;
  double over = 0;  // share of pixels with error > ΔY
  double p50 = 0, p99 = 0;
  double mean_relative_error = 0;  // |Y - Y_truth| / Y_truth
};

inline BudgetSpent budget_spent(const Run& run, const Run& truth_run) {
  std::vector<double> ratios;
  std::size_t over = 0;
  double relative_error_sum = 0;
  for (int frame = 1; frame < run.frame_count(); ++frame) {
    const std::vector<float> y = read_pfm(aux(run, frame, "luminance"));
    const std::vector<float> truth = read_pfm(aux(truth_run, frame, "luminance"));
    const std::vector<float> threshold = read_pfm(aux(run, frame, "threshold"));
    if (y.size() != truth.size() || y.size() != threshold.size()) throw std::runtime_error("aux sizes differ");
    for (std::size_t i = 0; i < y.size(); ++i) {
      if (!(truth[i] > 0.0f) || !(threshold[i] > 0.0f)) continue;  // background
      const double error = std::abs(static_cast<double>(y[i]) - truth[i]);
      ratios.push_back(error / threshold[i]);
      relative_error_sum += error / truth[i];
      if (error > threshold[i]) ++over;
    }
  }
  if (ratios.empty()) throw std::runtime_error("no lit pixel");
  BudgetSpent spent;
  spent.pixels = ratios.size();
  spent.over = static_cast<double>(over) / static_cast<double>(ratios.size());
  spent.mean_relative_error = relative_error_sum / static_cast<double>(ratios.size());
  std::sort(ratios.begin(), ratios.end());
  spent.p50 = ratios[ratios.size() / 2];
  spent.p99 = ratios[std::min(ratios.size() - 1, ratios.size() * 99 / 100)];
  return spent;
}

}  // namespace r2m::coupling
