// time_to_equal_error_bench: why this renderer exists. Per scene, how many paths per pixel, and
// how many CPU seconds, the unbiased path tracer (<scene>-pathtraced.yaml) needs to be as close
// to a converged reference as the shipped default pipeline (<scene>.yaml) is, beside the
// default's own CPU time per frame. The built r2m runs, one after the other, on one thread (so
// that a node's thread CPU time is all the CPU it took, and other work on the machine moves it
// little):
//   converged  <scene>-pathtraced.yaml, frame 0, `converged` paths per pixel (or a run directory
//              given as reference=SCENE:DIR,..., e.g. one made earlier at the same size; it needs
//              aux/0000_luminance.pfm)
//   default    <scene>.yaml, frames 0..frames-1: its error is frame 0's (as the path tracer's),
//              its CPU time per frame the mean of its nodes' thread CPU time over frames 1..
//              (frame 0, which traces the photons and builds the tree once, printed apart)
//   path trace <scene>-pathtraced.yaml, frame 0, 1, 2, 4, ... paths per pixel until its error
//              is no larger than the default's at both p50 and p99 (or max_samples)
// The error is `r2m compare`'s true error: |Y - Y_ref| / Y_ref of the aux luminance after a
// 1.5 px Gaussian blur of both (the physics acceptance's measure), p50 and p99; and the same
// unblurred (sigma 0), which is what a viewer sees of the path tracer's noise in one frame.
// Printed per scene, for each measure: the default's error and CPU time, and per percentile the
// first power of two of paths that reaches it, its CPU seconds, and the paths an error falling
// as 1/sqrt(paths) through the last two runs predicts.
//
//   build/bench/time_to_equal_error_bench [size=256] [frames=4] [scenes=cornell-box,sponza,sibenik]
//       [converged=4096] [reference=cornell-box:DIR,...] [max_samples=4096] [out=DIR]
//
// Sponza and Sibenik run when R2M_ASSETS has them.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/compare/image_files.h"
#include "app/compare/measurement.h"
#include "bench/arguments.h"
#include "bench/bench_files.h"
#include "bench/machine.h"

namespace {

namespace fs = std::filesystem;
using namespace r2m;
using r2m::bench::split;
using r2m::bench::asset_present;
using r2m::bench::cpu_model;
using r2m::bench::load_average;
using r2m::bench::source_dir;

std::map<std::string, std::string> parse_arguments(int argc, char** argv) {
  std::map<std::string, std::string> arguments;
  for (int i = 1; i < argc; ++i) {
    const std::string text = argv[i];
    const auto equals = text.find('=');
    if (equals == std::string::npos) {
      std::fprintf(stderr, "arguments are key=value, not '%s'\n", argv[i]);
      std::exit(2);
    }
    arguments[text.substr(0, equals)] = text.substr(equals + 1);
  }
  return arguments;
}

bool run_r2m(const fs::path& pipeline, const fs::path& out, const std::string& options) {
  std::error_code ec;
  fs::remove_all(out, ec);  // a longer earlier run's dumps would be read
  fs::create_directories(out.parent_path());  // for the log beside it
  const std::string command = "cd '" + source_dir().string() + "' && '" R2M_BINARY "' run '" + pipeline.string() +
                              "' --quiet --threads 1 --dump aux " + options + " --out '" + out.string() + "' > '" +
                              out.string() + ".log' 2>&1";
  if (std::system(command.c_str()) == 0) return true;
  std::printf("  run failed: %s (log %s.log)\n", pipeline.c_str(), out.c_str());
  return false;
}

// Thread CPU milliseconds of every node, per frame in order.
std::vector<double> cpu_ms_per_frame(const fs::path& run) {
  std::ifstream in(run / "stats.json");
  const nlohmann::json stats = nlohmann::json::parse(in);
  std::vector<double> frames;
  for (const auto& frame : stats.at("frames")) {
    double ms = 0;
    for (const auto& [name, node] : frame.at("nodes").items()) ms += node.value("cpu_ms", 0.0);
    frames.push_back(ms);
  }
  return frames;
}

// The path tracer's accumulated paths per pixel in frame 0 of a run.
double paths_per_pixel(const fs::path& run) {
  std::ifstream in(run / "stats.json");
  const nlohmann::json stats = nlohmann::json::parse(in);
  for (const auto& [name, node] : stats.at("frames").at(0).at("nodes").items())
    if (node.value("type", "") == "path_trace") return node.at("counters").value("samples_per_pixel", std::nan(""));
  return std::nan("");
}

struct Error {
  double p50 = std::nan(""), p99 = std::nan("");
};

Error error_of(const fs::path& run, const app::FloatImage& reference, double sigma) {
  const auto image = app::read_pfm(run / "aux" / "0000_luminance.pfm");
  if (!image || image->pixels.size() != reference.pixels.size()) return {};
  const app::RelativeErrorSummary summary = app::summarise_relative_errors(
      {app::relative_error_map(image->pixels, reference.pixels, reference.width, reference.height, sigma)});
  return {summary.p50, summary.p99};
}

struct TraceRun {
  int samples = 0;
  double cpu_s = 0;
  std::map<double, Error> errors;  // by sigma
};

}  // namespace

int main(int argc, char** argv) {
  auto arguments = parse_arguments(argc, argv);
  auto get = [&](const std::string& key, const std::string& fallback) {
    return arguments.contains(key) ? arguments.at(key) : fallback;
  };
  const int size = std::stoi(get("size", "256"));
  const int frames = std::max(2, std::stoi(get("frames", "4")));
  const int converged = std::stoi(get("converged", "4096"));
  const int max_samples = std::stoi(get("max_samples", "4096"));
  const std::vector<std::string> scenes = split(get("scenes", "cornell-box,sponza,sibenik"), ',');
  const fs::path out = get("out", (fs::temp_directory_path() / "time_to_equal_error").string());
  fs::create_directories(out);
  const std::string resolution = std::to_string(size) + "x" + std::to_string(size);
  const std::vector<double> sigmas = {app::reference_blur_sigma, 0.0};
  std::map<std::string, fs::path> given_references;
  for (const std::string& item : split(get("reference", ""), ',')) {
    const auto colon = item.find(':');
    if (colon == std::string::npos) {
      std::fprintf(stderr, "reference= takes SCENE:DIR, not '%s'\n", item.c_str());
      return 2;
    }
    given_references[item.substr(0, colon)] = item.substr(colon + 1);
  }

  std::printf("time_to_equal_error_bench: %s, one thread per run; load average %.1f at the start; %s, frames %d\n",
              cpu_model().c_str(), load_average(), resolution.c_str(), frames);
  for (const std::string& scene : scenes) {
    if (scene != "cornell-box" && !asset_present(scene)) {
      std::printf("\n%s: skipped, R2M_ASSETS has no %s\n", scene.c_str(), scene.c_str());
      continue;
    }
    const fs::path pipelines = source_dir() / "pipelines";
    const fs::path traced = pipelines / (scene + "-pathtraced.yaml");
    const fs::path shipped = pipelines / (scene + ".yaml");
    std::printf("\n%s (%s against %s), load average %.1f\n", scene.c_str(), shipped.filename().c_str(),
                traced.filename().c_str(), load_average());

    fs::path reference_run = out / scene / "converged";
    if (given_references.contains(scene)) {
      reference_run = given_references.at(scene);
      std::printf("  converged reference: %s (given)\n", reference_run.c_str());
    } else if (!run_r2m(traced, reference_run,
                        "--frames 1 --resolution " + resolution + " --set reference.samples=" + std::to_string(converged))) {
      continue;
    }
    const auto reference = app::read_pfm(reference_run / "aux" / "0000_luminance.pfm");
    const auto variance = app::read_pfm(reference_run / "aux" / "0000_variance.pfm");
    if (!reference) {
      std::printf("  no aux/0000_luminance.pfm in %s\n", reference_run.c_str());
      continue;
    }
    std::printf("  converged reference: %.0f paths per pixel, %dx%d\n", paths_per_pixel(reference_run),
                reference->width, reference->height);
    if (variance && variance->pixels.size() == reference->pixels.size()) {
      std::vector<double> noise = app::relative_noise(reference->pixels, variance->pixels, reference->width,
                                                      reference->height);
      std::sort(noise.begin(), noise.end());
      std::printf("  the converged reference's own noise after the blur: p50 %.2f %%, p99 %.2f %%\n",
                  100 * app::sorted_quantile(noise, 0.5), 100 * app::sorted_quantile(noise, 0.99));
    }

    const fs::path default_run = out / scene / "default";
    if (!run_r2m(shipped, default_run, "--frames " + std::to_string(frames) + " --resolution " + resolution)) continue;
    const std::vector<double> default_cpu = cpu_ms_per_frame(default_run);
    double steady_ms = 0;
    for (std::size_t f = 1; f < default_cpu.size(); ++f) steady_ms += default_cpu[f];
    steady_ms /= static_cast<double>(default_cpu.size() - 1);
    std::map<double, Error> target;
    for (double sigma : sigmas) target[sigma] = error_of(default_run, *reference, sigma);
    std::printf("  default: CPU %.2f s per frame (frames 1..%d; frame 0 %.2f s)\n", steady_ms / 1000, frames - 1,
                default_cpu.front() / 1000);

    std::vector<TraceRun> traces;
    for (int samples = 1; samples <= max_samples; samples *= 2) {
      const fs::path run = out / scene / ("pt" + std::to_string(samples));
      if (!run_r2m(traced, run, "--frames 1 --resolution " + resolution + " --set reference.samples=" +
                                    std::to_string(samples)))
        break;
      TraceRun trace{samples, cpu_ms_per_frame(run).front() / 1000, {}};
      bool reached = true;
      for (double sigma : sigmas) {
        trace.errors[sigma] = error_of(run, *reference, sigma);
        reached = reached && trace.errors[sigma].p50 <= target[sigma].p50 && trace.errors[sigma].p99 <= target[sigma].p99;
      }
      traces.push_back(trace);
      if (reached) break;
    }
    for (double sigma : sigmas) {
      std::printf("  %s:\n", sigma > 0 ? "blurred 1.5 px (the acceptance's measure)" : "unblurred (one frame as seen)");
      for (const char* which : {"p50", "p99"}) {
        auto pick = [&](const Error& e) { return std::string(which) == "p50" ? e.p50 : e.p99; };
        const double goal = pick(target[sigma]);
        const TraceRun* first = nullptr;
        const TraceRun* before = nullptr;
        for (const TraceRun& t : traces) {
          if (pick(t.errors.at(sigma)) <= goal) {
            first = &t;
            break;
          }
          before = &t;
        }
        // Error falling as 1/sqrt(paths) from the last run above the goal (or the first below).
        const TraceRun* anchor = before ? before : first;
        const double predicted =
            anchor ? anchor->samples * std::pow(pick(anchor->errors.at(sigma)) / goal, 2) : std::nan("");
        if (first)
          std::printf("    %s: default %6.2f %%; path tracer reaches it at %4d paths/pixel (%6.2f %%), CPU %7.2f s "
                      "(%.1fx the default's frame); 1/sqrt predicts %.1f paths\n",
                      which, 100 * goal, first->samples, 100 * pick(first->errors.at(sigma)), first->cpu_s,
                      first->cpu_s / (steady_ms / 1000), predicted);
        else
          std::printf("    %s: default %6.2f %%; path tracer not there at %d paths/pixel (%.2f %%); 1/sqrt predicts "
                      "%.1f paths\n",
                      which, 100 * goal, traces.empty() ? 0 : traces.back().samples,
                      traces.empty() ? std::nan("") : 100 * pick(traces.back().errors.at(sigma)), predicted);
      }
    }
    std::printf("  path tracer runs:");
    for (const TraceRun& t : traces)
      std::printf(" %d:%.2fs/p50 %.2f%%/p99 %.1f%%", t.samples, t.cpu_s, 100 * t.errors.at(sigmas[0]).p50,
                  100 * t.errors.at(sigmas[0]).p99);
    std::printf("\n");
  }
  return 0;
}
