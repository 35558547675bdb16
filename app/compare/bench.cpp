#include "app/compare/bench.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <map>
#include <cmath>
#include <fstream>
#include <stdexcept>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "app/compare/compare.h"
#include "app/compare/measurement.h"
#include "app/compare/pipeline_run.h"
#include "graph/diagnostics.h"

extern char** environ;

namespace r2m::app {
namespace {

// The paper's Table 1 (Athlon 64 2.4 GHz, GeForce 6800; times in seconds per frame).
struct PaperRow {
  const char* scene;
  int qscale;  // 0: the 2 % reference
  double relative_threshold, tree_changes, cut_fraction;
  double t_light, t_gpu, t_eye, t_lightcut, t_frame, speedup;
};
constexpr PaperRow paper_table[] = {
    {"cornell-box", 2, 0.079, 0.011, 0.080, 2.5, 0.8, 0.1, 3.0, 6.6, 1.5},
    {"cornell-box", 48, 0.144, 0.011, 0.027, 2.5, 0.8, 0.1, 1.6, 5.2, 3.1},
    {"cornell-box", 0, 0.020, 0.011, 0.109, 2.5, 0.8, 0.1, 4.0, 7.5, 1.0},
    {"sponza", 2, 0.057, 0.024, 0.051, 14.2, 1.1, 0.5, 19.0, 35.0, 1.9},
    {"sponza", 48, 0.129, 0.024, 0.009, 14.2, 1.1, 0.5, 9.1, 25.1, 5.2},
    {"sponza", 0, 0.020, 0.024, 0.068, 14.2, 1.1, 0.5, 34.5, 50.4, 1.0},
    {"sibenik", 2, 0.070, 0.0, 0.055, 40.0, 0.0, 0.7, 6.5, 7.4, 1.7},
    {"sibenik", 48, 0.154, 0.0, 0.016, 40.0, 0.0, 0.7, 4.4, 5.3, 3.3},
    {"sibenik", 0, 0.020, 0.0, 0.074, 40.0, 0.0, 0.7, 12.4, 13.2, 1.0},
};

// Fig. 8 (Conference, five qscales increasing left to right; Fig. 4 fixes the fourth at 16):
// mean relative threshold and mean cut size; the 2 % reference's mean cut is 281.
constexpr double paper_fig8_threshold[] = {0.09, 0.13, 0.18, 0.26, 0.39};
constexpr int paper_fig8_cut[] = {201, 197, 168, 152, 137};
constexpr int paper_reference_cut = 281;

std::string first_line(const std::string& text) { return text.substr(0, text.find('\n')); }

std::string fmt_percent(double fraction, int decimals = 1) {
  return std::isfinite(fraction) ? fmt::format("{:.{}f}%", 100 * fraction, decimals) : "-";
}
std::string fmt_number(double value, int decimals) {
  return std::isfinite(value) ? fmt::format("{:.{}f}", value, decimals) : "-";
}

// Mean time per frame from frame `skip` on, a cached frame counting as 0 ms (it cost nothing):
// a static scene's lighting then shows as 0 per frame, its one-off cost in first_frame_ms.
double steady_ms(const NodeTiming* node, std::size_t skip) {
  if (!node) return not_measured;
  std::vector<double> per_frame = node->frame_ms;
  for (double& ms : per_frame)
    if (!std::isfinite(ms)) ms = 0;
  return per_frame.size() > skip ? mean_from(per_frame, skip) : node->mean_ms;
}

double first_frame_ms(const RunMeasurement& run, std::initializer_list<const char*> types) {
  double sum = 0;
  for (const char* type : types)
    if (const NodeTiming* node = run.node_of_type(type); node && !node->frame_ms.empty() &&
                                                         std::isfinite(node->frame_ms.front()))
      sum += node->frame_ms.front();
  return sum;
}

// Sum over the nodes present (a stage may be one or several nodes).
double sum_ms(const std::vector<const NodeTiming*>& nodes, std::size_t skip) {
  double sum = 0;
  bool any = false;
  for (const NodeTiming* node : nodes) {
    const double ms = steady_ms(node, skip);
    if (std::isfinite(ms)) sum += ms, any = true;
  }
  return any ? sum : not_measured;
}
double stage_ms(const RunMeasurement& run, std::initializer_list<const char*> types, std::size_t skip) {
  std::vector<const NodeTiming*> nodes;
  for (const char* type : types) nodes.push_back(run.node_of_type(type));
  return sum_ms(nodes, skip);
}
// The paper's T_LC: the lightcut shaders' time.
double lightcut_ms(const RunMeasurement& run, std::size_t skip) {
  return sum_ms(run.nodes_with_role(graph::Role::lightcut_shader), skip);
}

double counter_mean(const RunMeasurement& run, const std::string& type, const std::string& counter) {
  const NodeTiming* node = run.node_of_type(type);
  if (!node) return not_measured;
  auto it = node->counter_mean.find(counter);
  return it == node->counter_mean.end() ? not_measured : it->second;
}

// Tree swaps per frame over all frames (a cached tree update swapped nothing).
double swaps_per_frame(const RunMeasurement& run) {
  const NodeTiming* node = run.node_of_type("light_tree_update");
  if (!node || run.frames == 0) return not_measured;
  auto it = node->counter_sum.find("swaps");
  return it == node->counter_sum.end() ? 0.0 : it->second / run.frames;
}

struct StudyScale {
  std::string resolution;
  int frames;
  std::size_t skip;  // frames left out of steady-state means (no threshold map reaches frame 0)
  std::vector<std::string> sets;  // --quick: fewer photons, which dominate small frames
};

// --quick keeps the VPL counts (cut sizes are fractions of them) but traces fewer photons:
// at 96x96 photon tracing would otherwise take most of the CI budget.
constexpr int quick_photons = 50000;

StudyScale scale_of(const BenchOptions& options, const char* full_resolution, int full_frames, int quick_frames) {
  StudyScale scale;
  scale.resolution = !options.resolution.empty() ? options.resolution : options.quick ? "96x96" : full_resolution;
  scale.frames = options.frames.value_or(options.quick ? quick_frames : full_frames);
  scale.skip = scale.frames > 1 ? 1 : 0;
  if (options.quick) scale.sets.push_back(fmt::format("photons.photons={}", quick_photons));
  return scale;
}

void print_table_row(const std::string& who, int qscale, double threshold, double swaps, double cut, double t_light,
                     double t_direct, double t_eye, double t_lightcut, double t_frame, double speedup,
                     const char* time_unit) {
  fmt::print("  {:<7} {:>6} {:>8} {:>7} {:>8} {:>9} {:>9} {:>8} {:>9} {:>9} {:>8}   ({})\n", who,
             qscale ? std::to_string(qscale) : std::string("2%"), fmt_percent(threshold), fmt_percent(swaps),
             fmt_percent(cut), fmt_number(t_light, 2), fmt_number(t_direct, 2), fmt_number(t_eye, 2),
             fmt_number(t_lightcut, 2), fmt_number(t_frame, 2),
             std::isfinite(speedup) ? fmt::format("x{:.1f}", speedup) : "-", time_unit);
}

bool paper_table_scene(const BenchOptions& options, const std::string& scene, const char* title) {
  const std::filesystem::path ours_file = options.pipelines / (scene + ".yaml");
  const std::filesystem::path reference_file = options.pipelines / (scene + "-reference.yaml");
  const StudyScale scale = scale_of(options, "512x512", 12, 2);
  const std::filesystem::path directory = options.out / "paper" / scene;
  fmt::print("\n{} ({}, {}, {} frames{}; steady means over frames {}..{})\n", title, ours_file.string(),
             scale.resolution, scale.frames, options.quick ? fmt::format(", {} photons", quick_photons) : "",
             scale.skip, scale.frames - 1);
  auto run = [&](const std::filesystem::path& file, std::optional<int> qscale, std::vector<std::string> sets,
                 const std::string& name) {
    sets.insert(sets.end(), scale.sets.begin(), scale.sets.end());
    return run_and_read(file, qscale, sets, scale.frames, scale.resolution, options.threads, directory / name, true);
  };
  RunMeasurement reference, ours[2], per_pixel[2];
  const int qscales[2] = {2, 48};
  try {
    reference = run(reference_file, std::nullopt, {}, "reference");
  } catch (const graph::PipelineError& error) {
    // Only an invalid pipeline (a scene whose assets are absent) skips; a failed run fails.
    fmt::print("  skipped: {}\n", first_line(error.what()));
    return false;
  }
  for (int i = 0; i < 2; ++i) {
    ours[i] = run(ours_file, qscales[i], {}, fmt::format("q{}", qscales[i]));
    per_pixel[i] = run(ours_file, qscales[i], {"indirect.strategy=per_pixel"}, fmt::format("q{}-per-pixel", qscales[i]));
  }
  const double anchors = counter_mean(reference, "photon_trace", "anchors");
  fmt::print("  {} VPLs (photon_trace anchors); ours: {}; LC speed-up: {} with strategy per_pixel against {}\n",
             fmt_number(anchors, 0), ours_file.filename().string(), ours_file.filename().string(),
             reference_file.filename().string());
  fmt::print("  {:<7} {:>6} {:>8} {:>7} {:>8} {:>9} {:>9} {:>8} {:>9} {:>9} {:>8}\n", "", "qscale", "dY/Y",
             "swaps", "cut/VPL", "T_light", "T_direct", "T_eye", "T_LC", "frame", "LC-only");
  const double reference_lightcut = lightcut_ms(reference, scale.skip);
  auto our_row = [&](const RunMeasurement& r, int qscale, double speedup) {
    const double cut = mean_from(r.frame_cut_size, scale.skip);
    const bool threshold_map = !r.nodes_with_role(graph::Role::threshold_map).empty();
    const double threshold = threshold_map ? mean_from(r.frame_relative_threshold, 0) : r.mean_relative_threshold;
    print_table_row("ours", qscale, threshold, swaps_per_frame(r) / std::max(1.0, anchors - 1), cut / anchors,
                    stage_ms(r, {"photon_trace", "light_tree_update"}, scale.skip),
                    stage_ms(r, {"direct_light"}, scale.skip), stage_ms(r, {"eye_rays"}, scale.skip),
                    lightcut_ms(r, scale.skip),
                    r.frame_ms, speedup, "ms");
  };
  for (int i = 0; i < 2; ++i) {
    our_row(ours[i], qscales[i], reference_lightcut / lightcut_ms(per_pixel[i], scale.skip));
    for (const PaperRow& p : paper_table)
      if (p.scene == scene && p.qscale == qscales[i])
        print_table_row("paper", p.qscale, p.relative_threshold, p.tree_changes, p.cut_fraction, p.t_light, p.t_gpu,
                        p.t_eye, p.t_lightcut, p.t_frame, p.speedup, "s");
  }
  our_row(reference, 0, 1.0);
  for (const PaperRow& p : paper_table)
    if (p.scene == scene && p.qscale == 0)
      print_table_row("paper", 0, p.relative_threshold, p.tree_changes, p.cut_fraction, p.t_light, p.t_gpu, p.t_eye,
                      p.t_lightcut, p.t_frame, p.speedup, "s");
  for (int i = 0; i < 2; ++i)
    fmt::print("  per-pixel lightcuts at qscale {}: cut {} of the VPLs, {} ms against the reference's {} ms\n",
               qscales[i], fmt_percent(mean_from(per_pixel[i].frame_cut_size, scale.skip) / anchors),
               fmt_number(lightcut_ms(per_pixel[i], scale.skip), 2),
               fmt_number(reference_lightcut, 2));
  fmt::print("  threshold computation (dct_threshold + reproject): {} ms per frame (paper: 0.2 s)\n",
             fmt_number(stage_ms(ours[0], {"dct_threshold", "reproject"}, scale.skip), 2));
  fmt::print("  frame 0 (scene load, photons, tree build): T_light {} ms, accel {} ms\n",
             fmt_number(first_frame_ms(reference, {"photon_trace", "light_tree_update"}), 1),
             fmt_number(first_frame_ms(reference, {"accel_update"}), 1));
  return true;
}

bool paper_conference_study(const BenchOptions& options) {
  const std::string scene = "conference";
  const std::filesystem::path ours_file = options.pipelines / (scene + ".yaml");
  const std::filesystem::path reference_file = options.pipelines / (scene + "-reference.yaml");
  const StudyScale scale = scale_of(options, "512x512", 3, 2);
  const std::vector<int> qscales = options.quick ? std::vector<int>{2, 32} : std::vector<int>{2, 4, 8, 16, 32, 48};
  // --quick: building the light tree over 150,000 VPLs takes ~12 s a frame here, so the CI
  // variant uses a tenth of them.
  const int anchors = options.quick ? 15000 : 150000;
  std::vector<std::string> sets = scale.sets;
  sets.push_back(fmt::format("photons.anchors={}", anchors));
  const std::filesystem::path directory = options.out / "paper" / scene;
  fmt::print("\nCONFERENCE, paper Fig. 6a / 7a ({}, per-pixel lightcuts, {} VPLs{}, {}, {} frames; measured on "
             "frames {}..{} against the 2 % reference)\n",
             ours_file.string(), anchors, options.quick ? fmt::format(", {} photons", quick_photons) : "",
             scale.resolution, scale.frames, scale.skip, scale.frames - 1);
  std::vector<std::string> our_sets = sets;
  our_sets.push_back("indirect.strategy=per_pixel");
  fmt::print("  {:>6} {:>8} {:>8} {:>9} {:>10} {:>10} {:>10} {:>10} {:>9}  {}\n", "qscale", "dY/Y", "cut",
             "rel. cut", "RMSE ren", "RMSE cod", "RMSE c/c", "RMSE ref", "outliers", "paper (Fig. 8)");
  for (std::size_t i = 0; i < qscales.size(); ++i) {
    const int q = qscales[i];
    RunMeasurement reference, ours;
    try {
      reference = run_and_read(reference_file, q, sets, scale.frames, scale.resolution, options.threads,
                               directory / fmt::format("reference-q{}", q), true);
    } catch (const graph::PipelineError& error) {
      fmt::print("  skipped: {}\n", first_line(error.what()));
      return false;
    }
    ours = run_and_read(ours_file, q, our_sets, scale.frames, scale.resolution, options.threads,
                        directory / fmt::format("q{}", q), true);
    measure_against(reference, reference, static_cast<int>(scale.skip));
    measure_against(ours, reference, static_cast<int>(scale.skip));
    const double reference_cut = mean_from(reference.frame_cut_size, scale.skip);
    const double cut = mean_from(ours.frame_cut_size, scale.skip);
    std::string paper;
    if (q == 16)
      paper = fmt::format("dY/Y {}, cut {} of {} (rel. {:.2f})", fmt_percent(paper_fig8_threshold[3], 0),
                          paper_fig8_cut[3], paper_reference_cut, double(paper_fig8_cut[3]) / paper_reference_cut);
    fmt::print("  {:>6} {:>8} {:>8} {:>9} {:>10} {:>10} {:>10} {:>10} {:>9}  {}\n", q,
               fmt_percent(mean_from(ours.frame_relative_threshold, 0)), fmt_number(cut, 1),
               fmt_number(cut / reference_cut, 2), fmt_number(ours.render_rmse, 3), fmt_number(ours.coded_vs_truth_rmse, 3),
               fmt_number(ours.coded_rmse, 3), fmt_number(reference.coded_vs_truth_rmse, 3),
               fmt_percent(ours.outlier_fraction, 2), paper);
    if (i + 1 == qscales.size() || q == 32) {
      fmt::print("  Fig. 7a at qscale {}: actual error / threshold, % of pixels (paper: most pixels below 1, a few "
                 "outliers with small thresholds)\n",
                 q);
      double total = 0;
      for (double c : ours.ratio_histogram) total += c;
      for (int b = 0; b < ratio_bins && total > 0; b += 2) {
        const double share = 100.0 * (ours.ratio_histogram[b] + (b + 1 < ratio_bins ? ours.ratio_histogram[b + 1] : 0)) / total;
        fmt::print("    {:>4.1f}{:<5} {:>6.2f}% {}\n", b * ratio_bin_width, b + 2 >= ratio_bins ? "+" : fmt::format("-{:.1f}", (b + 2) * ratio_bin_width),
                   share, std::string(static_cast<std::size_t>(std::lround(share / 2)), b * ratio_bin_width >= 1.0 ? '!' : '#'));
      }
      if (q == 32) break;  // the paper's histogram qscale; later qscales only add rows above
    }
  }
  fmt::print("  RMSE in luma codes: ren = rendered vs reference; cod = coded vs uncoded reference (Fig. 6a green); "
             "c/c = coded vs coded reference (blue); ref = coded reference vs uncoded reference (red).\n");
  fmt::print("  paper Fig. 8 over five increasing qscales (the 4th is 16): dY/Y 9% 13% 18% 26% 39%, cut 201 197 168 "
             "152 137 of the reference's {}\n",
             paper_reference_cut);
  return true;
}

// Beside the lightcuts' errors against brute force, the renderer's true error: the runs
// paper_table_scene left in its directory measured against <scene>-pathtraced.yaml at the same
// size and frames. 256 paths per pixel (64 with --quick), not compare's reference_samples_for:
// at 512x512 those ~2,000 paths, over 12 frames of three scenes, would take the study hours; the
// reference's own noise is printed beside, so what of the error is its own can be read off.
void paper_true_error(const BenchOptions& options, const std::string& scene) {
  const std::optional<std::filesystem::path> file = default_reference(options.pipelines / (scene + ".yaml"));
  if (!file) return;
  const StudyScale scale = scale_of(options, "512x512", 12, 2);  // as paper_table_scene's
  const int samples = options.quick ? 64 : 256;
  const std::filesystem::path directory = options.out / "paper" / scene;
  RunMeasurement reference;
  try {
    reference = run_and_read(*file, std::nullopt,
                             {fmt::format("{}.samples={}", find_instance_with_role(*file, graph::Role::path_traced_reference), samples)},
                             scale.frames, scale.resolution, options.threads, directory / "pathtraced", true);
  } catch (const graph::PipelineError& error) {
    fmt::print("  true error: skipped: {}\n", first_line(error.what()));
    return;
  }
  fmt::print("  true error against {} ({} paths per pixel per frame), |Y - Y_ref| / Y_ref after a {} px blur:\n",
             file->filename().string(), samples, reference_blur_sigma);
  for (const char* name : {"q2", "q48", "reference"}) {
    RunMeasurement run = read_run(directory / name, {});
    measure_against_reference(run, reference, static_cast<int>(scale.skip));
    fmt::print("    {:<10} p50 {:>7}  p99 {:>7}  max {:>8}  mean {:>7}   (reference noise p50 {}, p99 {})\n", name,
               fmt_percent(run.true_error_p50, 2), fmt_percent(run.true_error_p99, 1),
               fmt_percent(run.true_error_max, 1), fmt_percent(run.true_error_mean, 2),
               fmt_percent(run.reference_noise_p50, 2), fmt_percent(run.reference_noise_p99, 2));
  }
}

bool paper_scene(const BenchOptions& options, const std::string& scene, const char* title) {
  if (!paper_table_scene(options, scene, title)) return false;
  paper_true_error(options, scene);
  return true;
}

int bench_paper(const BenchOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  fmt::print("r2m bench paper{}: paper Table 1 and Fig. 6a/7a on this machine ({} hardware threads)\n",
             options.quick ? " --quick" : "", std::thread::hardware_concurrency());
  fmt::print("ours: times in ms per frame on this machine; paper: seconds per frame on an Athlon 64 2.4 GHz + "
             "GeForce 6800 (T_direct is its T_gpu)\n");
  int done = 0;
  done += paper_scene(options, "cornell-box", "CORNELL BOX");
  done += paper_scene(options, "sponza", "SPONZA");
  done += paper_scene(options, "sibenik", "SIBENIK");
  done += paper_conference_study(options);
  // Not in the paper: a deforming character, where the exact motion the coupling rests on must
  // hold per vertex (the paper's scenes move rigid objects only).
  done += paper_table_scene(options, "walker", "WALKER (a skinned, walking figure; not in the paper)");
  // Not in the paper either: eye paths through a mirror and glass, whose pixels show surfaces
  // other than the one the eye ray meets first.
  done += paper_table_scene(options, "cornell-glass", "CORNELL GLASS (a mirror sphere and a glass ball; not in the paper)");
  fmt::print("\n{} of 6 studies ran in {:.0f} s (others skipped: assets absent?)\n", done,
             std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  return done > 0 ? 0 : exit_failed;
}


struct ScalingConfig {
  std::string factor;
  int anchors;
  int size;  // square resolution
  int frames_in_flight;
  int threads;
  std::string value() const {
    if (factor == "VPLs") return std::to_string(anchors);
    if (factor == "resolution") return fmt::format("{}x{}", size, size);
    if (factor == "in flight") return std::to_string(frames_in_flight);
    return std::to_string(threads);
  }
};

struct ScalingResult {
  ChildRun child;
  double work_ms = 0, critical_ms = 0, parallelism = 0;
  int frames = 0;
};

int bench_scaling(const BenchOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const std::filesystem::path pipeline = options.pipelines / "cornell-box.yaml";
  const int hardware = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int frames = options.frames.value_or(options.quick ? 3 : 6);
  const ScalingConfig base{"", 2000, options.quick ? 64 : 512, 2, std::min(2, hardware)};
  std::vector<ScalingConfig> configs;
  auto sweep = [&](const std::string& factor, std::vector<int> values, int ScalingConfig::*field) {
    for (int v : values) {
      ScalingConfig c = base;
      c.factor = factor;
      c.*field = v;
      configs.push_back(c);
    }
  };
  sweep("VPLs", options.quick ? std::vector<int>{2000, 8000} : std::vector<int>{2000, 10000, 50000, 150000},
        &ScalingConfig::anchors);
  sweep("resolution", options.quick ? std::vector<int>{64, 128} : std::vector<int>{256, 512, 768, 1024},
        &ScalingConfig::size);
  sweep("in flight", {1, 2, 3}, &ScalingConfig::frames_in_flight);
  std::vector<int> thread_counts;
  for (int t = 1; t <= std::min(2, hardware); ++t) thread_counts.push_back(t);
  sweep("threads", thread_counts, &ScalingConfig::threads);

  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe");
  fmt::print("r2m bench scaling{}: {} ({} frames per configuration, each a child process; base: {} VPLs, {}x{}, "
             "{} frames in flight, {} threads; {} hardware threads)\n",
             options.quick ? " --quick" : "", pipeline.string(), frames, base.anchors, base.size, base.size,
             base.frames_in_flight, base.threads, hardware);
  fmt::print("{:<11} {:>10} {:>8} {:>9} {:>9} {:>10} {:>10} {:>6} {:>9}\n", "factor", "value", "wall s", "ms/frame",
             "peak MiB", "work T ms", "crit C ms", "T/C", "T/(wall n)");
  std::map<std::string, ScalingResult> done;
  std::map<int, double> wall_by_threads;
  int failures = 0;
  for (const ScalingConfig& c : configs) {
    const std::string key = fmt::format("{}-{}-{}-{}", c.anchors, c.size, c.frames_in_flight, c.threads);
    const std::filesystem::path directory = options.out / "scaling" / key;
    if (!done.contains(key)) {
      std::filesystem::create_directories(directory);
      const std::vector<std::string> arguments = {
          self.string(), "run", pipeline.string(), "--frames", std::to_string(frames), "--resolution",
          fmt::format("{}x{}", c.size, c.size), "--set", fmt::format("photons.anchors={}", c.anchors),
          "--frames-in-flight", std::to_string(c.frames_in_flight), "--threads", std::to_string(c.threads), "--quiet",
          "--out", directory.string()};
      ScalingResult result;
      result.child = run_child(arguments, directory / "log.txt");
      if (result.child.exit_code == 0) {
        std::ifstream in(directory / "stats.json");
        const nlohmann::json stats = nlohmann::json::parse(in);
        result.work_ms = stats["critical_path"].value("work_ms", 0.0);
        result.critical_ms = stats["critical_path"].value("length_ms", 0.0);
        result.parallelism = stats["critical_path"].value("parallelism", 0.0);
        result.frames = stats.value("frame_count", frames);
      }
      done[key] = result;
    }
    const ScalingResult& r = done[key];
    if (r.child.exit_code != 0) {
      ++failures;
      fmt::print("{:<11} {:>10}  failed (exit {}); see {}\n", c.factor, c.value(), r.child.exit_code,
                 (directory / "log.txt").string());
      continue;
    }
    if (c.factor == "threads") wall_by_threads[c.threads] = r.child.wall_seconds;
    const int threads = c.threads > 0 ? c.threads : hardware;
    fmt::print("{:<11} {:>10} {:>8.2f} {:>9.1f} {:>9.1f} {:>10.1f} {:>10.1f} {:>6.2f} {:>9.2f}\n", c.factor, c.value(),
               r.child.wall_seconds, 1000 * r.child.wall_seconds / std::max(1, frames), r.child.peak_rss_mib,
               r.work_ms, r.critical_ms, r.parallelism, r.work_ms / (1000 * r.child.wall_seconds * threads));
  }
  if (wall_by_threads.contains(1))
    for (const auto& [threads, wall] : wall_by_threads)
      if (threads > 1)
        fmt::print("parallel efficiency at {} threads: speed-up {:.2f} over 1 thread, efficiency {:.0f}%\n", threads,
                   wall_by_threads[1] / wall, 100 * wall_by_threads[1] / wall / threads);
  fmt::print("T: summed node time; C: critical path (stats.json critical_path); T/C bounds the speed-up any thread "
             "count can reach; T/(wall n): how busy the n workers were. Peak RSS from wait4 of each child.\n");
  fmt::print("{} configurations in {:.0f} s\n", done.size(),
             std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  return failures ? exit_failed : 0;
}

}  // namespace

ChildRun run_child(const std::vector<std::string>& arguments, const std::filesystem::path& log) {
  std::vector<char*> argv;
  for (const std::string& a : arguments) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  ChildRun result;
  const auto start = std::chrono::steady_clock::now();
  pid_t pid = 0;
  const int error = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (error != 0) throw std::runtime_error(fmt::format("cannot start {}: {}", arguments[0], std::strerror(error)));
  int status = 0;
  rusage usage{};
  while (wait4(pid, &status, 0, &usage) < 0)
    if (errno != EINTR) throw std::runtime_error(fmt::format("wait4: {}", std::strerror(errno)));
  result.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  result.peak_rss_mib = usage.ru_maxrss / 1024.0;  // KiB on Linux
  return result;
}

int bench_command(const BenchOptions& options) {
  // Per-run loader notes and asset warnings (scene statistics, .mtl quirks) would bury the tables.
  spdlog::set_level(spdlog::level::err);
  if (options.study == "paper") return bench_paper(options);
  if (options.study == "scaling") return bench_scaling(options);
  throw std::runtime_error(fmt::format("bench takes paper or scaling, not '{}'", options.study));
}

}  // namespace r2m::app
