#pragma once
// Loading and running one pipeline the way `r2m run` does, as a function that `run`,
// `compare` and `bench` share: compare runs many pipelines in this process, and bench runs
// each configuration as a child `r2m run` so that its peak memory is its own.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "graph/cluster.h"
#include "graph/pipeline.h"

namespace r2m::app {

inline constexpr int exit_invalid = 2;  // invalid pipeline, scene or command line
inline constexpr int exit_failed = 1;   // a run failed

struct LoadRequest {
  std::filesystem::path file;
  std::vector<std::string> sets;     // "node.parameter=value"
  std::optional<int> frames;         // render only this many frames from the first
  std::string resolution;            // "WxH" or empty
  std::optional<int> frames_in_flight;  // overrides max_frames_in_flight
};

// What `--resolution` accepts: the encoders code whole macroblocks, and 8192 bounds the
// buffers a typo could ask for.
inline constexpr const char* resolution_range = "WxH, multiples of 16 between 16 and 8192";
struct Resolution {
  int width = 0;
  int height = 0;
};
// "WxH" within resolution_range, or nullopt.
std::optional<Resolution> parse_resolution(const std::string& text);

// An invalid command line, thrown as the loader throws an invalid pipeline, so that every verb
// exits with exit_invalid for it.
graph::PipelineError command_line_error(const std::string& message);

// Parse, create, apply parameters, link, validate (stages 1-5); throws graph::PipelineError.
graph::Pipeline load_pipeline(const LoadRequest& request);

struct RunRequest {
  LoadRequest load;
  std::optional<std::filesystem::path> out;  // default out/<pipeline>
  int threads = 0;
  bool save_frames = false;
  std::vector<std::string> dumps;  // "aux", "maps"
  bool quiet = false;
  // A distributed run (mpirun): process 0 writes the run directory; the others render their
  // bands, run the rest of the pipeline as process 0 does, and write into a scratch folder
  // removed at the end.
  graph::Cluster* cluster = nullptr;
  bool balance_by_cost = true;  // bands by the previous frames' measured cost, or equal
};

struct RunOutcome {
  int exit_code = 0;  // 0, or exit_failed when a node failed
  std::filesystem::path directory;
  std::filesystem::path video;  // the mux node's file, empty when the pipeline has none
  std::string failure;          // the formatted node failure, when there was one
  double wall_seconds = 0;
  int frames_completed = 0;
};

// Loads, instantiates and runs; writes stats.json and trace.json into the run directory.
// Throws graph::PipelineError for invalid input; a node failure is reported in the outcome
// (and printed unless quiet) rather than thrown, as `r2m run` exits 1 for it.
RunOutcome run_pipeline_request(const RunRequest& request);

// The instance name of the first node with this role ("encode" for the encoder), or "" when
// the pipeline has none. Reads the file and resolves its node types only (no parameters, no
// scene).
std::string find_instance_with_role(const std::filesystem::path& file, graph::Role role);
// The scene file the pipeline names, resolved against the file's folder ("" when none).
std::filesystem::path scene_of(const std::filesystem::path& file);
// Every node instance's name, in the file's order (parses the file only).
std::vector<std::string> instance_names(const std::filesystem::path& file);

}  // namespace r2m::app
