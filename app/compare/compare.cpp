#include "app/compare/compare.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <set>
#include <stdexcept>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include "app/compare/pipeline_run.h"
#include "app/compare/report.h"
#include "app/compare/scoped_override.h"

namespace r2m::app {
namespace {

std::string number(double value, int decimals) {
  if (!std::isfinite(value)) return "-";
  return fmt::format("{:.{}f}", value, decimals);
}

std::string percent(double fraction, int decimals) {
  if (!std::isfinite(fraction)) return "-";
  return fmt::format("{:.{}f}%", 100.0 * fraction, decimals);
}

struct Column {
  std::string header;
  std::string csv_header;
  std::string (*cell)(const RunMeasurement&);
};

const std::vector<Column>& columns() {
  static const std::vector<Column> list = {
      {"run", "pipeline", [](const RunMeasurement& r) { return r.pipeline; }},
      {"qscale", "qscale", [](const RunMeasurement& r) { return r.qscale ? std::to_string(r.qscale) : std::string("-"); }},
      {"frame ms", "frame_ms", [](const RunMeasurement& r) { return number(r.frame_ms, 1); }},
      {"light ms", "indirect_ms", [](const RunMeasurement& r) { return number(r.shading_ms, 1); }},
      {"kbit/s", "bitrate_kbps", [](const RunMeasurement& r) { return number(r.bitrate_kbps, 0); }},
      {"PSNR", "render_psnr_db", [](const RunMeasurement& r) { return number(r.render_psnr, 2); }},
      {"RMSE", "render_rmse", [](const RunMeasurement& r) { return number(r.render_rmse, 3); }},
      {"Y RMSE", "luminance_rmse_relative", [](const RunMeasurement& r) { return percent(r.luminance_rmse_relative, 2); }},
      {"coded PSNR", "coded_psnr_db", [](const RunMeasurement& r) { return number(r.coded_psnr, 2); }},
      {"coded RMSE", "coded_rmse", [](const RunMeasurement& r) { return number(r.coded_rmse, 3); }},
      {"vs truth", "coded_vs_truth_psnr_db", [](const RunMeasurement& r) { return number(r.coded_vs_truth_psnr, 2); }},
      {"cut", "mean_cut_size", [](const RunMeasurement& r) { return number(r.mean_cut_size, 1); }},
      {"rel thr", "mean_relative_threshold", [](const RunMeasurement& r) { return percent(r.mean_relative_threshold, 1); }},
      {"outliers", "outlier_fraction", [](const RunMeasurement& r) { return percent(r.outlier_fraction, 2); }},
      {"err/dY p50", "error_ratio_p50", [](const RunMeasurement& r) { return number(r.ratio_p50, 2); }},
      {"err/dY p99", "error_ratio_p99", [](const RunMeasurement& r) { return number(r.ratio_p99, 2); }},
      // Against the path-traced reference, blurred: the renderer's true error.
      {"true p50", "true_error_p50", [](const RunMeasurement& r) { return percent(r.true_error_p50, 2); }},
      {"true p99", "true_error_p99", [](const RunMeasurement& r) { return percent(r.true_error_p99, 1); }},
      {"true max", "true_error_max", [](const RunMeasurement& r) { return percent(r.true_error_max, 1); }},
      {"true mean", "true_error_mean", [](const RunMeasurement& r) { return percent(r.true_error_mean, 2); }},
      {"ref noise p99", "reference_noise_p99", [](const RunMeasurement& r) { return percent(r.reference_noise_p99, 2); }},
  };
  return list;
}

std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
  return quoted + "\"";
}

}  // namespace

namespace {

// <dir>/<prefix><suffix> for the longest prefix of the pipeline's stem at a dash:
// "sponza-quantization-dependent" tries "sponza-quantization", then "sponza".
std::optional<std::filesystem::path> beside(const std::filesystem::path& pipeline, const std::string& suffix) {
  for (std::string prefix = pipeline.stem().string();;) {
    const std::filesystem::path candidate = pipeline.parent_path() / (prefix + suffix);
    if (std::filesystem::exists(candidate)) return candidate;
    const auto dash = prefix.rfind('-');
    if (dash == std::string::npos) return std::nullopt;
    prefix.resize(dash);
  }
}

}  // namespace

std::filesystem::path default_groundtruth(const std::filesystem::path& pipeline) {
  if (auto found = beside(pipeline, "-groundtruth.yaml")) return *found;
  throw command_line_error(
      fmt::format("no <scene>-groundtruth.yaml beside {}; name one with --groundtruth", pipeline.string()));
}

std::optional<std::filesystem::path> default_reference(const std::filesystem::path& pipeline) {
  return beside(pipeline, "-pathtraced.yaml");
}

int reference_samples_for(long long pixels) {
  // The reference's own noise must stay well below the errors it measures: its 99th percentile
  // after the blur at most 2 % (a fifth of the 10 % the acceptance allows the error there).
  // Measured on the Cornell box's path-traced frame 0 (from the variance it dumps, blurred as
  // the error is), that percentile times sqrt(paths) is 0.69 at 64x64 (224 paths) and 0.84 at
  // 256x256 (4096 paths): the dark corners' noise, ten times the median's. It grows slowly with
  // the pixels (smaller pixels resolve more of the dark detail), by the power 0.071 those two
  // give. Hence (0.84 (N / 65536)^0.071 / 0.02)^2 paths per pixel, rounded up to whole 64s:
  // 1024 at 32x32, 1216 at 64x64, 1792 at 256x256, 2176 at 512x512 (the issue's own reference
  // had ~1,800 at 512x512). Scenes noisier than the Cornell box need more: compare states the
  // reference's measured noise beside the error.
  constexpr double per_path_p99 = 0.84, measured_pixels = 65536, growth = 0.071, aim = 0.02;
  const double noise = per_path_p99 * std::pow(static_cast<double>(std::max<long long>(pixels, 1)) / measured_pixels, growth);
  return 64 * static_cast<int>(std::ceil(std::pow(noise / aim, 2) / 64));
}

std::string encoder_instance(const std::filesystem::path& pipeline) {
  return find_instance_with_role(pipeline, graph::Role::encoder);
}

namespace {

LoadRequest run_load_request(const std::filesystem::path& pipeline, std::optional<int> qscale,
                             const std::vector<std::string>& extra_sets, std::optional<int> frames,
                             const std::string& resolution) {
  LoadRequest load;
  load.file = pipeline;
  load.sets = extra_sets;
  load.frames = frames;
  load.resolution = resolution;
  if (qscale) {
    const std::string encoder = encoder_instance(pipeline);
    if (encoder.empty())
      throw command_line_error(fmt::format("{}: --qscale needs an mpeg_encode or ffmpeg_encode node", pipeline.string()));
    load.sets.push_back(fmt::format("{}.qscale={}", encoder, *qscale));
  }
  return load;
}

}  // namespace

RunMeasurement run_and_read(const std::filesystem::path& pipeline, std::optional<int> qscale,
                            const std::vector<std::string>& extra_sets, std::optional<int> frames,
                            const std::string& resolution, int threads, const std::filesystem::path& directory,
                            bool quiet) {
  RunRequest request;
  request.load = run_load_request(pipeline, qscale, extra_sets, frames, resolution);
  request.out = directory;
  request.threads = threads;
  request.save_frames = true;
  request.dumps = {"aux", "maps"};
  request.quiet = true;
  std::error_code ec;
  std::filesystem::remove_all(directory, ec);  // stale dumps of a longer earlier run would be measured
  if (!quiet)
    fmt::print(stderr, "compare: {}{} ...\n", pipeline.filename().string(), qscale ? fmt::format(" qscale {}", *qscale) : "");
  const RunOutcome outcome = run_pipeline_request(request);
  if (outcome.exit_code != 0) throw std::runtime_error(fmt::format("{}: {}", pipeline.string(), outcome.failure));
  RunMeasurement run = read_run(outcome.directory, outcome.video);
  run.pipeline_file = pipeline;
  run.qscale = qscale.value_or(0);
  run.label = qscale ? fmt::format("{} q{}", run.pipeline, *qscale) : run.pipeline;
  if (!quiet)
    fmt::print(stderr, "compare:   {:.1f} s, {:.0f} ms/frame\n", outcome.wall_seconds, run.frame_ms);
  return run;
}

namespace {

// One pipeline file of a comparison and the overrides its runs take (one run per qscale).
struct CompareRun {
  std::filesystem::path file;
  bool groundtruth = false;
  bool reference = false;  // the path-traced reference
  std::vector<std::string> sets;
  bool unscoped_sets = false;  // some of `sets` are unscoped; its load errors then suggest scoping them
};

struct Plan {
  std::vector<CompareRun> runs;    // the ground truth first, then the pipelines, then the reference if any
  bool has_reference = false;
  int reference_samples = 0;
  std::vector<std::string> notes;  // which runs took each override
};

bool same_scene(const std::filesystem::path& a, const std::filesystem::path& b) {
  std::error_code ec;
  return std::filesystem::weakly_canonical(scene_of(a), ec) == std::filesystem::weakly_canonical(scene_of(b), ec);
}

// Unless an override sets it, the path tracer runs with reference_samples_for the pixels the
// comparison renders.
void add_reference_samples(Plan& plan, const CompareOptions& options) {
  CompareRun& run = plan.runs.back();
  const std::string tracer = find_instance_with_role(run.file, graph::Role::path_traced_reference);
  if (tracer.empty())
    throw command_line_error(fmt::format("--reference {}: no path_trace node", run.file.string()));
  const graph::Pipeline loaded = load_pipeline({.file = run.file, .resolution = options.resolution});
  const long long pixels = static_cast<long long>(loaded.info.width) * loaded.info.height;
  const std::string prefix = tracer + ".samples=";
  for (const std::string& set : run.sets)
    if (set.rfind(prefix, 0) == 0) {
      // A value that is no number is the loader's to report, with its location.
      const std::string value = set.substr(prefix.size());
      std::from_chars(value.data(), value.data() + value.size(), plan.reference_samples);
      return;
    }
  plan.reference_samples = reference_samples_for(pixels);
  run.sets.insert(run.sets.begin(), prefix + std::to_string(plan.reference_samples));
  plan.notes.push_back(fmt::format("compare: the path-traced reference {} takes {} paths per pixel per frame at {}x{} "
                                   "(set {}:{}N to choose)",
                                   run.file.string(), plan.reference_samples, loaded.info.width, loaded.info.height,
                                   run.file.stem().string(), prefix));
}

Plan plan_runs(const CompareOptions& options) {
  if (options.pipelines.empty()) throw command_line_error("compare needs at least one pipeline");
  Plan plan;
  std::vector<CompareRun>& runs = plan.runs;
  // Not value_or: its argument is evaluated first, and the default throws where none exists.
  runs.push_back({.file = options.groundtruth ? *options.groundtruth : default_groundtruth(options.pipelines.front()),
                  .groundtruth = true});
  for (const std::filesystem::path& file : options.pipelines) runs.push_back({.file = file});
  std::optional<std::filesystem::path> reference;
  if (!options.reference) {
    reference = default_reference(options.pipelines.front());
    // Found by its name's prefix: cornell-box-static.yaml would otherwise be measured against
    // the path-traced rolling ball.
    if (reference && !same_scene(*reference, options.pipelines.front())) {
      plan.notes.push_back(fmt::format("compare: no true error: {} renders another scene than {} (name a reference "
                                       "with --reference)",
                                       reference->string(), options.pipelines.front().string()));
      reference.reset();
    }
  } else if (*options.reference != "none") {
    reference = std::filesystem::path(*options.reference);
  }
  std::set<std::string> reference_nodes;
  if (reference) {
    if (!std::filesystem::exists(*reference))
      throw command_line_error(fmt::format("--reference {}: no such file (or 'none' for no reference)", reference->string()));
    runs.push_back({.file = *reference, .reference = true});
    plan.has_reference = true;
    for (const std::string& name : instance_names(*reference)) reference_nodes.insert(name);
  }

  for (const std::string& text : options.sets) {
    ScopedOverride override;
    try {
      override = parse_scoped_override(text);
    } catch (const std::invalid_argument& e) {
      throw command_line_error(fmt::format("--set: {}", e.what()));
    }
    std::vector<std::string> takers;
    for (CompareRun& run : runs) {
      if (!applies_to(override, run.file)) continue;
      // The path tracer shares the scene, camera and encoder nodes with the renderer, not its
      // light nodes: an unscoped override reaches it only when it has the node named.
      if (run.reference && override.scope.empty() &&
          !reference_nodes.contains(override.set.substr(0, override.set.find('.'))))
        continue;
      run.sets.push_back(override.set);
      if (override.scope.empty()) run.unscoped_sets = true;
      takers.push_back(fmt::format("{}{}", run.file.string(), run.groundtruth ? " (the ground truth)"
                                                              : run.reference ? " (the path-traced reference)"
                                                                              : ""));
    }
    if (takers.empty()) {
      std::vector<std::string> names;
      for (const CompareRun& run : runs) names.push_back(run.file.stem().string());
      throw command_line_error(fmt::format("--set {}: no run of a pipeline '{}'; the runs are {}", text, override.scope,
                                           fmt::join(names, ", ")));
    }
    plan.notes.push_back(fmt::format("compare: --set {} applies to {}{}", text,
                                     override.scope.empty() ? "every run: " : "the runs of ", fmt::join(takers, ", ")));
  }
  if (plan.has_reference) add_reference_samples(plan, options);
  return plan;
}

void check_runs(const std::vector<CompareRun>& runs, const CompareOptions& options) {
  std::vector<std::optional<int>> qscales(options.qscales.begin(), options.qscales.end());
  if (qscales.empty()) qscales.emplace_back(std::nullopt);
  for (const CompareRun& run : runs) {
    for (const std::optional<int>& q : qscales) {
      try {
        load_pipeline(run_load_request(run.file, q, run.sets, options.frames, options.resolution));
      } catch (const graph::PipelineError& e) {
        // The command line's problems carry no file of their own: name the run they broke.
        graph::Diagnostics named;
        for (graph::Diagnostic d : e.diagnostics().items()) {
          if (d.where.file == "<command line>")
            d.message = fmt::format("in the run of {}{}: {}{}", run.file.string(),
                                    run.groundtruth ? " (the ground truth)" : "", d.message,
                                    run.unscoped_sets ? "; an unscoped --set reaches every run, "
                                                        "--set PIPELINE:node.parameter=value only PIPELINE's"
                                                      : "");
          named.error(d.where, d.message);
        }
        throw graph::PipelineError(std::move(named));
      }
    }
  }
}

}  // namespace

Comparison run_comparison(const CompareOptions& options) {
  const Plan plan = plan_runs(options);
  // Every run loads before the first renders: a typo found after the ground truth's minutes
  // of brute force would waste them.
  check_runs(plan.runs, options);
  // Said even when quiet: an override that the ground truth took changes what every run is
  // measured against.
  for (const std::string& note : plan.notes) fmt::print(stderr, "{}\n", note);
  const CompareRun& truth_run = plan.runs.front();
  std::vector<std::optional<int>> qscales(options.qscales.begin(), options.qscales.end());
  if (qscales.empty()) qscales.emplace_back(std::nullopt);

  Comparison comparison;
  std::vector<std::vector<RunMeasurement>> by_pipeline(options.pipelines.size());
  for (const std::optional<int>& q : qscales) {
    const std::string suffix = q ? fmt::format("q{}", *q) : "own";
    RunMeasurement truth = run_and_read(truth_run.file, q, truth_run.sets, options.frames, options.resolution,
                                        options.threads, options.out / "groundtruth" / suffix, options.quiet);
    for (std::size_t p = 0; p < options.pipelines.size(); ++p) {
      const CompareRun& planned = plan.runs[p + 1];
      const std::filesystem::path directory =
          options.out / fmt::format("{}-{}", p, planned.file.stem().string()) / suffix;
      RunMeasurement run = run_and_read(planned.file, q, planned.sets, options.frames, options.resolution,
                                        options.threads, directory, options.quiet);
      measure_against(run, truth);
      by_pipeline[p].push_back(std::move(run));
    }
    measure_against(truth, truth);
    comparison.truths.push_back(std::move(truth));
  }
  for (auto& runs : by_pipeline)
    for (auto& run : runs) comparison.runs.push_back(std::move(run));
  if (plan.has_reference) {
    // Once, whatever the qscales: it is measured in linear luminance, before any encoder.
    const CompareRun& reference_run = plan.runs.back();
    comparison.reference = run_and_read(reference_run.file, std::nullopt, reference_run.sets, options.frames,
                                        options.resolution, options.threads, options.out / "pathtraced", options.quiet);
    comparison.reference_samples = plan.reference_samples;
    for (RunMeasurement& run : comparison.runs) measure_against_reference(run, *comparison.reference);
    for (RunMeasurement& truth : comparison.truths) measure_against_reference(truth, *comparison.reference);
  }
  return comparison;
}

std::string format_table(const std::vector<RunMeasurement>& runs) {
  std::vector<std::size_t> widths;
  for (const Column& c : columns()) widths.push_back(c.header.size());
  std::vector<std::vector<std::string>> cells;
  for (const RunMeasurement& r : runs) {
    std::vector<std::string> row;
    for (std::size_t i = 0; i < columns().size(); ++i) {
      row.push_back(columns()[i].cell(r));
      widths[i] = std::max(widths[i], row.back().size());
    }
    cells.push_back(std::move(row));
  }
  std::string text;
  for (std::size_t i = 0; i < columns().size(); ++i)
    text += i == 0 ? fmt::format("{:<{}}", columns()[i].header, widths[i])
                   : fmt::format("  {:>{}}", columns()[i].header, widths[i]);
  text += "\n";
  for (const auto& row : cells) {
    for (std::size_t i = 0; i < row.size(); ++i)
      text += i == 0 ? fmt::format("{:<{}}", row[i], widths[i]) : fmt::format("  {:>{}}", row[i], widths[i]);
    text += "\n";
  }
  return text;
}

std::string format_csv(const std::vector<RunMeasurement>& runs) {
  std::string text;
  for (std::size_t i = 0; i < columns().size(); ++i) {
    if (i) text += ',';
    text += columns()[i].csv_header;
  }
  text += "\n";
  for (const RunMeasurement& r : runs) {
    for (std::size_t i = 0; i < columns().size(); ++i) {
      std::string cell = columns()[i].cell(r);
      if (cell == "-") cell.clear();  // an empty field reads as missing in every CSV tool
      if (!cell.empty() && cell.back() == '%') {
        cell.pop_back();
        cell = fmt::format("{:.6g}", std::stod(cell) / 100.0);
      }
      if (i) text += ',';
      text += csv_field(cell);
    }
    text += "\n";
  }
  return text;
}

std::string format_markdown(const std::vector<RunMeasurement>& runs) {
  std::string text = "|";
  for (const Column& c : columns()) text += " " + c.header + " |";
  text += "\n|";
  for (std::size_t i = 0; i < columns().size(); ++i) text += i == 0 ? "---|" : "---:|";
  text += "\n";
  for (const RunMeasurement& r : runs) {
    text += "|";
    for (const Column& c : columns()) {
      std::string cell = c.cell(r);
      std::string escaped;
      for (char ch : cell) escaped += ch == '|' ? std::string("\\|") : std::string(1, ch);
      text += " " + escaped + " |";
    }
    text += "\n";
  }
  return text;
}

std::string reference_summary(const Comparison& comparison) {
  if (!comparison.reference) return "true error: no path-traced reference (--reference FILE names one)";
  const RunMeasurement& reference = *comparison.reference;
  const RunMeasurement& truth = comparison.truths.front();
  return fmt::format(
      "true error (true p50/p99/max/mean): |Y - Y_ref| / Y_ref after a {} px Gaussian blur of both, against {} ({}, "
      "{} paths per pixel per frame; its own noise after the blur: p50 {}, p99 {}); the ground truth {}: p50 {}, "
      "p99 {}, max {}, mean {}",
      reference_blur_sigma, reference.pipeline, reference.pipeline_file.string(), comparison.reference_samples,
      percent(truth.reference_noise_p50, 2), percent(truth.reference_noise_p99, 2), truth.pipeline,
      percent(truth.true_error_p50, 2), percent(truth.true_error_p99, 1), percent(truth.true_error_max, 1),
      percent(truth.true_error_mean, 2));
}

int compare_command(const CompareOptions& options) {
  if (options.format != "table" && options.format != "csv" && options.format != "md")
    throw command_line_error(fmt::format("--format takes table, csv or md, not '{}'", options.format));
  // Per-run loader notes and asset warnings (scene statistics, .mtl quirks) would bury the table.
  if (options.quiet) spdlog::set_level(spdlog::level::err);
  Comparison comparison = run_comparison(options);
  comparison.report = options.out / "report.html";
  write_report(comparison, options, comparison.report);
  std::vector<RunMeasurement> all = comparison.runs;
  if (options.format == "csv") {
    fmt::print("{}", format_csv(all));
  } else if (options.format == "md") {
    fmt::print("{}", format_markdown(all));
  } else {
    fmt::print("{}", format_table(all));
    fmt::print("against {} ({}); report: {}\n", comparison.truths.front().pipeline,
               comparison.truths.front().pipeline_file.string(), comparison.report.string());
    fmt::print("{}\n", reference_summary(comparison));
  }
  std::ofstream csv(options.out / "compare.csv");
  csv << format_csv(all);
  return 0;
}

}  // namespace r2m::app
