#pragma once
// The framework's profile of a run: one record per node execution (node, frame, thread,
// begin, end, cached, counters), frame-level statistics that nodes report, and from them
// the Chrome trace (trace.json, opens in Perfetto), stats.json and the summary table.
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <map>
#include <mutex>
#include <string>
#include <variant>
#include <vector>

#include "graph/node.h"

namespace r2m::graph {

struct ExecutionRecord {
  int node = -1;  // index into Profile::nodes
  int frame = 0;
  int thread = 0;
  std::int64_t begin_ns = 0;  // since the run started
  std::int64_t end_ns = 0;
  // CPU time of the thread that ran the node (with more than one worker, only its own share):
  // beside the wall time it tells work from time the thread was preempted on a loaded machine.
  std::int64_t thread_cpu_ns = 0;
  bool cached = false;
  std::vector<std::pair<std::string, double>> counters;
  double ms() const { return (end_ns - begin_ns) / 1e6; }
};

struct ProfiledNode {
  std::string name;
  std::string type;
  // Predecessors for the critical path: (node, frame delay) per input edge.
  std::vector<std::pair<int, int>> inputs;
};

struct NodeSummary {
  std::string name;
  std::string type;
  int runs = 0;    // executions (cached included)
  int cached = 0;
  double mean_ms = 0, median_ms = 0, p95_ms = 0, total_ms = 0;  // over executions that ran
  double share = 0;  // of the summed work of all nodes
};

struct CriticalPath {
  double work_ms = 0;      // T: summed node time
  double length_ms = 0;    // C: longest dependency chain (data edges, back-edges, frame order)
  double parallelism = 0;  // T / C
  std::vector<std::pair<std::string, int>> chain;  // (node, frame) along the path, first to last
};

class Profile {
 public:
  explicit Profile(std::vector<ProfiledNode> nodes);

  std::int64_t now_ns() const;
  static std::int64_t thread_cpu_now_ns();
  void add(ExecutionRecord record);
  void add_frame_stat(const Context::FrameStat& stat);
  void set_wall_seconds(double seconds) { wall_seconds_ = seconds; }
  // Keep only the records and stats of the last `frames` frames (0: all), for unbounded runs.
  void set_window(int frames) { window_frames_ = frames; }

  const std::vector<ProfiledNode>& nodes() const { return nodes_; }
  std::vector<ExecutionRecord> records() const;
  std::vector<NodeSummary> summarize() const;
  CriticalPath critical_path() const;
  double wall_seconds() const { return wall_seconds_; }

  void write_trace(const std::filesystem::path& path) const;
  void write_stats(const std::filesystem::path& path, const PipelineInfo& info) const;
  std::string summary_table() const;

 private:
  std::vector<ProfiledNode> nodes_;
  std::chrono::steady_clock::time_point start_;
  mutable std::mutex mutex_;
  std::vector<ExecutionRecord> records_;
  std::map<int, std::map<std::string, std::variant<double, std::string>>> frame_stats_;
  double wall_seconds_ = 0;
  int window_frames_ = 0;
  int newest_frame_ = 0;
};

}  // namespace r2m::graph
