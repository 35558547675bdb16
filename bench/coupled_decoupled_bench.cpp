// coupled_decoupled_bench: the coupled pipeline against the decoupled one, the comparison the
// paper is about, and what the coupled pipeline's encoder costs against FFmpeg's on the same
// pictures. For each scene (the Cornell box and the walker; Sponza, Sibenik and the conference
// room when R2M_ASSETS has them), the built r2m runs, one after the other in this process:
//   coupled    pipelines/<scene>.yaml: the renderer steered by the encoder's threshold map, the
//              encoder taking the renderer's exact motion (mpeg_encode)
//   decoupled  pipelines/<scene>-decoupled.yaml: the 2 % reference renderer (lightcut_constant),
//              then FFmpeg's mpeg2video with its own motion search (ffmpeg_encode)
//   truth      pipelines/<scene>-groundtruth.yaml with --save-frames: every VPL at every pixel,
//              uncoded (once per scene; slow)
// all at the same size, frames and qscale. Coupled and decoupled run twice each: on all cores,
// for the frame time on the wall and the frames per second; and on one thread, for the CPU time
// per frame (the sum of its nodes' thread CPU time, so that the machine's other load counts as
// little as it can). Printed per scene: wall and CPU milliseconds per frame, frames per second,
// the bitrate, and the luma PSNR of the decoded video against the uncoded ground truth frames
// (pooled over the frames, as `r2m compare` computes "coded vs truth"), then the coupled
// pipeline's speed-up and PSNR difference.
//
// The encoders: the one-thread run of the coupled pipeline also codes its displayed frames with
// the decoupled pipeline's ffmpeg_encode (a second branch off the tonemap node, left out of the
// coupled frame time), so mpeg_encode and ffmpeg_encode code identical pictures in one process
// on one thread: their CPU milliseconds per picture (thread CPU time of the node over the run's
// pictures, I-picture included) and the ratio. With before=R2M, another build of r2m (say
// main's) runs that same pipeline too, for mpeg_encode before and after in the same sitting,
// and the two mpeg_encode videos are compared byte for byte: the exact motion must give the
// encoder the same vectors in both builds, so the video must not change.
//
//   build/bench/coupled_decoupled_bench [size=512] [frames=4] [qscale=16]
//       [scenes=cornell-box,walker,sponza,sibenik,conference] [truth_cache=DIR] [before=PATH-TO-R2M]
//       [encoders_only=1]
//
// truth_cache keeps the ground truth runs for later (default: a temporary folder). encoders_only
// runs only the one-thread coupled runs with the second encoder (no truth, no decoupled run).
// Times and rates of the pipelines exclude frame 0 (it builds what later frames reuse, and the
// coupled pipeline has no threshold map yet); so does the PSNR. Keep `frames` a whole number of
// anchor distances plus one (4, 7, 13, ...: I B B P ...) so that no run ends on a B-picture
// coded as P. The figures are those of a shared machine: the machine is named first, and each
// row prints the load average its runs started at.
//
// Measured on an AMD EPYC with 2 cores (AVX2), load average 8-13 from other builds, against
// main's r2m (before=) on the Cornell box at 512x512, qscale 16: with frames=13, mpeg_encode
// 2.33 and 2.37 ms per picture (main: 18.65 and 18.27), ffmpeg_encode 2.71 and 2.77 ms, so
// mpeg_encode / ffmpeg_encode 0.86 (main: 6.8-7.6), the video byte-identical; with frames=4,
// 3.04 against 2.68 ms (1.14: the I-picture weighs a quarter), the coupled pipeline 1.82x less
// CPU per frame than the decoupled one at 35 % less bitrate and 1.29 dB lower PSNR against the
// uncoded ground truth (42.84 against 44.13 dB).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include "app/compare/image_files.h"
#include "app/compare/measurement.h"
#include "bench/pipeline_rewrite.h"
#include "bench/machine.h"
#include "nodes/sink/video_decoder.h"

namespace {

namespace fs = std::filesystem;

using r2m::bench::asset_present;
using r2m::bench::source_dir;
using r2m::bench::load_pipeline;
using r2m::bench::write_pipeline;

using r2m::bench::cpu_model;
using r2m::bench::load_average;

// The second encoder of the coupled one-thread run: the decoupled pipeline's, on the same frames.
constexpr const char* kBaselineEncoder = "baseline_encode";
constexpr const char* kBaselineMux = "baseline_out";

// A one-thread run: the CPU time of its nodes.
struct CpuRun {
  bool ok = false;
  fs::path out;
  double load = 0;            // 1-minute load average when the run started
  double cpu_ms = 0;          // per frame, frames 1.., summed over the pipeline's own nodes
  double encoder_cpu_ms = 0;  // the pipeline's encoder (mpeg_encode or ffmpeg_encode), per picture
  double baseline_cpu_ms = 0; // the second encoder, when the pipeline has one, per picture
  int pictures = 0;
};

struct Run {
  bool ok = false;
  fs::path out;
  double load = 0;     // 1-minute load average when the run started
  double wall_ms = 0;  // per frame, frames 1..
  double kbps = 0;     // frames 1.., at the pipeline's frame rate
  CpuRun cpu;          // the same pipeline, or the coupled one with the second encoder, on one thread
};

bool run_r2m(const fs::path& pipeline, const fs::path& out, const std::string& options,
             const std::string& binary = R2M_BINARY) {
  const std::string command = "cd '" + source_dir().string() + "' && '" + binary + "' run '" + pipeline.string() +
                              "' --quiet " + options + " --out '" + out.string() + "' > '" + out.string() +
                              ".log' 2>&1";
  if (std::system(command.c_str()) == 0) return true;
  std::printf("  run failed: %s (log %s.log)\n", pipeline.c_str(), out.c_str());
  return false;
}

nlohmann::json read_json(const fs::path& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

// Frame time on the wall after frame 0: from the end of frame 0's last node to the end of the
// last frame's, over the frames between (frames overlap in flight, so no one frame has a time
// of its own).
double wall_ms_per_frame(const fs::path& trace_file) {
  std::map<int, double> end_us;
  // Held here: a range-for over a member of read_json's temporary would read a destroyed object.
  const nlohmann::json trace = read_json(trace_file);
  for (const auto& event : trace.at("traceEvents")) {
    if (event.value("ph", "") != "X") continue;
    const int frame = event.at("args").value("frame", -1);
    const double end = event.at("ts").get<double>() + event.at("dur").get<double>();
    end_us[frame] = std::max(end_us[frame], end);
  }
  if (end_us.size() < 2 || !end_us.contains(0)) return std::nan("");
  return (end_us.rbegin()->second - end_us.at(0)) / 1000.0 / static_cast<double>(end_us.rbegin()->first);
}

// On one thread, the CPU time per frame and the encoders' per picture. Every picture is counted,
// the I-picture too: a B-picture is coded in a later frame's run of the encoder (after its
// backward reference), so the encoder's time has no per-frame split to drop frame 0 from.
CpuRun cpu_run(const fs::path& pipeline, const fs::path& out, const std::string& options,
               const std::string& binary = R2M_BINARY) {
  CpuRun run;
  run.out = out;
  run.load = load_average();
  if (!run_r2m(pipeline, out, options + " --threads 1", binary)) return run;
  const nlohmann::json cpu = read_json(out / "stats.json");
  const auto& cpu_frames = cpu.at("frames");
  double work = 0, encoder = 0, baseline = 0;
  for (std::size_t f = 0; f < cpu_frames.size(); ++f)
    for (const auto& [name, node] : cpu_frames[f].at("nodes").items()) {
      const double ms = node.value("cpu_ms", 0.0);
      const std::string type = node.value("type", "");
      if (name == kBaselineEncoder) {
        baseline += ms;
        continue;
      }
      if (name == kBaselineMux) continue;  // not part of the pipeline measured
      if (type == "mpeg_encode" || type == "ffmpeg_encode") encoder += ms;
      if (f >= 1) work += ms;
    }
  run.pictures = static_cast<int>(cpu_frames.size());
  const double pictures = static_cast<double>(cpu_frames.size());
  if (cpu_frames.size() > 1) run.cpu_ms = work / (pictures - 1);
  if (run.pictures > 0) {
    run.encoder_cpu_ms = encoder / pictures;
    run.baseline_cpu_ms = baseline / pictures;
  }
  run.ok = true;
  return run;
}

// Timing (all cores) and the video; then, on one thread, the CPU time per frame.
Run measure(const fs::path& pipeline, const fs::path& cpu_pipeline, const fs::path& out, const std::string& options) {
  Run run;
  run.out = out;
  run.load = load_average();
  if (!run_r2m(pipeline, out, options)) return run;
  run.wall_ms = wall_ms_per_frame(out / "trace.json");
  const nlohmann::json stats = read_json(out / "stats.json");
  double bits = 0;
  const auto& frames = stats.at("frames");
  for (std::size_t f = 1; f < frames.size(); ++f) bits += frames[f].value("bits", 0.0);
  if (frames.size() > 1) run.kbps = bits / static_cast<double>(frames.size() - 1) * stats.value("fps", 30.0) / 1000.0;
  run.cpu = cpu_run(cpu_pipeline, out.string() + "-cpu", options);
  run.ok = run.cpu.ok;
  return run;
}

std::optional<std::string> file_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

// Luma PSNR of the run's decoded video against the uncoded ground truth frames (studio-range
// luma of the saved PNGs, as the tonemap node hands the encoder its Y'), the squared errors
// pooled over frames 1.. as app/compare/measurement.cpp pools them for "coded vs truth".
double coded_vs_truth_psnr(const fs::path& video, const fs::path& truth) {
  const r2m::sink::DecodedVideo decoded = r2m::sink::decode_video(video.string());
  double squared = 0;
  std::size_t samples = 0;
  for (std::size_t f = 1; f < decoded.frames.size(); ++f) {
    const auto frame = r2m::app::read_png(r2m::app::dump_file(truth / "frames", static_cast<int>(f), ".png"));
    if (!frame) return std::nan("");
    const std::vector<float> truth_luma = r2m::app::studio_luma(*frame);
    const std::vector<std::uint8_t>& y = decoded.frames[f].y;
    if (truth_luma.size() != y.size()) return std::nan("");
    for (std::size_t i = 0; i < y.size(); ++i) {
      const double d = static_cast<double>(y[i]) - truth_luma[i];
      squared += d * d;
    }
    samples += y.size();
  }
  return samples ? r2m::app::psnr_from_mse(squared / static_cast<double>(samples)) : std::nan("");
}

fs::path video_of(const fs::path& out) {
  for (const auto& entry : fs::directory_iterator(out))
    if (entry.path().extension() == ".mpg" || entry.path().extension() == ".m2v") return entry.path();
  return out / "video.mpg";
}

// <scene>.yaml coding its displayed frames a second time with <scene>-decoupled.yaml's encoder.
std::optional<fs::path> with_baseline_encoder(const std::string& scene, int qscale, const fs::path& folder) {
  YAML::Node pipeline = load_pipeline(scene);
  const YAML::Node decoupled = load_pipeline(scene + "-decoupled");
  std::string display, baseline;
  for (const auto& node : pipeline["nodes"])
    if (node.second["type"].as<std::string>() == "tonemap") display = node.first.as<std::string>();
  for (const auto& node : decoupled["nodes"])
    if (node.second["type"].as<std::string>() == "ffmpeg_encode") baseline = node.first.as<std::string>();
  if (display.empty() || baseline.empty()) return std::nullopt;
  YAML::Node encoder = YAML::Clone(decoupled["nodes"][baseline]);
  encoder["qscale"] = qscale;
  pipeline["pipeline"] = scene + "-with-baseline-encoder";
  pipeline["nodes"][kBaselineEncoder] = encoder;
  pipeline["nodes"][kBaselineMux] = YAML::Load("{type: mux, path: baseline.mpg}");
  pipeline["edges"].push_back(display + " -> " + kBaselineEncoder);
  pipeline["edges"].push_back(std::string(kBaselineEncoder) + " -> " + kBaselineMux);
  const fs::path path = folder / (scene + "-with-baseline-encoder.yaml");
  std::ofstream(path) << pipeline;
  return path;
}

std::vector<std::string> split(const std::string& text) {
  std::vector<std::string> items;
  std::stringstream in(text);
  for (std::string item; std::getline(in, item, ',');)
    if (!item.empty()) items.push_back(item);
  return items;
}

std::string decibels(double value) {
  if (std::isnan(value)) return "-";
  char text[32];
  std::snprintf(text, sizeof text, "%.2f dB", value);
  return text;
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> arguments = {{"size", "512"},
                                                  {"frames", "4"},
                                                  {"qscale", "16"},
                                                  {"scenes", "cornell-box,walker,sponza,sibenik,conference"},
                                                  {"truth_cache", ""},
                                                  {"before", ""},
                                                  {"encoders_only", "0"}};
  for (int a = 1; a < argc; ++a) {
    const std::string argument = argv[a];
    const std::size_t equals = argument.find('=');
    if (equals == std::string::npos || !arguments.contains(argument.substr(0, equals))) {
      std::fprintf(stderr,
                   "coupled_decoupled_bench: unknown argument '%s' (size=, frames=, qscale=, scenes=, "
                   "truth_cache=, before=, encoders_only=)\n",
                   argument.c_str());
      return 2;
    }
    arguments[argument.substr(0, equals)] = argument.substr(equals + 1);
  }
  const int size = std::atoi(arguments["size"].c_str());
  const int frames = std::atoi(arguments["frames"].c_str());
  const int qscale = std::atoi(arguments["qscale"].c_str());
  const std::vector<std::string> wanted = split(arguments["scenes"]);
  const std::string before = arguments["before"];
  const bool encoders_only = arguments["encoders_only"] != "0";
  const fs::path folder = fs::temp_directory_path() / ("r2m-decoupled-bench-" + std::to_string(std::random_device{}()));
  const fs::path truth_cache = arguments["truth_cache"].empty() ? folder / "truth" : fs::path(arguments["truth_cache"]);
  if (frames < 2) {
    std::fprintf(stderr, "coupled_decoupled_bench: at least 2 frames (frame 0 is not measured)\n");
    return 2;
  }
  if (!before.empty() && !fs::exists(before)) {
    std::fprintf(stderr, "coupled_decoupled_bench: before=%s does not exist\n", before.c_str());
    return 2;
  }
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // progress shows while the runs go
  fs::create_directories(folder);
  fs::create_directories(truth_cache);
  const char* assets = std::getenv("R2M_ASSETS");
  if ((assets == nullptr || *assets == '\0') && fs::exists(source_dir().parent_path() / "shared" / "scenes"))
    setenv("R2M_ASSETS", (source_dir().parent_path() / "shared" / "scenes").c_str(), 1);

  std::printf("coupled_decoupled_bench: %dx%d, qscale %d, %d frames per run (pipeline figures over frames 1..%d)\n",
              size, size, qscale, frames, frames - 1);
  std::printf("machine: %s, %u hardware threads; load average %.2f at the start\n", cpu_model().c_str(),
              std::thread::hardware_concurrency(), load_average());
  std::printf("after: %s\nbefore: %s\n", R2M_BINARY, before.empty() ? "(none given)" : before.c_str());
  if (!encoders_only) {
    std::printf("wall: all cores; CPU: one thread, the nodes' thread CPU time; PSNR: decoded luma against the "
                "uncoded ground truth\n\n");
    std::printf("%-12s %-10s %6s %10s %8s %10s %10s %12s\n", "scene", "pipeline", "load", "wall ms/f", "frames/s",
                "CPU ms/f", "kbit/s", "PSNR vs GT");
  }

  const std::string common = "--frames " + std::to_string(frames) + " --resolution " + std::to_string(size) + "x" +
                             std::to_string(size) + " --set encode.qscale=" + std::to_string(qscale);
  for (const std::string& scene : wanted) {
    // The Cornell box and the walker are self-contained; the other scenes' models are assets.
    if (scene != "cornell-box" && scene != "walker" && !asset_present(scene)) {
      std::printf("%-12s skipped: not in R2M_ASSETS\n", scene.c_str());
      continue;
    }
    const fs::path pipelines = source_dir() / "pipelines";
    const std::optional<fs::path> coupled_cpu = with_baseline_encoder(scene, qscale, folder);
    const fs::path coupled_pipeline = pipelines / (scene + ".yaml");
    CpuRun after;  // the coupled pipeline on one thread, with the second encoder when it has one
    if (!encoders_only) {
      // The ground truth does not depend on the encoder: kept for later runs when a cache folder is named.
      const fs::path truth = truth_cache / (scene + "-" + std::to_string(size) + "-" + std::to_string(frames));
      if (!fs::exists(truth / "stats.json") &&
          !run_r2m(pipelines / (scene + "-groundtruth.yaml"), truth, common + " --save-frames"))
        continue;
      const fs::path decoupled_pipeline = pipelines / (scene + "-decoupled.yaml");
      const Run coupled =
          measure(coupled_pipeline, coupled_cpu.value_or(coupled_pipeline), folder / (scene + "-coupled"), common);
      const Run decoupled = measure(decoupled_pipeline, decoupled_pipeline, folder / (scene + "-decoupled"), common);
      after = coupled.cpu;
      double psnr[2] = {std::nan(""), std::nan("")};
      int index = 0;
      for (const auto& [name, run] : {std::pair<const char*, const Run&>{"coupled", coupled}, {"decoupled", decoupled}}) {
        if (!run.ok) {
          ++index;
          continue;
        }
        psnr[index] = coded_vs_truth_psnr(video_of(run.out), truth);
        std::printf("%-12s %-10s %6.2f %10.1f %8.2f %10.1f %10.0f %12s\n", scene.c_str(), name, run.load, run.wall_ms,
                    1000.0 / run.wall_ms, run.cpu.cpu_ms, run.kbps, decibels(psnr[index]).c_str());
        ++index;
      }
      if (coupled.ok && decoupled.ok) {
        std::printf("%-12s coupled over decoupled: wall %.2fx, CPU %.2fx faster; PSNR vs GT %+.2f dB; bitrate %+.1f %%\n",
                    scene.c_str(), decoupled.wall_ms / coupled.wall_ms, decoupled.cpu.cpu_ms / coupled.cpu.cpu_ms,
                    psnr[0] - psnr[1], 100.0 * (coupled.kbps / decoupled.kbps - 1.0));
      }
    } else {
      after = cpu_run(coupled_cpu.value_or(coupled_pipeline), folder / (scene + "-coupled-cpu"), common);
    }
    if (!after.ok || !coupled_cpu) continue;

    // The encoders on the coupled pipeline's frames, in the one-thread runs: this build's, then
    // the one before's right after it, so that both see about the same load.
    std::printf("%-12s encoders on the coupled pipeline's pictures, one thread, CPU ms per picture (%d pictures):\n",
                scene.c_str(), after.pictures);
    auto print_encoders = [&scene](const char* build, const CpuRun& run) {
      std::printf("%-12s   %-6s load %5.2f: mpeg_encode %7.2f ms, ffmpeg_encode %6.2f ms, mpeg_encode / ffmpeg_encode "
                  "%.2f\n",
                  scene.c_str(), build, run.load, run.encoder_cpu_ms, run.baseline_cpu_ms,
                  run.encoder_cpu_ms / run.baseline_cpu_ms);
    };
    print_encoders("after", after);
    if (before.empty()) continue;
    const CpuRun earlier = cpu_run(*coupled_cpu, folder / (scene + "-before-cpu"), common, before);
    if (!earlier.ok) continue;
    print_encoders("before", earlier);
    std::printf("%-12s   mpeg_encode after / before: %.2f (%.2f ms less per picture)\n", scene.c_str(),
                after.encoder_cpu_ms / earlier.encoder_cpu_ms, earlier.encoder_cpu_ms - after.encoder_cpu_ms);
    // The exact motion must reach the encoder with the same bits, so the coded video must not change.
    const std::optional<std::string> after_video = file_bytes(after.out / "video.mpg");
    const std::optional<std::string> before_video = file_bytes(earlier.out / "video.mpg");
    std::printf("%-12s   mpeg_encode video after vs before: %s (%zu bytes)\n", scene.c_str(),
                !after_video || !before_video ? "missing"
                : *after_video == *before_video ? "byte-identical"
                                                : "DIFFERENT",
                after_video ? after_video->size() : 0);
  }
  std::printf("\nload average %.2f at the end\n", load_average());
  std::error_code ignored;
  fs::remove_all(folder, ignored);
  return 0;
}
