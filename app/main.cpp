// r2m: the command-line program. Verbs: run, compare, bench, validate, nodes, graph, serve (and,
// through the ./r2m script, test). Exit codes: 0 success, 1 a run failed, 2 invalid pipeline, scene or
// command line.

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <set>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include "app/compare/bench.h"
#include "app/compare/compare.h"
#include "app/compare/pipeline_run.h"
#include "app/option_checks.h"
#include "app/serve/server.h"
#include "graph/pipeline.h"
#include "nodes/all_nodes.h"
#ifdef R2M_MPI
#include "app/distributed/mpi_cluster.h"
#endif

namespace {

using namespace r2m;

using app::exit_failed;
using app::exit_invalid;
using app::LoadRequest;

graph::Pipeline load(const LoadRequest& request) { return app::load_pipeline(request); }

std::string parameter_range(const graph::ParamSpec& p) {
  if (p.kind == graph::ParamKind::choice) {
    std::string choices;
    for (std::string_view c : p.choices) choices += fmt::format("{}{}", choices.empty() ? "" : "|", c);
    return choices;
  }
  if (std::isinf(p.min) && std::isinf(p.max)) return "";
  return fmt::format("{}..{}", p.min, p.max);
}

// A Markdown table cell: an unescaped | would end the cell and break the row.
std::string markdown_cell(std::string_view text) {
  std::string cell;
  for (char c : text) cell += c == '|' ? std::string("\\|") : std::string(1, c);
  return cell;
}

std::string_view dump_kind_name(graph::DumpKind kind) {
  switch (kind) {
    case graph::DumpKind::aux: return "--dump aux";
    case graph::DumpKind::map: return "--dump maps";
    case graph::DumpKind::frame: return "--save-frames";
  }
  return "";
}

std::string role_list(const graph::NodeDescriptor& d, std::string_view quote) {
  std::string roles;
  for (graph::Role role : d.roles)
    roles += fmt::format("{}{}{}{}", roles.empty() ? "" : ", ", quote, graph::to_string(role), quote);
  return roles;
}

void print_catalogue(const std::string& only, bool markdown) {
  for (const graph::NodeDescriptor* d : nodes::registry().all()) {
    if (!only.empty() && d->type_name != only) continue;
    if (markdown) {
      fmt::print("### `{}`\n\n{}{}\n\n", d->type_name, d->doc, d->side_effect ? " *(sink)*" : "");
      if (!d->roles.empty()) fmt::print("Roles: {}.\n\n", role_list(*d, "`"));
      for (const auto& dump : d->dumps)
        fmt::print("- dump `{}` (`{}`): {}\n", dump.name, dump_kind_name(dump.kind), dump.doc);
      if (!d->dumps.empty()) fmt::print("\n");
      fmt::print("| port | direction | type | doc |\n|---|---|---|---|\n");
      for (const auto& p : d->inputs)
        fmt::print("| `{}` | in{} | {} | {} |\n", p.name, p.accepts_delayed ? " (back-edge)" : p.optional ? " (optional)" : "",
                   p.type->name, markdown_cell(p.doc));
      for (const auto& p : d->outputs)
        fmt::print("| `{}` | out | {} | {} |\n", p.name, p.type->name, markdown_cell(p.doc));
      if (!d->parameters.empty()) {
        fmt::print("\n| parameter | kind | default | range | doc |\n|---|---|---|---|---|\n");
        for (const auto& p : d->parameters)
          fmt::print("| `{}` | {} | `{}` | {} | {}{} |\n", p.name, graph::to_string(p.kind), p.default_value,
                     markdown_cell(parameter_range(p)), markdown_cell(p.doc), p.schedulable ? " (schedulable)" : "");
      }
      fmt::print("\n");
    } else {
      fmt::print("{}{}\n  {}\n", d->type_name, d->side_effect ? "  [sink]" : "", d->doc);
      if (!d->roles.empty()) fmt::print("  roles {}\n", role_list(*d, ""));
      for (const auto& dump : d->dumps)
        fmt::print("  dump {:<18} {:<16} {}\n", dump.name, dump_kind_name(dump.kind), dump.doc);
      for (const auto& p : d->inputs)
        fmt::print("  in   {:<18} {:<16} {}{}\n", p.name, p.type->name, p.doc,
                   p.accepts_delayed ? fmt::format(" [back-edge; frame 0: {}]", p.initial_doc)
                   : p.optional      ? " [optional]"
                                     : "");
      for (const auto& p : d->outputs) fmt::print("  out  {:<18} {:<16} {}\n", p.name, p.type->name, p.doc);
      for (const auto& p : d->parameters)
        fmt::print("  par  {:<18} {:<9} default {:<10} {:<14} {}\n", p.name, graph::to_string(p.kind), p.default_value,
                   parameter_range(p), p.doc);
      fmt::print("\n");
    }
  }
}

void print_dot(const graph::Pipeline& pipeline) {
  fmt::print("digraph \"{}\" {{\n  rankdir=LR;\n  node [shape=box, fontname=\"Helvetica\"];\n", pipeline.info.name);
  for (const auto& n : pipeline.nodes)
    fmt::print("  \"{}\" [label=\"{}\\n({})\"{}];\n", n.name, n.name, n.type,
               n.descriptor && n.descriptor->side_effect ? ", style=bold" : "");
  for (const auto& e : pipeline.edges) {
    std::string type = e.from.port_index >= 0 ? std::string(pipeline.nodes[e.from.node].descriptor->outputs[e.from.port_index].type->name) : "";
    fmt::print("  \"{}\" -> \"{}\" [label=\"{}\\n{} -> {}\"{}];\n", e.from.instance, e.to.instance, type, e.from.port,
               e.to.port, e.delay ? ", style=dashed, constraint=false" : "");
  }
  fmt::print("}}\n");
}

// Started by mpirun: the processes of one distributed run (null: the single-process program).
std::unique_ptr<graph::Cluster> join_cluster(int& argc, char**& argv) {
#ifdef R2M_MPI
  return distributed::MpiCluster::join_if_launched(argc, argv);
#else
  const char* processes = std::getenv("OMPI_COMM_WORLD_SIZE");
  if (processes && std::atoi(processes) > 1)
    throw std::runtime_error("this r2m was built without MPI (install libopenmpi-dev and rebuild): under mpirun every "
                             "process would render the whole run into the same files");
  return nullptr;
#endif
}

}  // namespace

int main(int argc, char** argv) {
  std::unique_ptr<graph::Cluster> cluster;
  try {
    cluster = join_cluster(argc, argv);
    // The other processes load and run what process 0 does: their notes would only repeat its own.
    if (cluster && cluster->rank() > 0) spdlog::set_level(spdlog::level::warn);
  } catch (const std::exception& e) {
    fmt::print(stderr, "r2m: error: {}\n", e.what());
    return exit_failed;
  }
  // Named, or the usage lines would show the path the program was started from.
  CLI::App app{"render2mpeg: renders animated scenes with global illumination and encodes them to MPEG video as one "
               "coupled pipeline",
               "r2m"};
  app.require_subcommand(1);
  spdlog::set_pattern("%^%l%$: %v");

  app::RunRequest run_request;
  int frames = 0;
  int frames_in_flight = 0;
  auto* run = app.add_subcommand("run", "render and encode a pipeline");
  run->add_option("pipeline", run_request.load.file, "pipeline YAML")->required()->check(CLI::ExistingFile);
  run->add_option("--frames", frames, "render only this many frames (from the first)")->check(app::at_least(1));
  run->add_option("--out", run_request.out, "output directory (default out/<pipeline>)");
  run->add_option("--resolution", run_request.load.resolution,
                  "override the pipeline's resolution (multiples of 16, 16..8192)")
      ->check(app::resolution());
  run->add_option("--set", run_request.load.sets, "override a parameter: node.parameter=value (repeatable)")
      ->check(app::parameter_override());
  run->add_option("--threads", run_request.threads, "worker threads (default: all cores)")->check(app::at_least(0));
  run->add_option("--frames-in-flight", frames_in_flight, "override the pipeline's max_frames_in_flight")
      ->check(app::between(1, 64));
  run->add_flag("--save-frames", run_request.save_frames, "write the displayed frames as frames/NNNN.png");
  run->add_option("--dump", run_request.dumps, "extra outputs: aux (PFM buffers), maps (false-colour PNGs)")
      ->delimiter(',')
      ->check(CLI::IsMember({"aux", "maps"}));
  run->add_flag("--quiet", run_request.quiet, "no progress line or summary");
  std::string balance = "cost";
  run->add_option("--balance", balance,
                  "under mpirun: bands of rows by the previous frames' measured cost, or equal bands")
      ->check(CLI::IsMember({"cost", "equal"}))
      ->capture_default_str();

  app::CompareOptions compare_options;
  int compare_frames = 0;
  auto* compare = app.add_subcommand("compare", "run pipelines against the ground truth; table and report.html");
  compare->add_option("pipelines", compare_options.pipelines, "pipeline YAML files")->required()->check(CLI::ExistingFile);
  compare->add_option("--groundtruth", compare_options.groundtruth,
                      "ground-truth pipeline (default: <scene>-groundtruth.yaml beside the first)")
      ->check(CLI::ExistingFile);
  compare->add_option("--reference", compare_options.reference,
                      "path-traced reference for the true error, or none (default: <scene>-pathtraced.yaml beside "
                      "the first, when there is one; slow: path tracing)");
  compare->add_option("--qscale", compare_options.qscales, "encoder qscales to run each pipeline at, e.g. 2,16,48")
      ->delimiter(',')
      ->check(app::between(1, 112));
  compare->add_option("--frames", compare_frames, "render only this many frames")->check(app::at_least(1));
  compare->add_option("--resolution", compare_options.resolution,
                      "override the resolution (multiples of 16, 16..8192)")
      ->check(app::resolution());
  compare->add_option("--set", compare_options.sets,
                      "override a parameter: node.parameter=value in every run, the ground truth too, or "
                      "PIPELINE:node.parameter=value in the runs of one pipeline (its file's stem or path)")
      ->check(app::scoped_parameter_override());
  compare->add_option("--threads", compare_options.threads, "worker threads (default: all cores)")
      ->check(app::at_least(0));
  compare->add_option("--out", compare_options.out, "output directory (default out/compare)");
  compare->add_option("--format", compare_options.format, "table, csv or md")
      ->check(CLI::IsMember({"table", "csv", "md"}));
  compare->add_flag("--quiet", compare_options.quiet, "no progress lines");

  app::BenchOptions bench_options;
  int bench_frames = 0;
  auto* bench = app.add_subcommand("bench", "the paper's study (paper) or the scaling study (scaling)");
  bench->add_option("study", bench_options.study, "paper or scaling")->required()->check(CLI::IsMember({"paper", "scaling"}));
  bench->add_flag("--quick", bench_options.quick, "small resolution and few frames (runs in CI)");
  bench->add_option("--out", bench_options.out, "output directory (default out/bench)");
  bench->add_option("--pipelines", bench_options.pipelines, "folder of the scene pipelines (default pipelines)")
      ->check(CLI::ExistingDirectory);
  bench->add_option("--frames", bench_frames, "frames per run")->check(app::at_least(1));
  bench->add_option("--resolution", bench_options.resolution, "resolution of every run (multiples of 16, 16..8192)")
      ->check(app::resolution());
  bench->add_option("--threads", bench_options.threads, "worker threads (default: all cores)")->check(app::at_least(0));

  std::vector<std::filesystem::path> validate_files;
  std::vector<std::string> validate_sets;
  auto* validate = app.add_subcommand("validate", "check pipelines without running them (exit 2 if invalid)");
  validate->add_option("pipelines", validate_files, "pipeline YAML files")->required();
  validate->add_option("--set", validate_sets, "override a parameter: node.parameter=value")
      ->check(app::parameter_override());

  std::string only_type;
  bool markdown = false;
  auto* catalogue = app.add_subcommand("nodes", "list node types with their ports and parameters");
  catalogue->add_option("type", only_type, "show only this node type");
  catalogue->add_flag("--markdown", markdown, "print as Markdown (the README's catalogue)");

  std::filesystem::path dot_file;
  auto* dot = app.add_subcommand("graph", "print a pipeline as a Graphviz DOT graph");
  dot->add_option("pipeline", dot_file, "pipeline YAML")->required()->check(CLI::ExistingFile);

  std::string serve_resolution;
  serve::ServerOptions serve_options;
  serve_options.web_root = R2M_WEB_ROOT;
  auto* serve_command = app.add_subcommand("serve", "stream a pipeline to browsers over WebSocket, one session per client");
  serve_command->footer(
      "Streaming pipelines: pipelines/cornell-box-stream.yaml (the coupled Cornell box, irradiance cache),\n"
      "pipelines/cornell-box-stream-per-pixel.yaml (per-pixel lightcuts). Open the printed URL; drag to orbit,\n"
      "W/A/S/D to walk, Q/E down/up, arrow keys to look around. README: \"Streaming to a browser\".");
  serve_command->add_option("pipeline", serve_options.pipeline,
                            "streaming pipeline YAML (with a stream_sink), e.g. pipelines/cornell-box-stream.yaml")
      ->required()
      ->check(CLI::ExistingFile);
  serve_command->add_option("--port", serve_options.port, "TCP port (0: any free one)")
      ->check(app::between(0, 65535))
      ->capture_default_str();
  serve_command->add_option("--bind", serve_options.bind, "address to listen on")->capture_default_str();
  serve_command->add_option("--max-sessions", serve_options.max_sessions, "clients served at once; more are refused")
      ->check(app::at_least(1))
      ->capture_default_str();
  serve_command->add_option("--token", serve_options.token,
                            "require a token: open http://HOST:PORT/?token=T (letters, digits, -._~)");
  serve_command->add_option("--allow-host", serve_options.allowed_hosts,
                            "also accept this Host name (name or name:port), e.g. a TLS reverse proxy's; repeatable");
  serve_command->add_option("--resolution", serve_resolution,
                            "override the pipeline's resolution (multiples of 16, 16..8192)")
      ->check(app::resolution());
  serve_command->add_option("--threads", serve_options.threads, "worker threads (default: all cores)")
      ->check(app::at_least(0));
  serve_command->add_option("--web-root", serve_options.web_root, "folder with index.html, app.js, node_modules");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // Help is a ParseError that succeeds; CLI11's own codes for the others (105 for a failed
    // check) would tell a script nothing that exit_invalid does not.
    if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) return app.exit(e);
    const std::vector<CLI::App*> given = app.get_subcommands();
    std::string message = e.what();
    if (given.empty() && dynamic_cast<const CLI::RequiredError*>(&e)) {
      // CLI11 says "A subcommand is required" for a missing verb and a misspelt one alike.
      std::vector<std::string> names;
      for (const CLI::App* verb : app.get_subcommands([](CLI::App*) { return true; }))
        names.push_back(verb->get_name());
      const std::string verbs = fmt::format("{} or {}", fmt::join(names.begin(), names.end() - 1, ", "), names.back());
      message = argc > 1 && argv[1][0] != '-' ? fmt::format("'{}' is not a verb; the verbs are {}", argv[1], verbs)
                                              : fmt::format("a verb is required: {}", verbs);
    }
    fmt::print(stderr, "r2m{}: error: {}\n", given.empty() ? "" : " " + given.front()->get_name(), message);
    return exit_invalid;
  }

  try {
    if (*run) {
      if (frames > 0) run_request.load.frames = frames;
      if (frames_in_flight > 0) run_request.load.frames_in_flight = frames_in_flight;
      run_request.cluster = cluster.get();
      run_request.balance_by_cost = balance == "cost";
      return app::run_pipeline_request(run_request).exit_code;
    }
    if (*compare) {
      if (compare_frames > 0) compare_options.frames = compare_frames;
      return app::compare_command(compare_options);
    }
    if (*bench) {
      if (bench_frames > 0) bench_options.frames = bench_frames;
      return app::bench_command(bench_options);
    }
    if (*serve_command) {
      if (const std::optional<app::Resolution> resolution = app::parse_resolution(serve_resolution)) {
        serve_options.width = resolution->width;
        serve_options.height = resolution->height;
      }
      return serve::run_server(serve_options);
    }
    if (*validate) {
      int status = 0;
      for (const auto& file : validate_files) {
        try {
          LoadRequest r{.file = file, .sets = validate_sets};
          graph::Pipeline pipeline = load(r);
          // The scene too, with the checks a run makes when it starts.
          graph::Diagnostics diagnostics;
          graph::PipelineLoader(nodes::registry()).check_inputs(pipeline, diagnostics);
          if (!diagnostics.empty()) throw graph::PipelineError(std::move(diagnostics));
          fmt::print("{}: valid\n", file.string());
        } catch (const graph::PipelineError& e) {
          fmt::print(stderr, "{}", e.what());
          status = exit_invalid;
        }
      }
      return status;
    }
    if (*catalogue) {
      if (!only_type.empty() && nodes::registry().find(only_type) == nullptr) {
        fmt::print(stderr, "r2m nodes: error: no node type '{}'; r2m nodes lists them\n", only_type);
        return exit_invalid;
      }
      print_catalogue(only_type, markdown);
      return 0;
    }
    if (*dot) {
      print_dot(load(LoadRequest{.file = dot_file}));
      return 0;
    }
  } catch (const graph::PipelineError& e) {
    fmt::print(stderr, "{}", e.what());
    return exit_invalid;
  } catch (const std::exception& e) {
    fmt::print(stderr, "r2m: error: {}\n", e.what());
    return exit_failed;
  }
  return 0;
}
