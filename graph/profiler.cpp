#include "graph/profiler.h"

#include <time.h>

#include <algorithm>
#include <fstream>
#include <map>
#include <set>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace r2m::graph {

Profile::Profile(std::vector<ProfiledNode> nodes) : nodes_(std::move(nodes)), start_(std::chrono::steady_clock::now()) {}

std::int64_t Profile::thread_cpu_now_ns() {
  timespec now{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &now);
  return static_cast<std::int64_t>(now.tv_sec) * 1000000000 + now.tv_nsec;
}

std::int64_t Profile::now_ns() const {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - start_).count();
}

void Profile::add(ExecutionRecord record) {
  std::lock_guard lock(mutex_);
  newest_frame_ = std::max(newest_frame_, record.frame);
  records_.push_back(std::move(record));
  // Trimmed in batches of a window, so the cost per record stays constant.
  if (window_frames_ > 0 && records_.front().frame < newest_frame_ - 2 * window_frames_) {
    const int oldest_kept = newest_frame_ - window_frames_;
    std::erase_if(records_, [&](const ExecutionRecord& r) { return r.frame < oldest_kept; });
    frame_stats_.erase(frame_stats_.begin(), frame_stats_.lower_bound(oldest_kept));
  }
}

void Profile::add_frame_stat(const Context::FrameStat& stat) {
  std::lock_guard lock(mutex_);
  frame_stats_[stat.frame][stat.name] = stat.value;
}

std::vector<ExecutionRecord> Profile::records() const {
  std::lock_guard lock(mutex_);
  std::vector<ExecutionRecord> sorted = records_;
  std::sort(sorted.begin(), sorted.end(), [](const ExecutionRecord& a, const ExecutionRecord& b) {
    return std::tie(a.frame, a.node) < std::tie(b.frame, b.node);
  });
  return sorted;
}

namespace {
double percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  // Nearest-rank on the sorted sample.
  const std::size_t rank = static_cast<std::size_t>(std::ceil(p * values.size()));
  return values[std::clamp<std::size_t>(rank, 1, values.size()) - 1];
}
}  // namespace

std::vector<NodeSummary> Profile::summarize() const {
  const std::vector<ExecutionRecord> all = records();
  std::vector<NodeSummary> summaries(nodes_.size());
  std::vector<std::vector<double>> times(nodes_.size());
  double total = 0;
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    summaries[i].name = nodes_[i].name;
    summaries[i].type = nodes_[i].type;
  }
  for (const ExecutionRecord& r : all) {
    NodeSummary& s = summaries[r.node];
    ++s.runs;
    if (r.cached) {
      ++s.cached;
    } else {
      times[r.node].push_back(r.ms());
    }
    s.total_ms += r.ms();
    total += r.ms();
  }
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    NodeSummary& s = summaries[i];
    const auto& t = times[i];
    if (!t.empty()) {
      double sum = 0;
      for (double v : t) sum += v;
      s.mean_ms = sum / t.size();
      s.median_ms = percentile(t, 0.5);
      s.p95_ms = percentile(t, 0.95);
    }
    s.share = total > 0 ? s.total_ms / total : 0;
  }
  return summaries;
}

CriticalPath Profile::critical_path() const {
  const std::vector<ExecutionRecord> all = records();
  const int n = static_cast<int>(nodes_.size());
  // Node order within a frame: topological over the undelayed edges.
  std::vector<int> in_degree(n, 0);
  std::vector<std::vector<int>> successors(n);
  for (int k = 0; k < n; ++k)
    for (auto [source, delay] : nodes_[k].inputs)
      if (delay == 0) {
        successors[source].push_back(k);
        ++in_degree[k];
      }
  std::vector<int> order;
  std::set<int> ready;
  for (int k = 0; k < n; ++k)
    if (in_degree[k] == 0) ready.insert(k);
  while (!ready.empty()) {
    const int k = *ready.begin();
    ready.erase(ready.begin());
    order.push_back(k);
    for (int s : successors[k])
      if (--in_degree[s] == 0) ready.insert(s);
  }
  std::map<std::pair<int, int>, double> duration;  // (frame, node) -> ms
  std::set<int> frames;
  CriticalPath path;
  for (const ExecutionRecord& r : all) {
    duration[{r.frame, r.node}] = r.ms();
    frames.insert(r.frame);
    path.work_ms += r.ms();
  }
  std::map<std::pair<int, int>, double> finish;
  std::map<std::pair<int, int>, std::pair<int, int>> via;
  std::pair<int, int> end{-1, -1};
  for (int frame : frames)
    for (int k : order) {
      auto it = duration.find({frame, k});
      if (it == duration.end()) continue;
      double start = 0;
      std::pair<int, int> best{-1, -1};
      auto consider = [&](int f, int node) {
        auto p = finish.find({f, node});
        if (p != finish.end() && p->second > start) {
          start = p->second;
          best = {f, node};
        }
      };
      consider(frame - 1, k);  // a node runs its frames one after another
      for (auto [source, delay] : nodes_[k].inputs) consider(frame - delay, source);
      finish[{frame, k}] = start + it->second;
      via[{frame, k}] = best;
      if (end.first < 0 || finish[{frame, k}] > finish[end]) end = {frame, k};
    }
  if (end.first >= 0) {
    path.length_ms = finish[end];
    for (std::pair<int, int> at = end; at.second >= 0; at = via.at(at)) path.chain.emplace_back(nodes_[at.second].name, at.first);
    std::reverse(path.chain.begin(), path.chain.end());
  }
  path.parallelism = path.length_ms > 0 ? path.work_ms / path.length_ms : 0;
  return path;
}

void Profile::write_trace(const std::filesystem::path& path) const {
  using nlohmann::json;
  json events = json::array();
  std::set<int> threads;
  for (const ExecutionRecord& r : records()) {
    json args = {{"frame", r.frame}, {"cached", r.cached}, {"cpu_ms", r.thread_cpu_ns / 1e6}};
    for (const auto& [name, value] : r.counters) args[name] = value;
    events.push_back({{"name", nodes_[r.node].name},
                      {"cat", nodes_[r.node].type},
                      {"ph", "X"},
                      {"ts", r.begin_ns / 1000.0},
                      {"dur", std::max<double>(0.001, (r.end_ns - r.begin_ns) / 1000.0)},
                      {"pid", 1},
                      {"tid", r.thread},
                      {"args", args}});
    threads.insert(r.thread);
  }
  events.push_back({{"name", "process_name"}, {"ph", "M"}, {"pid", 1}, {"args", {{"name", "r2m run"}}}});
  for (int t : threads)
    events.push_back({{"name", "thread_name"}, {"ph", "M"}, {"pid", 1}, {"tid", t},
                      {"args", {{"name", fmt::format("worker {}", t)}}}});
  // The run's start on the machine's monotonic clock, which lines up the traces of the
  // processes of a distributed run on one machine.
  const double start_us =
      std::chrono::duration<double, std::micro>(start_.time_since_epoch()).count();
  std::ofstream out(path);
  out << json{{"traceEvents", events}, {"displayTimeUnit", "ms"}, {"otherData", {{"steady_clock_start_us", start_us}}}}
             .dump()
      << "\n";
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

void Profile::write_stats(const std::filesystem::path& path, const PipelineInfo& info) const {
  using nlohmann::json;
  json stats;
  stats["pipeline"] = info.name;
  std::filesystem::path scene = info.scene_file;
  if (!scene.empty()) {
    std::error_code ec;
    const auto relative = std::filesystem::relative(scene, std::filesystem::current_path(), ec);
    if (!ec && !relative.empty()) scene = relative;
  }
  stats["scene"] = scene.string();
  stats["resolution"] = {info.width, info.height};
  stats["fps"] = info.fps;
  stats["wall_s"] = wall_seconds_;

  const std::vector<ExecutionRecord> all = records();
  std::map<int, json> frames;
  for (const ExecutionRecord& r : all) {
    json& frame = frames[r.frame];
    json node = {{"type", nodes_[r.node].type}, {"ms", r.ms()}, {"cpu_ms", r.thread_cpu_ns / 1e6}, {"cached", r.cached}};
    json counters = json::object();
    for (const auto& [name, value] : r.counters) counters[name] = value;
    node["counters"] = counters;
    frame["nodes"][nodes_[r.node].name] = node;
  }
  std::map<int, std::map<std::string, std::variant<double, std::string>>> stats_by_frame;
  {
    std::lock_guard lock(mutex_);
    stats_by_frame = frame_stats_;
  }
  json frame_list = json::array();
  for (auto& [index, frame] : frames) {
    json entry = {{"index", index}};
    if (auto it = stats_by_frame.find(index); it != stats_by_frame.end())
      for (const auto& [name, value] : it->second)
        std::visit([&, &name = name](const auto& v) { entry[name] = v; }, value);
    entry["nodes"] = frame["nodes"];
    frame_list.push_back(entry);
  }
  stats["frame_count"] = frame_list.size();
  stats["frames"] = frame_list;

  json summary = json::object();
  for (const NodeSummary& s : summarize())
    summary[s.name] = {{"type", s.type},     {"runs", s.runs},       {"cached", s.cached}, {"mean_ms", s.mean_ms},
                       {"median_ms", s.median_ms}, {"p95_ms", s.p95_ms}, {"share", s.share}};
  stats["nodes"] = summary;
  const CriticalPath critical = critical_path();
  stats["critical_path"] = {
      {"work_ms", critical.work_ms}, {"length_ms", critical.length_ms}, {"parallelism", critical.parallelism}};
  std::ofstream out(path);
  out << stats.dump(2) << "\n";
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

std::string Profile::summary_table() const {
  std::string text = fmt::format("{:<14} {:<20} {:>5} {:>6} {:>9} {:>9} {:>9} {:>6}\n", "node", "type", "runs",
                                 "cached", "mean ms", "median", "p95", "share");
  for (const NodeSummary& s : summarize())
    text += fmt::format("{:<14} {:<20} {:>5} {:>6} {:>9.2f} {:>9.2f} {:>9.2f} {:>5.1f}%\n", s.name, s.type, s.runs,
                        s.cached, s.mean_ms, s.median_ms, s.p95_ms, 100.0 * s.share);
  const CriticalPath critical = critical_path();
  text += fmt::format("work T = {:.1f} ms, critical path C = {:.1f} ms, parallelism T/C = {:.2f}\n", critical.work_ms,
                      critical.length_ms, critical.parallelism);
  std::map<std::string, int> on_path;
  for (const auto& [node, frame] : critical.chain) ++on_path[node];
  std::vector<std::pair<int, std::string>> ranked;
  for (const auto& [node, count] : on_path) ranked.emplace_back(count, node);
  std::sort(ranked.rbegin(), ranked.rend());
  std::string chain;
  for (std::size_t i = 0; i < ranked.size() && i < 4; ++i)
    chain += fmt::format("{}{} ({}x)", i ? ", " : "", ranked[i].second, ranked[i].first);
  if (!chain.empty()) text += "critical path through: " + chain + "\n";
  return text;
}

}  // namespace r2m::graph
