#include "app/compare/pipeline_run.h"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cstdio>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "graph/executor.h"
#include "graph/output_files.h"
#include "nodes/all_nodes.h"

namespace r2m::app {
namespace {

class ProgressLine {
 public:
  explicit ProgressLine(bool quiet) : quiet_(quiet), terminal_(isatty(fileno(stderr)) != 0) {}
  void update(int done, int total) {
    if (quiet_) return;
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    const double fps = seconds > 0 ? done / seconds : 0;
    const double eta = fps > 0 ? (total - done) / fps : 0;
    const std::string line = fmt::format("frame {}/{}  {:.1f} fps  eta {:.0f} s", done, total, fps, eta);
    if (terminal_) {
      fmt::print(stderr, "\r{:<60}", line);
      if (done == total) fmt::print(stderr, "\n");
    } else if (done == total || done % std::max(1, total / 10) == 0) {
      fmt::print(stderr, "{}\n", line);
    }
  }

 private:
  bool quiet_;
  bool terminal_;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

// What a distributed run exchanged, for bench/: the totals over all processes.
void write_distribution(const std::filesystem::path& path, const graph::Cluster& cluster,
                        const graph::ExchangeTotals& totals, const graph::RunResult& result, bool balance_by_cost) {
  const int frames = std::max(1, result.frames_completed);
  std::FILE* file = std::fopen(path.string().c_str(), "w");
  if (!file) throw std::runtime_error("cannot write " + path.string());
  fmt::print(file,
             "{{\n  \"processes\": {},\n  \"balance\": \"{}\",\n  \"frames\": {},\n  \"wall_seconds\": {},\n"
             "  \"bytes_sent\": {},\n  \"bytes_received\": {},\n  \"exchanges\": {},\n"
             "  \"bytes_sent_per_frame\": {}\n}}\n",
             cluster.size(), balance_by_cost ? "cost" : "equal", result.frames_completed,
             result.profile->wall_seconds(), totals.bytes_sent, totals.bytes_received, totals.exchanges,
             totals.bytes_sent / frames);
  std::fclose(file);
}

}  // namespace

graph::PipelineError command_line_error(const std::string& message) {
  graph::Diagnostics diagnostics;
  diagnostics.error({"<command line>", 0, 0}, message);
  return graph::PipelineError(std::move(diagnostics));
}

std::optional<Resolution> parse_resolution(const std::string& text) {
  const std::size_t x = text.find('x');
  if (x == std::string::npos) return std::nullopt;
  auto dimension = [](std::string_view digits) -> std::optional<int> {
    int value = 0;
    const auto [end, error] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
    if (error != std::errc() || end != digits.data() + digits.size()) return std::nullopt;
    if (value < 16 || value > 8192 || value % 16 != 0) return std::nullopt;
    return value;
  };
  const std::string_view all(text);
  const std::optional<int> width = dimension(all.substr(0, x)), height = dimension(all.substr(x + 1));
  if (!width || !height) return std::nullopt;
  return Resolution{*width, *height};
}

graph::Pipeline load_pipeline(const LoadRequest& request) {
  graph::PipelineLoader loader(nodes::registry());
  graph::Diagnostics diagnostics;
  graph::Pipeline pipeline = loader.parse_file(request.file, diagnostics);
  if (request.frames) pipeline.info.last_frame = pipeline.info.first_frame + *request.frames - 1;
  if (request.frames_in_flight) {
    if (*request.frames_in_flight < 1 || *request.frames_in_flight > 64)
      diagnostics.error({"<command line>", 0, 0},
                        fmt::format("--frames-in-flight {}: expects 1..64", *request.frames_in_flight));
    pipeline.info.max_frames_in_flight = *request.frames_in_flight;
  }
  if (!request.resolution.empty()) {
    if (const std::optional<Resolution> resolution = parse_resolution(request.resolution)) {
      pipeline.info.width = resolution->width;
      pipeline.info.height = resolution->height;
    } else {
      diagnostics.error({"<command line>", 0, 0},
                        fmt::format("--resolution {}: expects {}", request.resolution, resolution_range));
    }
  }
  std::vector<graph::ParameterOverride> overrides;
  for (const std::string& text : request.sets) {
    try {
      overrides.push_back(graph::ParameterOverride::parse(text));
    } catch (const std::invalid_argument& e) {
      diagnostics.error({"<command line>", 0, 0}, e.what());
    }
  }
  loader.create(pipeline, diagnostics);
  loader.apply_parameters(pipeline, overrides, diagnostics);
  loader.link(pipeline, diagnostics);
  loader.validate(pipeline, diagnostics);
  if (!diagnostics.empty()) throw graph::PipelineError(std::move(diagnostics));
  return pipeline;
}

RunOutcome run_pipeline_request(const RunRequest& request) {
  graph::Pipeline pipeline = load_pipeline(request.load);
  graph::DumpOptions dump_options;
  dump_options.save_frames = request.save_frames;
  for (const std::string& d : request.dumps) {
    if (d == "aux")
      dump_options.aux = true;
    else if (d == "maps")
      dump_options.maps = true;
    else
      throw command_line_error(fmt::format("--dump takes aux or maps, not '{}'", d));
  }
  RunOutcome outcome;
  outcome.directory = request.out.value_or(std::filesystem::path("out") / pipeline.info.name);
  graph::Cluster* cluster = request.cluster && request.cluster->size() > 1 ? request.cluster : nullptr;
  const bool writes = cluster == nullptr || cluster->rank() == 0;
  const bool quiet = request.quiet || !writes;
  std::filesystem::path scratch;
  if (!writes) {
    scratch = std::filesystem::temp_directory_path() / fmt::format("r2m-rank{}-{}", cluster->rank(), getpid());
    outcome.directory = scratch;
    dump_options = {};
  }
  graph::OutputFiles files(outcome.directory, dump_options);
  {
    graph::PipelineLoader loader(nodes::registry());
    graph::Diagnostics diagnostics;
    loader.instantiate(pipeline, &files, diagnostics);
    if (!diagnostics.empty()) throw graph::PipelineError(std::move(diagnostics));
  }
  for (const graph::NodeInstance& node : pipeline.nodes) {
    if (node.pruned || node.type != "mux" || !node.setup.parameters.contains("path")) continue;
    std::filesystem::path video = node.setup.parameters.string("path");
    outcome.video = video.is_relative() ? outcome.directory / video : video;
    break;
  }
  if (!quiet) {
    for (const std::string& note : pipeline.notes) spdlog::info("{}", note);
    fmt::print(stderr, "rendering {} frames of '{}' at {}x{} into {}{}\n", pipeline.info.frame_count(),
               pipeline.info.name, pipeline.info.width, pipeline.info.height, outcome.directory.string(),
               cluster ? fmt::format(" on {} processes", cluster->size()) : "");
  }

  ProgressLine progress(quiet);
  graph::RunOptions options;
  options.threads = request.threads;
  options.on_frame_done = [&](int done, int total) { progress.update(done, total); };
  options.cluster = cluster;
  options.balance_by_cost = request.balance_by_cost;
  graph::RunResult result = graph::run_pipeline(pipeline, options);
  if (cluster && result.failure) cluster->mark_failed();
  // Collective, so only on success: after a failure the other processes may be gone.
  const graph::ExchangeTotals exchanged = cluster && !result.failure ? cluster->totals_of_all() : graph::ExchangeTotals{};
  if (!writes) {
    std::error_code ignored;
    std::filesystem::remove_all(scratch, ignored);
    // Each process's own profile beside rank 0's, for reading where the others waited.
    const std::filesystem::path own =
        request.out.value_or(std::filesystem::path("out") / pipeline.info.name) / fmt::format("rank{}", cluster->rank());
    std::filesystem::create_directories(own, ignored);
    if (!ignored) {
      result.profile->write_trace(own / "trace.json");
      result.profile->write_stats(own / "stats.json", pipeline.info);
    }
    outcome.exit_code = result.failure ? exit_failed : 0;
    if (result.failure) fmt::print(stderr, "r2m: process {}: error: {}\n", cluster->rank(), result.failure->format());
    return outcome;
  }

  result.profile->write_trace(outcome.directory / "trace.json");
  result.profile->write_stats(outcome.directory / "stats.json", pipeline.info);
  outcome.wall_seconds = result.profile->wall_seconds();
  outcome.frames_completed = result.frames_completed;
  if (cluster && !result.failure) write_distribution(outcome.directory / "distributed.json", *cluster, exchanged, result, request.balance_by_cost);
  if (!request.quiet) {
    fmt::print("{}", result.profile->summary_table());
    fmt::print("wall {:.2f} s for {} frames ({:.1f} frames/s); stats.json and trace.json in {}\n",
               outcome.wall_seconds, result.frames_completed,
               result.frames_completed / std::max(1e-9, outcome.wall_seconds), outcome.directory.string());
  }
  if (result.failure) {
    outcome.failure = result.failure->format();
    outcome.exit_code = exit_failed;
    fmt::print(stderr, "r2m: error: {}\n", outcome.failure);
  }
  return outcome;
}

namespace {

graph::Pipeline parse_only(const std::filesystem::path& file) {
  graph::PipelineLoader loader(nodes::registry());
  graph::Diagnostics diagnostics;
  graph::Pipeline pipeline = loader.parse_file(file, diagnostics);
  if (!diagnostics.empty()) throw graph::PipelineError(std::move(diagnostics));
  return pipeline;
}

}  // namespace

std::string find_instance_with_role(const std::filesystem::path& file, graph::Role role) {
  graph::Pipeline pipeline = parse_only(file);
  graph::PipelineLoader loader(nodes::registry());
  graph::Diagnostics diagnostics;
  loader.create(pipeline, diagnostics);
  if (!diagnostics.empty()) throw graph::PipelineError(std::move(diagnostics));
  for (const graph::NodeInstance& node : pipeline.nodes)
    if (node.descriptor->has_role(role)) return node.name;
  return "";
}

std::filesystem::path scene_of(const std::filesystem::path& file) { return parse_only(file).info.scene_file; }

std::vector<std::string> instance_names(const std::filesystem::path& file) {
  std::vector<std::string> names;
  for (const graph::NodeInstance& node : parse_only(file).nodes) names.push_back(node.name);
  return names;
}

}  // namespace r2m::app
