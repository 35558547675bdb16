#pragma once
// `r2m compare PIPELINE... [--groundtruth G] [--qscale 2,16,48]`: runs every pipeline at every
// qscale in this process, runs the ground truth (brute_force, coded with the same encoder
// settings) at each qscale, measures each run against it and writes the table and a
// self-contained report.html.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "app/compare/measurement.h"

namespace r2m::app {

struct CompareOptions {
  std::vector<std::filesystem::path> pipelines;
  std::optional<std::filesystem::path> groundtruth;  // default: <scene>-groundtruth.yaml beside the first
  // The unbiased (path-traced) reference the renderer's true error is measured against, or
  // "none"; default: <scene>-pathtraced.yaml beside the first pipeline when there is one.
  std::optional<std::string> reference;
  std::vector<int> qscales;                          // empty: each pipeline's own encoder settings
  std::optional<int> frames;
  std::string resolution;
  // [PIPELINE:]node.parameter=value: unscoped, to every run, the ground truth too; scoped, to
  // the runs of the pipeline file with that stem or path.
  std::vector<std::string> sets;
  std::filesystem::path out = "out/compare";
  int threads = 0;
  std::string format = "table";  // table, csv, md
  bool quiet = false;
};

struct Comparison {
  std::vector<RunMeasurement> runs;    // pipeline-major, then qscale
  std::vector<RunMeasurement> truths;  // one per qscale
  std::optional<RunMeasurement> reference;  // the path-traced run, once (its encoder is not measured)
  int reference_samples = 0;                // paths per pixel per frame it ran with
  std::filesystem::path report;
};

// <dir>/<scene>-groundtruth.yaml for <dir>/<scene>[-variant].yaml, trying the longest
// prefix first; throws graph::PipelineError (an invalid command line) when none exists.
std::filesystem::path default_groundtruth(const std::filesystem::path& pipeline);

// <dir>/<scene>-pathtraced.yaml beside the pipeline as default_groundtruth finds the ground
// truth, nullopt when there is none.
std::optional<std::filesystem::path> default_reference(const std::filesystem::path& pipeline);

// Paths per pixel per frame for the path-traced reference at this many pixels (see compare.cpp).
int reference_samples_for(long long pixels);

// The encoder instance (mpeg_encode or ffmpeg_encode) of a pipeline file, "" if none.
std::string encoder_instance(const std::filesystem::path& pipeline);

// Runs one pipeline with every dump the measurements read, into `directory`; returns its
// measurement (not yet against a ground truth). Throws on invalid input or a failed run.
RunMeasurement run_and_read(const std::filesystem::path& pipeline, std::optional<int> qscale,
                            const std::vector<std::string>& extra_sets, std::optional<int> frames,
                            const std::string& resolution, int threads, const std::filesystem::path& directory,
                            bool quiet);

Comparison run_comparison(const CompareOptions& options);

std::string format_table(const std::vector<RunMeasurement>& runs);
std::string format_csv(const std::vector<RunMeasurement>& runs);
std::string format_markdown(const std::vector<RunMeasurement>& runs);
// The line under the table naming the path-traced reference, its samples and noise, and the
// ground truth's own true error.
std::string reference_summary(const Comparison& comparison);

int compare_command(const CompareOptions& options);

}  // namespace r2m::app
