#include "app/compare/measurement.h"

#include <algorithm>
#include <fstream>
#include <stdexcept>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "app/compare/image_files.h"
#include "graph/output_files.h"
#include "nodes/all_nodes.h"
#include "nodes/sink/video_decoder.h"

namespace r2m::app {
namespace {

std::filesystem::path aux_file(const std::filesystem::path& directory, int frame, const std::string& name) {
  return dump_file(directory / "aux", frame, "_" + name + ".pfm");
}

std::filesystem::path frame_file(const std::filesystem::path& directory, int frame) {
  return dump_file(directory / "frames", frame, ".png");
}

// Mean of threshold / luminance over lit pixels, as dct_threshold reports it, for runs whose
// thresholds come from elsewhere (the 2 % rule of lightcut_constant).
double relative_threshold_from_files(const std::filesystem::path& directory, const std::vector<int>& frames) {
  double sum = 0;
  std::size_t count = 0;
  for (int frame : frames) {
    const auto threshold = read_pfm(aux_file(directory, frame, "threshold"));
    const auto luminance = read_pfm(aux_file(directory, frame, "luminance"));
    if (!threshold || !luminance || threshold->pixels.size() != luminance->pixels.size()) continue;
    for (std::size_t i = 0; i < threshold->pixels.size(); ++i) {
      const float y = luminance->pixels[i];
      if (y > 1e-6f && threshold->pixels[i] >= 0) {
        sum += threshold->pixels[i] / y;
        ++count;
      }
    }
  }
  return count ? sum / count : not_measured;
}

double squared_error(const std::vector<float>& a, const std::vector<float>& b) {
  double sum = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double d = static_cast<double>(a[i]) - b[i];
    sum += d * d;
  }
  return sum;
}

// One axis of a separable Gaussian; `power` 2 weights by the squared normalised weights (the
// variance of the blurred value).
std::vector<double> blur_axis(const std::vector<double>& source, int width, int height, const std::vector<double>& kernel,
                              bool horizontal, int power) {
  const int radius = static_cast<int>(kernel.size() / 2);
  std::vector<double> out(source.size());
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      double total = 0, weight = 0;
      for (int k = -radius; k <= radius; ++k) {
        const int xx = horizontal ? x + k : x, yy = horizontal ? y : y + k;
        if (xx < 0 || xx >= width || yy < 0 || yy >= height) continue;
        const double g = kernel[static_cast<std::size_t>(k + radius)];
        total += (power == 2 ? g * g : g) * source[static_cast<std::size_t>(yy) * width + xx];
        weight += g;
      }
      out[static_cast<std::size_t>(y) * width + x] = total / (power == 2 ? weight * weight : weight);
    }
  return out;
}

std::vector<double> blur(const std::vector<float>& values, int width, int height, double sigma, int power) {
  std::vector<double> data(values.begin(), values.end());
  if (data.size() != static_cast<std::size_t>(width) * height)
    throw std::invalid_argument(fmt::format("blur: {} values for a {}x{} image", data.size(), width, height));
  if (!(sigma > 0)) return data;
  const int radius = static_cast<int>(std::ceil(3 * sigma));
  std::vector<double> kernel;
  for (int k = -radius; k <= radius; ++k) kernel.push_back(std::exp(-0.5 * (k / sigma) * (k / sigma)));
  return blur_axis(blur_axis(data, width, height, kernel, true, power), width, height, kernel, false, power);
}

double mean_of(const std::vector<double>& values) {
  double sum = 0;
  for (double v : values) sum += v;
  return values.empty() ? 0.0 : sum / static_cast<double>(values.size());
}

std::optional<FloatImage> luminance_dump(const RunMeasurement& run, int frame) {
  return read_pfm(aux_file(run.directory, frame, "luminance"));
}

}  // namespace

std::vector<double> gaussian_blur(const std::vector<float>& values, int width, int height, double sigma) {
  return blur(values, width, height, sigma, 1);
}

std::vector<double> blur_variance(const std::vector<float>& variance, int width, int height, double sigma) {
  return blur(variance, width, height, sigma, 2);
}

RelativeErrorMap relative_error_map(const std::vector<float>& image, const std::vector<float>& reference, int width,
                                    int height, double sigma) {
  if (image.size() != reference.size())
    throw std::invalid_argument("relative_error_map: the image and its reference differ in size");
  RelativeErrorMap map{width, height, {}, 0, 0};
  const std::vector<double> y = gaussian_blur(image, width, height, sigma);
  const std::vector<double> y_reference = gaussian_blur(reference, width, height, sigma);
  const double lit = lit_share * mean_of(y_reference);
  map.error.assign(y.size(), not_measured);
  for (std::size_t i = 0; i < y.size(); ++i) {
    if (!(y_reference[i] > lit)) continue;
    map.error[i] = (y[i] - y_reference[i]) / y_reference[i];
    map.image_sum += y[i];
    map.reference_sum += y_reference[i];
  }
  return map;
}

double sorted_quantile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return not_measured;
  const auto n = static_cast<std::ptrdiff_t>(sorted.size());
  const auto index = std::min<std::ptrdiff_t>(n - 1, std::max<std::ptrdiff_t>(0, static_cast<std::ptrdiff_t>(
                                                                                     std::ceil(q * n)) - 1));
  return sorted[static_cast<std::size_t>(index)];
}

RelativeErrorSummary summarise_relative_errors(const std::vector<RelativeErrorMap>& frames) {
  RelativeErrorSummary summary;
  std::vector<double> magnitudes;
  double image_sum = 0, reference_sum = 0;
  std::size_t brighter = 0, darker = 0;
  for (const RelativeErrorMap& map : frames) {
    for (double e : map.error) {
      if (!std::isfinite(e)) continue;
      magnitudes.push_back(std::fabs(e));
      brighter += e > 0.2;
      darker += e < -0.2;
    }
    image_sum += map.image_sum;
    reference_sum += map.reference_sum;
  }
  summary.pixels = magnitudes.size();
  if (magnitudes.empty()) return summary;
  std::sort(magnitudes.begin(), magnitudes.end());
  summary.p50 = sorted_quantile(magnitudes, 0.50);
  summary.p99 = sorted_quantile(magnitudes, 0.99);
  summary.max = magnitudes.back();
  summary.mean = reference_sum > 0 ? image_sum / reference_sum - 1 : not_measured;
  summary.brighter = static_cast<double>(brighter) / static_cast<double>(magnitudes.size());
  summary.darker = static_cast<double>(darker) / static_cast<double>(magnitudes.size());
  return summary;
}

std::vector<double> relative_noise(const std::vector<float>& reference, const std::vector<float>& variance, int width,
                                   int height, double sigma) {
  if (reference.size() != variance.size())
    throw std::invalid_argument("relative_noise: the reference and its variance differ in size");
  const std::vector<double> y = gaussian_blur(reference, width, height, sigma);
  const std::vector<double> v = blur_variance(variance, width, height, sigma);
  const double lit = lit_share * mean_of(y);
  std::vector<double> noise;
  for (std::size_t i = 0; i < y.size(); ++i)
    // +inf variance (a pixel of fewer than two paths) states no noise figure: the percentiles
    // then say so rather than leaving the pixel out.
    if (y[i] > lit) noise.push_back(std::sqrt(v[i]) / y[i]);
  return noise;
}

std::optional<RelativeErrorMap> true_error_map(const RunMeasurement& run, const RunMeasurement& reference, int frame) {
  const auto y = luminance_dump(run, frame);
  const auto y_reference = luminance_dump(reference, frame);
  if (!y || !y_reference || y->width != y_reference->width || y->height != y_reference->height) return std::nullopt;
  return relative_error_map(y->pixels, y_reference->pixels, y->width, y->height);
}

void measure_against_reference(RunMeasurement& run, const RunMeasurement& reference, int skip_frames) {
  std::vector<RelativeErrorMap> maps;
  std::vector<double> noise;
  for (std::size_t position = static_cast<std::size_t>(std::max(0, skip_frames)); position < run.frame_indices.size();
       ++position) {
    const int frame = run.frame_indices[position];
    auto map = true_error_map(run, reference, frame);
    if (!map) continue;
    maps.push_back(std::move(*map));
    const auto y_reference = luminance_dump(reference, frame);
    const auto variance = read_pfm(aux_file(reference.directory, frame, "variance"));
    if (y_reference && variance && variance->pixels.size() == y_reference->pixels.size()) {
      const std::vector<double> frame_noise =
          relative_noise(y_reference->pixels, variance->pixels, y_reference->width, y_reference->height);
      noise.insert(noise.end(), frame_noise.begin(), frame_noise.end());
    }
  }
  const RelativeErrorSummary summary = summarise_relative_errors(maps);
  run.true_error_p50 = summary.p50;
  run.true_error_p99 = summary.p99;
  run.true_error_max = summary.max;
  run.true_error_mean = summary.mean;
  std::sort(noise.begin(), noise.end());
  run.reference_noise_p50 = sorted_quantile(noise, 0.50);
  run.reference_noise_p99 = sorted_quantile(noise, 0.99);
}

std::filesystem::path dump_file(const std::filesystem::path& folder, int frame, const std::string& suffix) {
  std::error_code ec;
  for (int f = frame; f >= 0; --f) {
    std::filesystem::path path = folder / (graph::frame_file_stem(f) + suffix);
    if (std::filesystem::exists(path, ec)) return path;
  }
  return folder / (graph::frame_file_stem(frame) + suffix);
}

const NodeTiming* RunMeasurement::node(const std::string& name) const {
  for (const NodeTiming& n : nodes)
    if (n.name == name) return &n;
  return nullptr;
}

const NodeTiming* RunMeasurement::node_of_type(const std::string& type) const {
  for (const NodeTiming& n : nodes)
    if (n.type == type) return &n;
  return nullptr;
}

std::vector<const NodeTiming*> RunMeasurement::nodes_with_role(graph::Role role) const {
  std::vector<const NodeTiming*> found;
  for (const NodeTiming& n : nodes)
    if (const graph::NodeDescriptor* descriptor = nodes::registry().find(n.type); descriptor && descriptor->has_role(role))
      found.push_back(&n);
  return found;
}

double mean_from(const std::vector<double>& values, std::size_t skip) {
  double sum = 0;
  int count = 0;
  for (std::size_t i = skip; i < values.size(); ++i)
    if (std::isfinite(values[i])) {
      sum += values[i];
      ++count;
    }
  return count ? sum / count : not_measured;
}

double psnr_from_mse(double mean_squared_error) {
  if (!(mean_squared_error > 0)) return 100.0;
  return std::min(100.0, 10.0 * std::log10(255.0 * 255.0 / mean_squared_error));
}

RunMeasurement read_run(const std::filesystem::path& directory, const std::filesystem::path& video) {
  std::ifstream in(directory / "stats.json");
  if (!in) throw std::runtime_error(fmt::format("no stats.json in {}", directory.string()));
  const nlohmann::json stats = nlohmann::json::parse(in);
  RunMeasurement run;
  run.directory = directory;
  run.video = video;
  run.pipeline = stats.value("pipeline", "");
  run.label = run.pipeline;
  run.fps = stats.value("fps", 30.0);
  run.wall_seconds = stats.value("wall_s", 0.0);
  run.frames = static_cast<int>(stats["frames"].size());
  run.frame_ms = run.frames ? 1000.0 * run.wall_seconds / run.frames : 0;

  std::map<std::string, std::map<std::string, int>> counter_frames;
  for (const auto& [name, summary] : stats["nodes"].items()) {
    NodeTiming timing;
    timing.name = name;
    timing.type = summary.value("type", "");
    timing.mean_ms = summary.value("mean_ms", 0.0);
    timing.runs = summary.value("runs", 0);
    timing.cached = summary.value("cached", 0);
    run.nodes.push_back(std::move(timing));
  }
  double threshold_sum = 0, cut_sum = 0;
  int threshold_frames = 0, cut_frames = 0;
  for (const auto& frame : stats["frames"]) {
    run.frame_indices.push_back(frame.value("index", 0));
    const double bits = frame.value("bits", 0.0);
    run.frame_bits.push_back(bits);
    run.bits += bits;
    run.frame_encoder_psnr.push_back(frame.value("psnr_y", not_measured));
    run.frame_relative_threshold.push_back(frame.value("mean_relative_threshold", not_measured));
    if (frame.contains("mean_relative_threshold")) {
      threshold_sum += frame["mean_relative_threshold"].get<double>();
      ++threshold_frames;
    }
    run.frame_cut_size.push_back(frame.value("mean_cut_size", not_measured));
    if (frame.contains("mean_cut_size")) {
      cut_sum += frame["mean_cut_size"].get<double>();
      ++cut_frames;
    }
    for (NodeTiming& n : run.nodes) n.frame_ms.push_back(not_measured);
    if (!frame.contains("nodes")) continue;
    for (const auto& [name, record] : frame["nodes"].items()) {
      // An init-capture: clang before 16 cannot capture a structured binding.
      auto it = std::find_if(run.nodes.begin(), run.nodes.end(),
                             [&key = name](const NodeTiming& n) { return n.name == key; });
      if (it == run.nodes.end()) continue;
      if (!record.value("cached", false)) it->frame_ms.back() = record.value("ms", 0.0);
      for (const auto& [counter, value] : record["counters"].items()) {
        if (!value.is_number()) continue;
        it->counter_sum[counter] += value.get<double>();
        ++counter_frames[name][counter];
      }
    }
  }
  for (NodeTiming& n : run.nodes)
    for (const auto& [counter, sum] : n.counter_sum) n.counter_mean[counter] = sum / counter_frames[n.name][counter];
  const double seconds = run.frames / std::max(1e-9, run.fps);
  run.bitrate_kbps = run.frames ? run.bits / seconds / 1000.0 : 0;
  if (cut_frames) run.mean_cut_size = cut_sum / cut_frames;
  for (const NodeTiming& n : run.nodes)
    if (n.counter_mean.contains("mean_cut_size")) {
      run.shading_node = n.name;
      run.shading_ms = n.mean_ms;
      break;
    }
  run.mean_relative_threshold = threshold_frames ? threshold_sum / threshold_frames
                                                 : relative_threshold_from_files(directory, run.frame_indices);
  if (stats.contains("critical_path")) {
    run.critical_work_ms = stats["critical_path"].value("work_ms", 0.0);
    run.critical_length_ms = stats["critical_path"].value("length_ms", 0.0);
    run.parallelism = stats["critical_path"].value("parallelism", 0.0);
  }
  return run;
}

void measure_against(RunMeasurement& run, const RunMeasurement& truth, int skip_frames) {
  // Rendered frames: the displayed (tone-mapped) luma, and linear luminance.
  double luma_error = 0, luminance_error = 0, truth_luminance = 0;
  std::size_t luma_pixels = 0, luminance_pixels = 0, threshold_pixels = 0, outliers = 0;
  run.ratio_histogram.assign(ratio_bins, 0.0);
  std::vector<float> ratios;
  run.frame_render_psnr.clear();
  std::map<int, std::vector<float>> truth_luma_by_frame;
  for (std::size_t position = 0; position < run.frame_indices.size(); ++position) {
    const int frame = run.frame_indices[position];
    const bool counted = static_cast<int>(position) >= skip_frames;
    const auto ours = read_png(frame_file(run.directory, frame));
    const auto theirs = read_png(frame_file(truth.directory, frame));
    if (ours && theirs && ours->pixels.size() == theirs->pixels.size()) {
      const std::vector<float> a = studio_luma(*ours), b = studio_luma(*theirs);
      const double e = squared_error(a, b);
      if (counted) {
        luma_error += e;
        luma_pixels += a.size();
      }
      run.frame_render_psnr.push_back(psnr_from_mse(e / a.size()));
      truth_luma_by_frame[frame] = b;
    } else {
      run.frame_render_psnr.push_back(not_measured);
    }
    const auto y = read_pfm(aux_file(run.directory, frame, "luminance"));
    const auto y_truth = read_pfm(aux_file(truth.directory, frame, "luminance"));
    if (!counted || !y || !y_truth || y->pixels.size() != y_truth->pixels.size()) continue;
    luminance_error += squared_error(y->pixels, y_truth->pixels);
    for (float v : y_truth->pixels) truth_luminance += v;
    luminance_pixels += y->pixels.size();
    const auto threshold = read_pfm(aux_file(run.directory, frame, "threshold"));
    if (!threshold || threshold->pixels.size() != y->pixels.size()) continue;
    for (std::size_t i = 0; i < y->pixels.size(); ++i) {
      const float t = threshold->pixels[i];
      if (!(t > 0)) continue;
      const double ratio = std::fabs(y->pixels[i] - y_truth->pixels[i]) / t;
      ++threshold_pixels;
      if (ratio > 1.0) ++outliers;
      ratios.push_back(static_cast<float>(ratio));
      // A threshold of a few denormals makes the ratio overflow an int: clamp before converting.
      run.ratio_histogram[static_cast<int>(std::min<double>(ratio_bins - 1, ratio / ratio_bin_width))] += 1;
    }
  }
  if (luma_pixels) {
    run.render_rmse = std::sqrt(luma_error / luma_pixels);
    run.render_psnr = psnr_from_mse(luma_error / luma_pixels);
  }
  if (luminance_pixels && truth_luminance > 0)
    run.luminance_rmse_relative = std::sqrt(luminance_error / luminance_pixels) / (truth_luminance / luminance_pixels);
  if (threshold_pixels) run.outlier_fraction = static_cast<double>(outliers) / threshold_pixels;
  if (!ratios.empty()) {
    const auto percentile = [&](double p) {
      const auto at = ratios.begin() + static_cast<std::ptrdiff_t>(p * static_cast<double>(ratios.size() - 1));
      std::nth_element(ratios.begin(), at, ratios.end());
      return static_cast<double>(*at);
    };
    run.ratio_p50 = percentile(0.50);
    run.ratio_p99 = percentile(0.99);
  }

  // Coded frames, both videos decoded the same way.
  run.frame_coded_psnr.clear();
  if (run.video.empty() || truth.video.empty() || !std::filesystem::exists(run.video) ||
      !std::filesystem::exists(truth.video))
    return;
  const sink::DecodedVideo ours = sink::decode_video(run.video.string());
  const sink::DecodedVideo theirs = sink::decode_video(truth.video.string());
  double coded_error = 0, truth_error = 0;
  std::size_t coded_pixels = 0, truth_pixels = 0;
  const std::size_t count = std::min(ours.frames.size(), theirs.frames.size());
  for (std::size_t f = 0; f < count; ++f) {
    const auto& a = ours.frames[f].y;
    const auto& b = theirs.frames[f].y;
    if (a.size() != b.size()) continue;
    double e = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      const double d = static_cast<double>(a[i]) - b[i];
      e += d * d;
    }
    run.frame_coded_psnr.push_back(psnr_from_mse(e / a.size()));
    if (static_cast<int>(f) < skip_frames) continue;
    coded_error += e;
    coded_pixels += a.size();
    if (f < run.frame_indices.size()) {
      auto truth_luma = truth_luma_by_frame.find(run.frame_indices[f]);
      if (truth_luma != truth_luma_by_frame.end() && truth_luma->second.size() == a.size()) {
        for (std::size_t i = 0; i < a.size(); ++i) {
          const double d = a[i] - truth_luma->second[i];
          truth_error += d * d;
        }
        truth_pixels += a.size();
      }
    }
  }
  if (coded_pixels) {
    run.coded_rmse = std::sqrt(coded_error / coded_pixels);
    run.coded_psnr = psnr_from_mse(coded_error / coded_pixels);
  }
  if (truth_pixels) {
    run.coded_vs_truth_psnr = psnr_from_mse(truth_error / truth_pixels);
    run.coded_vs_truth_rmse = std::sqrt(truth_error / truth_pixels);
  }
}

}  // namespace r2m::app
