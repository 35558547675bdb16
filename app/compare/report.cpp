#include "app/compare/report.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <fstream>
#include <set>
#include <thread>

#include <fmt/format.h>

#include "app/compare/image_files.h"
#include "app/compare/svg_chart.h"
#include "graph/output_files.h"

namespace r2m::app {
namespace {

// Relative thresholds are drawn on one scale for every column so that maps compare.
constexpr double relative_threshold_scale = 0.4;
constexpr double residual_gain = 32;  // as the paper's Fig. 8 shows rendering errors
// True-error maps: |relative error| up to the largest the physics acceptance allows.
constexpr double true_error_scale = 0.25;

std::string cell(double value, int decimals, const char* unit = "") {
  if (!std::isfinite(value)) return "&ndash;";
  return fmt::format("{:.{}f}{}", value, decimals, unit);
}

std::string percent(double fraction, int decimals) {
  return std::isfinite(fraction) ? cell(100 * fraction, decimals, "%") : cell(fraction, 0);
}

std::filesystem::path frame_png(const RunMeasurement& run, int frame) {
  return dump_file(run.directory / "frames", frame, ".png");
}

std::string image_tag(const std::optional<RgbImage>& image, const std::string& alt) {
  if (!image) return "<div class=\"missing\">no " + svg::escape(alt) + "</div>";
  return fmt::format("<img src=\"{}\" alt=\"{}\" width=\"{}\" height=\"{}\">", png_data_uri(*image), svg::escape(alt),
                     image->width, image->height);
}

std::optional<RgbImage> residual_image(const RunMeasurement& run, const RunMeasurement& truth, int frame) {
  const auto ours = read_png(frame_png(run, frame));
  const auto theirs = read_png(frame_png(truth, frame));
  if (!ours || !theirs || ours->pixels.size() != theirs->pixels.size()) return std::nullopt;
  const std::vector<float> a = studio_luma(*ours), b = studio_luma(*theirs);
  RgbImage image{ours->width, ours->height, std::vector<std::uint8_t>(a.size() * 3)};
  for (std::size_t i = 0; i < a.size(); ++i) {
    const auto v = static_cast<std::uint8_t>(std::clamp(std::fabs(a[i] - b[i]) * residual_gain, 0.0, 255.0));
    image.pixels[3 * i] = image.pixels[3 * i + 1] = image.pixels[3 * i + 2] = v;
  }
  return image;
}

std::optional<RgbImage> relative_threshold_image(const RunMeasurement& run, int frame) {
  const auto aux = [&](const char* name) {
    return read_pfm(dump_file(run.directory / "aux", frame, fmt::format("_{}.pfm", name)));
  };
  const auto threshold = aux("threshold");
  const auto luminance = aux("luminance");
  if (!threshold || !luminance || threshold->pixels.size() != luminance->pixels.size()) return std::nullopt;
  RgbImage image{threshold->width, threshold->height, std::vector<std::uint8_t>(threshold->pixels.size() * 3)};
  for (std::size_t i = 0; i < threshold->pixels.size(); ++i) {
    const float y = luminance->pixels[i];
    const double relative = y > 1e-6f && threshold->pixels[i] >= 0 ? threshold->pixels[i] / y : 0.0;
    ramp_colour(relative / relative_threshold_scale, &image.pixels[3 * i]);
  }
  return image;
}

std::optional<RgbImage> true_error_image(const RunMeasurement& run, const RunMeasurement& reference, int frame) {
  const std::optional<RelativeErrorMap> map = true_error_map(run, reference, frame);
  if (!map) return std::nullopt;
  RgbImage image{map->width, map->height, std::vector<std::uint8_t>(map->error.size() * 3)};
  for (std::size_t i = 0; i < map->error.size(); ++i) {
    const double e = map->error[i];
    if (std::isfinite(e))
      ramp_colour(std::fabs(e) / true_error_scale, &image.pixels[3 * i]);
    else
      image.pixels[3 * i] = image.pixels[3 * i + 1] = image.pixels[3 * i + 2] = 0;  // unlit: not measured
  }
  return image;
}

std::string machine_description() {
  std::string model;
  std::ifstream cpu("/proc/cpuinfo");
  for (std::string line; std::getline(cpu, line);)
    if (line.rfind("model name", 0) == 0) {
      model = line.substr(line.find(':') + 2);
      break;
    }
  return fmt::format("{} ({} hardware threads)", model.empty() ? "unknown CPU" : model,
                     std::thread::hardware_concurrency());
}

std::string summary_table(const std::vector<RunMeasurement>& runs, const std::vector<RunMeasurement>& truths) {
  std::string html =
      "<table><tr><th>run</th><th>qscale</th><th>frame ms</th><th>indirect ms</th><th>kbit/s</th>"
      "<th>render PSNR</th><th>render RMSE</th><th>Y RMSE</th><th>coded PSNR</th><th>coded RMSE</th>"
      "<th>coded vs truth</th><th>cut size</th><th>rel. threshold</th><th>outliers</th><th>T/C</th>"
      "<th>true p50</th><th>true p99</th><th>true max</th><th>true mean</th></tr>\n";
  auto row = [&](const RunMeasurement& r, bool truth) {
    html += fmt::format(
        "<tr{}><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>"
        "<td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>"
        "</tr>\n",
        truth ? " class=\"truth\"" : "", svg::escape(r.pipeline), r.qscale ? std::to_string(r.qscale) : "&ndash;",
        cell(r.frame_ms, 1), cell(r.shading_ms, 1), cell(r.bitrate_kbps, 0), truth ? "&ndash;" : cell(r.render_psnr, 2),
        truth ? "&ndash;" : cell(r.render_rmse, 3), truth ? "&ndash;" : percent(r.luminance_rmse_relative, 2),
        truth ? "&ndash;" : cell(r.coded_psnr, 2), truth ? "&ndash;" : cell(r.coded_rmse, 3),
        cell(r.coded_vs_truth_psnr, 2), cell(r.mean_cut_size, 1), percent(r.mean_relative_threshold, 1),
        truth ? "&ndash;" : percent(r.outlier_fraction, 2), cell(r.parallelism, 2), percent(r.true_error_p50, 2),
        percent(r.true_error_p99, 1), percent(r.true_error_max, 1), percent(r.true_error_mean, 2));
  };
  for (const RunMeasurement& r : runs) row(r, false);
  for (const RunMeasurement& r : truths) row(r, true);
  return html + "</table>\n";
}

// One curve per pipeline over its qscales.
std::vector<svg::Series> curves(const std::vector<RunMeasurement>& runs, double (*x)(const RunMeasurement&),
                                double (*y)(const RunMeasurement&)) {
  std::vector<svg::Series> series;
  for (const RunMeasurement& r : runs) {
    auto it = std::find_if(series.begin(), series.end(), [&](const svg::Series& s) { return s.name == r.pipeline; });
    if (it == series.end()) it = series.insert(series.end(), svg::Series{r.pipeline, {}});
    it->points.push_back({x(r), y(r), r.qscale ? fmt::format("q{}", r.qscale) : ""});
  }
  return series;
}

std::string per_frame_chart(const std::vector<RunMeasurement>& runs, const std::vector<double> RunMeasurement::*values,
                            double scale, svg::ChartOptions options) {
  options.integer_x = true;
  std::vector<svg::Series> series;
  for (const RunMeasurement& r : runs) {
    svg::Series s{r.label, {}};
    const std::vector<double>& v = r.*values;
    for (std::size_t i = 0; i < v.size() && i < r.frame_indices.size(); ++i)
      s.points.push_back({static_cast<double>(r.frame_indices[i]), v[i] * scale, ""});
    series.push_back(std::move(s));
  }
  return svg::line_chart(series, options);
}

std::string node_bars(const std::vector<RunMeasurement>& runs) {
  std::vector<std::string> nodes;
  std::set<std::string> seen;
  for (const RunMeasurement& r : runs)
    for (const NodeTiming& n : r.nodes)
      if (seen.insert(n.name).second) nodes.push_back(n.name);
  std::vector<std::string> names;
  std::vector<std::vector<double>> values;
  for (const RunMeasurement& r : runs) {
    names.push_back(r.label);
    std::vector<double> row;
    for (const std::string& name : nodes) {
      const NodeTiming* n = r.node(name);
      row.push_back(n ? n->mean_ms : std::nan(""));
    }
    values.push_back(std::move(row));
  }
  return svg::bar_chart(nodes, names, values, {"Mean time per node execution", "ms", "", 900, 0});
}

std::string histograms(const std::vector<RunMeasurement>& runs) {
  std::string html;
  std::vector<double> edges;
  for (int i = 0; i <= ratio_bins; ++i) edges.push_back(i * ratio_bin_width);
  for (const RunMeasurement& r : runs) {
    double total = 0;
    for (double c : r.ratio_histogram) total += c;
    if (total <= 0) continue;
    std::vector<double> share;
    for (double c : r.ratio_histogram) share.push_back(100.0 * c / total);
    html += svg::histogram(edges, share, 1.0,
                           {fmt::format("{}: outliers {}", r.label, percent(r.outlier_fraction, 2)),
                            "actual error / threshold (last bin: 2.9 and above)", "% of pixels", 440, 240});
  }
  return html.empty() ? "<p>No run wrote a threshold map.</p>\n" : html;
}

// One table per qscale, a column per run and a row per kind of image, so that rows line up
// whatever the captions' lengths (paper Fig. 4: frame, cut size, thresholds; Fig. 8: residual).
std::string figure_grid(const std::vector<RunMeasurement>& runs, const RunMeasurement& truth,
                        const std::optional<RunMeasurement>& reference) {
  if (truth.frame_indices.empty()) return "";
  const int frame = truth.frame_indices.back();
  std::vector<const RunMeasurement*> columns = {&truth};
  for (const RunMeasurement& r : runs)
    if (r.qscale == truth.qscale) columns.push_back(&r);
  std::string html = fmt::format("<h3>{}, frame {}</h3>\n<table class=\"figures\"><tr><th></th>",
                                 truth.qscale ? fmt::format("qscale {}", truth.qscale) : std::string("own settings"),
                                 frame);
  for (const RunMeasurement* r : columns)
    html += fmt::format("<th>{}{}</th>", svg::escape(r->pipeline), r == &truth ? "<br>(ground truth)" : "");
  html += "</tr>\n<tr><th>rendered</th>";
  for (const RunMeasurement* r : columns)
    html += "<td>" + image_tag(read_png(frame_png(*r, frame)), "frame") +
            (r == &truth ? std::string("<br>&nbsp;") : fmt::format("<br>{} dB", cell(r->render_psnr, 1))) + "</td>";
  html += "</tr>\n<tr><th>|error| &times; 32</th>";
  for (const RunMeasurement* r : columns)
    html += "<td>" +
            (r == &truth ? std::string("<div class=\"missing\">the residuals' reference</div>")
                         : image_tag(residual_image(*r, truth, frame), "residual")) +
            "</td>";
  if (reference) {
    html += fmt::format("</tr>\n<tr><th>|&Delta;Y/Y| against<br>{}<br>(blurred {} px)</th>",
                        svg::escape(reference->pipeline), reference_blur_sigma);
    for (const RunMeasurement* r : columns)
      html += "<td>" + image_tag(true_error_image(*r, *reference, frame), "true-error map") +
              fmt::format("<br>p99 {}, max {}</td>", percent(r->true_error_p99, 1), percent(r->true_error_max, 1));
  }
  html += "</tr>\n<tr><th>cut size</th>";
  for (const RunMeasurement* r : columns)
    html += "<td>" + image_tag(read_png(dump_file(r->directory / "maps", frame, "_cutsize.png")), "cut-size map") +
            fmt::format("<br>mean {}</td>", cell(r->mean_cut_size, 0));
  html += "</tr>\n<tr><th>&Delta;Y/Y</th>";
  for (const RunMeasurement* r : columns)
    html += "<td>" + image_tag(relative_threshold_image(*r, frame), "threshold map") +
            fmt::format("<br>mean {}</td>", percent(r->mean_relative_threshold, 1));
  return html + "</tr></table>\n";
}

std::string legend_ramp(double scale) {
  std::string stops;
  for (int i = 0; i <= 10; ++i) {
    std::uint8_t rgb[3];
    ramp_colour(i / 10.0, rgb);
    stops += fmt::format("<stop offset=\"{}%\" stop-color=\"rgb({},{},{})\"/>", i * 10, rgb[0], rgb[1], rgb[2]);
  }
  return fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"260\" height=\"34\" font-family=\"sans-serif\" "
      "font-size=\"11\"><defs><linearGradient id=\"ramp{2:.0f}\">{0}</linearGradient></defs>"
      "<rect x=\"10\" y=\"2\" width=\"240\" height=\"12\" fill=\"url(#ramp{2:.0f})\"/>"
      "<text x=\"10\" y=\"28\">0%</text><text x=\"250\" y=\"28\" text-anchor=\"end\">{1:.0f}% and above</text></svg>",
      stops, 100 * scale, 100 * scale);
}

}  // namespace

void ramp_colour(double t, std::uint8_t rgb[3]) {
  // Viridis-like stops: perceptually ordered and readable for the colour-blind.
  static constexpr double stops[][3] = {
      {68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
  t = std::isfinite(t) ? std::clamp(t, 0.0, 1.0) : 0.0;
  const double position = t * 4;
  const int i = std::min(3, static_cast<int>(position));
  const double f = position - i;
  for (int c = 0; c < 3; ++c)
    rgb[c] = static_cast<std::uint8_t>(std::lround(stops[i][c] + f * (stops[i + 1][c] - stops[i][c])));
}

void write_report(const Comparison& comparison, const CompareOptions& options, const std::filesystem::path& path) {
  const std::vector<RunMeasurement>& runs = comparison.runs;
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  char date[64];
  std::strftime(date, sizeof date, "%Y-%m-%d %H:%M", std::localtime(&now));
  const RunMeasurement& first_truth = comparison.truths.front();
  std::string html = R"(<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>render2mpeg comparison</title>
<style>
body { font-family: sans-serif; margin: 24px; color: #222; max-width: 1400px; }
h1 { font-size: 22px; } h2 { font-size: 18px; margin-top: 32px; border-bottom: 1px solid #ccc; }
h3 { font-size: 15px; }
table { border-collapse: collapse; font-size: 13px; }
th, td { border: 1px solid #ccc; padding: 3px 7px; text-align: right; }
th { background: #f2f2f2; } td:first-child { text-align: left; }
tr.truth td { color: #666; font-style: italic; }
.charts { display: flex; flex-wrap: wrap; gap: 16px; }
.chart { border: 1px solid #ddd; }
table.figures td, table.figures th { border: none; text-align: center; vertical-align: top; font-size: 12px;
                                     padding: 4px; background: none; }
table.figures th { max-width: 200px; overflow-wrap: anywhere; }
table.figures tr > th:first-child { text-align: right; vertical-align: middle; }
table.figures img, .missing { width: 200px; height: auto; image-rendering: pixelated; display: block; }
.missing { height: 200px; background: #eee; color: #888; font-size: 12px; display: flex; align-items: center;
           justify-content: center; }
p.note { font-size: 13px; color: #444; max-width: 900px; }
</style></head><body>
)";
  html += "<h1>render2mpeg: run time against error</h1>\n";
  html += fmt::format(
      "<p class=\"note\">Ground truth <b>{}</b> (every VPL at every pixel, coded with the same encoder settings). "
      "{} frames at {}; machine: {}; {}.</p>\n",
      svg::escape(first_truth.pipeline), first_truth.frames,
      options.resolution.empty() ? std::string("the pipelines' resolution") : svg::escape(options.resolution),
      svg::escape(machine_description()), date);
  html += R"(<p class="note">Render PSNR/RMSE: displayed luma (8-bit studio range) of the rendered frames against the
ground truth's; Y RMSE: linear luminance RMSE relative to the mean ground-truth luminance; coded: the decoded
videos against the decoded ground truth; coded vs truth: the decoded video against the uncoded ground truth;
outliers: pixels whose actual error |Y &minus; Y<sub>truth</sub>| exceeds the threshold the renderer stopped at.
T/C: summed node time over the critical path (the parallelism reached).</p>
)";
  html += "<p class=\"note\">" + svg::escape(reference_summary(comparison)) +
          ". The errors above are the lightcuts' (against brute force over the same VPLs); the true error is the "
          "renderer's (against an unbiased path tracer).</p>\n";
  html += "<h2>Summary</h2>\n" + summary_table(runs, comparison.truths);

  html += "<h2>Time against error</h2>\n<div class=\"charts\">\n";
  html += svg::line_chart(curves(runs, [](const RunMeasurement& r) { return r.shading_ms; },
                                 [](const RunMeasurement& r) { return r.render_psnr; }),
                          {"Indirect light time vs rendered PSNR", "indirect ms per frame", "PSNR dB"});
  html += svg::line_chart(curves(runs, [](const RunMeasurement& r) { return r.frame_ms; },
                                 [](const RunMeasurement& r) { return r.coded_psnr; }),
                          {"Frame time vs coded PSNR", "wall ms per frame", "coded PSNR dB (vs coded truth)"});
  html += svg::line_chart(curves(runs, [](const RunMeasurement& r) { return r.shading_ms; },
                                 [](const RunMeasurement& r) { return r.render_rmse; }),
                          {"Indirect light time vs rendered RMSE", "indirect ms per frame", "RMSE (luma codes)"});
  if (options.qscales.size() > 1) {
    html += svg::line_chart(curves(runs, [](const RunMeasurement& r) { return static_cast<double>(r.qscale); },
                                   [](const RunMeasurement& r) { return r.mean_cut_size; }),
                            {"Cut size over qscale", "qscale", "mean lightcut size"});
    html += svg::line_chart(curves(runs, [](const RunMeasurement& r) { return static_cast<double>(r.qscale); },
                                   [](const RunMeasurement& r) { return 100 * r.mean_relative_threshold; }),
                            {"Relative threshold over qscale", "qscale", "mean \u0394Y/Y %"});
  }
  html += "</div>\n";

  html += "<h2>Per-node time</h2>\n" + node_bars(runs);

  html += "<h2>Per frame</h2>\n<div class=\"charts\">\n";
  html += per_frame_chart(runs, &RunMeasurement::frame_bits, 1e-3, {"Bits per frame", "frame", "kbit"});
  html += per_frame_chart(runs, &RunMeasurement::frame_coded_psnr, 1, {"Coded PSNR per frame", "frame", "dB vs coded truth"});
  html += per_frame_chart(runs, &RunMeasurement::frame_render_psnr, 1, {"Rendered PSNR per frame", "frame", "dB vs truth"});
  html += "</div>\n";

  html += "<h2>Actual error against threshold (paper Fig. 7a)</h2>\n<div class=\"charts\">\n" + histograms(runs) +
          "</div>\n";

  html += "<h2>Frames, residuals, cut sizes and thresholds (paper Fig. 4 and 8)</h2>\n";
  html += "<p class=\"note\">Threshold maps: &Delta;Y/Y on one colour scale for every column " +
          legend_ramp(relative_threshold_scale) +
          "; cut-size maps as the shading node draws them (log scale up to its max_cut).</p>\n";
  if (comparison.reference)
    html += "<p class=\"note\">True-error maps: the magnitude of the relative luminance difference against the "
            "path-traced reference, both blurred, black where the reference is unlit " +
            legend_ramp(true_error_scale) + "</p>\n";
  for (const RunMeasurement& truth : comparison.truths) html += figure_grid(runs, truth, comparison.reference);
  html += "</body></html>\n";

  std::ofstream out(path);
  out << html;
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

}  // namespace r2m::app
