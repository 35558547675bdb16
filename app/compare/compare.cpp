#include "app/compare/compare.h"

#include <cmath>
#include <fstream>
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

std::filesystem::path default_groundtruth(const std::filesystem::path& pipeline) {
  const std::string stem = pipeline.stem().string();
  // "sponza-quantization-dependent" -> try "sponza-quantization", then "sponza".
  for (std::string prefix = stem;;) {
    const std::filesystem::path candidate = pipeline.parent_path() / (prefix + "-groundtruth.yaml");
    if (std::filesystem::exists(candidate)) return candidate;
    const auto dash = prefix.rfind('-');
    if (dash == std::string::npos) break;
    prefix.resize(dash);
  }
  throw command_line_error(
      fmt::format("no <scene>-groundtruth.yaml beside {}; name one with --groundtruth", pipeline.string()));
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
  std::vector<std::string> sets;
  bool unscoped_sets = false;  // some of `sets` are unscoped; its load errors then suggest scoping them
};

struct Plan {
  std::vector<CompareRun> runs;    // the ground truth first
  std::vector<std::string> notes;  // which runs took each override
};

Plan plan_runs(const CompareOptions& options) {
  if (options.pipelines.empty()) throw command_line_error("compare needs at least one pipeline");
  Plan plan;
  std::vector<CompareRun>& runs = plan.runs;
  // Not value_or: its argument is evaluated first, and the default throws where none exists.
  runs.push_back({.file = options.groundtruth ? *options.groundtruth : default_groundtruth(options.pipelines.front()),
                  .groundtruth = true});
  for (const std::filesystem::path& file : options.pipelines) runs.push_back({.file = file});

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
      run.sets.push_back(override.set);
      if (override.scope.empty()) run.unscoped_sets = true;
      takers.push_back(fmt::format("{}{}", run.file.string(), run.groundtruth ? " (the ground truth)" : ""));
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
  }
  std::ofstream csv(options.out / "compare.csv");
  csv << format_csv(all);
  return 0;
}

}  // namespace r2m::app
