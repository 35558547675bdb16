#pragma once
// What `r2m compare` and `r2m bench` measure of one run against its ground truth, read back
// from the run directories (stats.json, the video, frames/*.png, aux/*.pfm), so a directory
// written by any `r2m run --save-frames --dump aux,maps` can be measured.
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "graph/roles.h"

namespace r2m::app {

inline constexpr double not_measured = std::numeric_limits<double>::quiet_NaN();

// Error / threshold histogram (paper Fig. 7a): bins of this width from 0, the last bin
// open-ended.
inline constexpr double ratio_bin_width = 0.1;
inline constexpr int ratio_bins = 30;

struct NodeTiming {
  std::string name;
  std::string type;
  double mean_ms = 0;
  int runs = 0;
  int cached = 0;
  // Per counter: the mean over the frames that reported it, and the sum over all frames.
  std::map<std::string, double> counter_mean;
  std::map<std::string, double> counter_sum;
  std::vector<double> frame_ms;  // per frame in frame order; NaN where the node was cached
};

struct RunMeasurement {
  std::string label;  // "cornell-box q16"
  std::string pipeline;
  std::filesystem::path pipeline_file;
  int qscale = 0;  // the encoder's qscale override, 0 when the pipeline's own
  std::filesystem::path directory;
  std::filesystem::path video;

  // From stats.json.
  int frames = 0;
  double fps = 30;
  double wall_seconds = 0;
  double frame_ms = 0;  // wall time per frame
  double bits = 0;
  double bitrate_kbps = 0;
  std::vector<NodeTiming> nodes;  // in stats.json order (alphabetical)
  std::string shading_node;       // the node reporting mean_cut_size (the indirect light)
  double shading_ms = not_measured;
  double mean_cut_size = not_measured;
  double mean_relative_threshold = not_measured;  // from dct_threshold, else from the threshold PFMs
  double critical_work_ms = 0, critical_length_ms = 0, parallelism = 0;
  std::vector<int> frame_indices;
  std::vector<double> frame_bits;
  std::vector<double> frame_encoder_psnr;  // the encoder's own PSNR against its input
  std::vector<double> frame_cut_size;      // NaN where not reported
  std::vector<double> frame_relative_threshold;

  // Against the ground truth (not_measured when its files are missing).
  double render_rmse = not_measured;  // luma code values (16..235) of the displayed frames
  double render_psnr = not_measured;  // dB, peak 255
  double luminance_rmse_relative = not_measured;  // linear luminance RMSE / mean ground-truth luminance
  double coded_rmse = not_measured;   // decoded luma against the decoded ground truth
  double coded_psnr = not_measured;
  double coded_vs_truth_psnr = not_measured;  // decoded luma against the uncoded ground truth
  double coded_vs_truth_rmse = not_measured;
  double outlier_fraction = not_measured;     // |Y - Y_truth| > threshold, over pixels with a threshold
  // Percentiles of |Y - Y_truth| / threshold over the same pixels: how much of its budget a
  // pixel spends (a rule that hoards its budget has a small p99 as surely as one that
  // overspends has outliers).
  double ratio_p50 = not_measured, ratio_p99 = not_measured;
  std::vector<double> frame_render_psnr;
  std::vector<double> frame_coded_psnr;
  std::vector<double> ratio_histogram;  // ratio_bins counts of |Y - Y_truth| / threshold

  // Against the path-traced reference (measure_against_reference), the renderer's true error:
  // (Y - Y_ref) / Y_ref of both luminances blurred, magnitude percentiles and maximum, and the
  // mean (the lit pixels' summed luminance against the reference's, signed). not_measured
  // without a reference.
  double true_error_p50 = not_measured, true_error_p99 = not_measured, true_error_max = not_measured;
  double true_error_mean = not_measured;
  // The reference's own noise under the same blur: percentiles of its standard deviation over its
  // luminance, from the path tracer's per-pixel variance.
  double reference_noise_p50 = not_measured, reference_noise_p99 = not_measured;

  const NodeTiming* node(const std::string& name) const;
  const NodeTiming* node_of_type(const std::string& type) const;
  // The nodes whose type (as the registry describes it) has this role.
  std::vector<const NodeTiming*> nodes_with_role(graph::Role role) const;
};

// Reads a run directory's stats.json (and the threshold PFMs when dct_threshold gave no
// mean relative threshold). Throws std::runtime_error when stats.json is missing.
RunMeasurement read_run(const std::filesystem::path& directory, const std::filesystem::path& video);

// Fills the ground-truth fields of `run` from the files of both directories, leaving out of
// the aggregates the first `skip_frames` frames (those a coupled pipeline renders before any
// threshold map reaches it).
void measure_against(RunMeasurement& run, const RunMeasurement& truth, int skip_frames = 0);

// The renderer's true error is measured against an unbiased reference after a Gaussian blur of
// both luminances (sigma in pixels), so that neither the reference's sampling noise nor edge
// aliasing counts as error; pixels whose blurred reference luminance is below lit_share of its
// mean are left out (a relative difference of nothing says nothing).
inline constexpr double reference_blur_sigma = 1.5;
inline constexpr double lit_share = 1e-3;

// Separable Gaussian of `sigma` pixels (radius ceil(3 sigma)), clamped at the border with the
// weights renormalised over the pixels inside; sigma 0 copies. blur_variance gives the variance
// of that blur of independent pixels of the given variances: the sum of the squared weights.
std::vector<double> gaussian_blur(const std::vector<float>& values, int width, int height, double sigma);
std::vector<double> blur_variance(const std::vector<float>& variance, int width, int height, double sigma);

struct RelativeErrorMap {
  int width = 0, height = 0;
  std::vector<double> error;  // (Y - Y_ref) / Y_ref of the blurred luminances; NaN where not lit
  double image_sum = 0, reference_sum = 0;  // blurred luminance summed over the lit pixels
};
RelativeErrorMap relative_error_map(const std::vector<float>& image, const std::vector<float>& reference, int width,
                                    int height, double sigma = reference_blur_sigma);

struct RelativeErrorSummary {
  std::size_t pixels = 0;  // lit, over every frame
  double p50 = not_measured, p99 = not_measured, max = not_measured;  // of |error|
  double mean = not_measured;      // summed luminance / the reference's - 1
  double brighter = not_measured;  // share of pixels more than 20 % too bright
  double darker = not_measured;    // more than 20 % too dark
};
// Every frame's lit pixels pooled.
RelativeErrorSummary summarise_relative_errors(const std::vector<RelativeErrorMap>& frames);

// Per lit pixel, the blurred reference's standard deviation over its blurred luminance.
std::vector<double> relative_noise(const std::vector<float>& reference, const std::vector<float>& variance, int width,
                                   int height, double sigma = reference_blur_sigma);

// The q-quantile (0..1) of values sorted ascending: the element at ceil(q n) - 1; NaN when empty.
double sorted_quantile(const std::vector<double>& sorted, double q);

// Fills the true-error fields of `run` from its and the reference's aux luminance (and the
// reference's aux variance), leaving out the first `skip_frames` frames.
void measure_against_reference(RunMeasurement& run, const RunMeasurement& reference, int skip_frames = 0);

// The blurred relative error map of one frame of `run` against `reference`, nullopt when either
// has no luminance dump for it.
std::optional<RelativeErrorMap> true_error_map(const RunMeasurement& run, const RunMeasurement& reference, int frame);

// Mean of the finite values from position `skip` on; NaN when there are none.
double mean_from(const std::vector<double>& values, std::size_t skip);

double psnr_from_mse(double mean_squared_error);

// folder/NNNN<suffix> for the frame, or for the latest earlier frame that has one: an older
// r2m wrote no dumps of the frames it skipped as cached (their outputs reused), and there the
// earlier dump is the frame's.
std::filesystem::path dump_file(const std::filesystem::path& folder, int frame, const std::string& suffix);  // peak 255, capped at 100 dB

}  // namespace r2m::app
