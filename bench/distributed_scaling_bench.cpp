// distributed_scaling_bench: what splitting frames into bands of rows between MPI processes
// buys, measured on this machine and extrapolated by a model built from those
// measurements alone.
//
// It runs the pipeline (default: the coupled Cornell box with per-pixel lightcuts, whose
// lightcuts render by band) as child `r2m run` processes with one worker thread each:
//   - one process at resolutions R and 2R (the per-node costs' constant and per-pixel parts);
//   - `mpirun -np 2` at R, with equal bands and with bands balanced by measured cost;
// and `mpirun -np 2` of itself with --probe to time in-place allgathers of one band image
// (latency alpha, bandwidth beta of the transport mpirun picked).
//
// Frame time is steady-state: from the trace, the time between the completion of frame 1 and
// of the last frame, over the frames between (frame 0 and the scene set-up are left out).
// Per-node costs are means over the same frames from stats.json.
//
// The model, per frame with N processes and P pixels:
//   T(N, P) = T_rest(P) + T_band(P) / N + exchanges(N, P)
//   T_x(P) = sum over the nodes of a + b P (fitted per node from R and 2R);
//   exchanges = a ring allgather of every band node's image and one of the costs, per band
//   node: (N - 1) 2 alpha + (N - 1) / N V P / beta, V the bytes per pixel the 2 processes
//   sent (12 for a radiance image, 88 for the G-buffer; the G-buffer's ten arrays are ten
//   allgathers, whose latency this leaves out: microseconds against seconds).
// T_band is the nodes that render by band (band_rows in their counters), T_rest everything
// the processes repeat (photons, tree, tonemap, thresholds, encoder). There are no
// halo rows, slice transfers or broadcasts: every other input is computed on every process.
// The model's figure for 2 processes at R is printed beside the measured one.
//
// Per process (process r > 0 writes rank<r>/trace.json), per frame: the time in nodes, their
// CPU time, and the time waiting on the others' rows. The model is checked on CPU time as
// well, which other programs on the machine do not change; the wall-time check needs a core
// per process, and the bench says when a process had less. Mind the kernel's autogroup
// scheduling: the cores are shared between sessions, so a busy program in another session
// leaves the 2 processes of this one a single core between them. To measure as on a quiet
// machine while other sessions are busy (as root; it takes the cores from them meanwhile):
//   setsid -w sh -c 'echo -19 > /proc/self/autogroup; exec build/bench/distributed_scaling_bench'
//
//   build/bench/distributed_scaling_bench [--resolution 128x96] [--frames 8]
//       [--pipeline pipelines/cornell-box.yaml] [--set node.parameter=value ...]
#include <mpi.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include "bench/machine.h"

namespace {

namespace fs = std::filesystem;

using r2m::bench::cpu_model;

std::string load_average() {
  std::ifstream in("/proc/loadavg");
  std::string one, five;
  in >> one >> five;
  return one + " " + five;
}

std::string autogroup_scheduling() {
  std::ifstream in("/proc/sys/kernel/sched_autogroup_enabled");
  int enabled = 0;
  if (!(in >> enabled)) return "unknown";
  return enabled ? "yes" : "no";
}

// In-place allgather of `bytes` split in two, as a band exchange of two processes does.
int probe(std::size_t bytes) {
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_MULTIPLE, &provided);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  const auto time_allgather = [&](std::size_t total) {
    std::vector<char> buffer(std::max<std::size_t>(total, static_cast<std::size_t>(size)));
    std::vector<int> counts(static_cast<std::size_t>(size)), displacements(static_cast<std::size_t>(size));
    for (int r = 0; r < size; ++r) {
      counts[r] = static_cast<int>(buffer.size() / size);
      displacements[r] = r * counts[r];
    }
    double best = 1e30;
    for (int repeat = 0; repeat < 25; ++repeat) {
      MPI_Barrier(MPI_COMM_WORLD);
      const double begin = MPI_Wtime();
      MPI_Allgatherv(MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, buffer.data(), counts.data(), displacements.data(), MPI_BYTE,
                     MPI_COMM_WORLD);
      best = std::min(best, MPI_Wtime() - begin);
    }
    return best;
  };
  const double small = time_allgather(16);
  const double large = time_allgather(bytes);
  if (rank == 0) fmt::print("{:.9g} {:.9g}\n", small, large);
  MPI_Finalize();
  return 0;
}

// One process of a run over the steady-state frames, from its own trace.
struct Process {
  double frame_ms = 0;
  double node_ms = 0;      // wall time in nodes, per frame
  double node_cpu_ms = 0;  // CPU time in nodes, per frame
  // Wall time with no node running on the (single) worker: waiting on the other processes'
  // rows, since with one worker every other input is computed here.
  double idle_ms = 0;
  double core_share() const { return node_ms > 0 ? node_cpu_ms / node_ms : 0; }
};

Process read_process(const fs::path& trace_file) {
  const nlohmann::json trace = nlohmann::json::parse(std::ifstream(trace_file));
  std::map<int, double> done;
  for (const auto& event : trace["traceEvents"]) {
    if (!event.contains("args") || !event["args"].contains("frame")) continue;
    const int frame = event["args"]["frame"].get<int>();
    done[frame] = std::max(done[frame], event["ts"].get<double>() + event["dur"].get<double>());
  }
  if (done.size() < 4) throw std::runtime_error("too few frames in " + trace_file.string());
  const double from = done.at(1), to = done.rbegin()->second, frames = static_cast<double>(done.size()) - 2;
  Process process;
  process.frame_ms = (to - from) / 1000.0 / frames;
  double wall_us = 0, cpu_ms = 0;
  for (const auto& event : trace["traceEvents"]) {
    if (!event.contains("args") || !event["args"].contains("frame")) continue;
    const double begin = event["ts"].get<double>(), duration = event["dur"].get<double>();
    const double inside = std::min(begin + duration, to) - std::max(begin, from);
    if (inside <= 0) continue;
    wall_us += inside;
    cpu_ms += event["args"].value("cpu_ms", 0.0) * inside / std::max(duration, 1e-9);
  }
  process.node_ms = wall_us / 1000.0 / frames;
  process.node_cpu_ms = cpu_ms / frames;
  process.idle_ms = std::max(0.0, process.frame_ms - process.node_ms);
  return process;
}

struct Run {
  double frame_ms = 0;  // steady state
  std::vector<Process> processes;
  std::map<std::string, double> node_ms;
  std::map<std::string, double> node_cpu_ms;
  std::map<std::string, bool> band;  // node renders by band (in a distributed run)
  double bytes_sent_per_frame = 0;
  double exchanges_per_frame = 0;
};

std::string quoted(const std::string& s) { return "'" + s + "'"; }

Run run(const std::string& launcher, const std::string& pipeline, const std::string& resolution, int frames,
        const std::vector<std::string>& sets, const fs::path& out, const std::string& extra = "") {
  std::string command = fmt::format("{}{} run {} --frames {} --resolution {} --threads 1 --quiet --out {} {}", launcher,
                                    R2M_BINARY, quoted(pipeline), frames, resolution, quoted(out.string()), extra);
  for (const std::string& set : sets) command += " --set " + quoted(set);
  command += " > " + quoted((out.string() + ".log")) + " 2>&1";
  if (std::system(command.c_str()) != 0) throw std::runtime_error("failed: " + command);
  Run result;
  result.processes.push_back(read_process(out / "trace.json"));
  for (int rank = 1; fs::exists(out / fmt::format("rank{}", rank) / "trace.json"); ++rank)
    result.processes.push_back(read_process(out / fmt::format("rank{}", rank) / "trace.json"));
  result.frame_ms = result.processes.front().frame_ms;
  const nlohmann::json stats = nlohmann::json::parse(std::ifstream(out / "stats.json"));
  int steady = 0;
  for (const auto& frame : stats["frames"]) {
    if (frame["index"].get<int>() < 2) continue;
    ++steady;
    for (const auto& [name, node] : frame["nodes"].items()) {
      result.node_ms[name] += node["ms"].get<double>();
      result.node_cpu_ms[name] += node.value("cpu_ms", 0.0);
      result.band[name] = result.band[name] || (node.contains("counters") && node["counters"].contains("band_rows"));
    }
  }
  for (auto& [name, ms] : result.node_ms) ms /= std::max(1, steady);
  for (auto& [name, ms] : result.node_cpu_ms) ms /= std::max(1, steady);
  if (fs::exists(out / "distributed.json")) {
    const nlohmann::json distributed = nlohmann::json::parse(std::ifstream(out / "distributed.json"));
    result.bytes_sent_per_frame = distributed["bytes_sent"].get<double>() / frames;
    result.exchanges_per_frame = distributed["exchanges"].get<double>() / frames;
  }
  return result;
}

}  // namespace

int main(int argc, char** argv) {
  std::string pipeline = fs::path(R2M_BENCH_SOURCE_DIR) / "pipelines/cornell-box.yaml";
  std::vector<std::string> sets;
  bool default_sets = true;
  int width = 128, height = 96, frames = 8;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--probe" && i + 1 < argc) return probe(std::stoull(argv[++i]));
    if (arg == "--pipeline" && i + 1 < argc) pipeline = argv[++i];
    else if (arg == "--set" && i + 1 < argc) sets.push_back(argv[++i]), default_sets = false;
    else if (arg == "--frames" && i + 1 < argc) frames = std::stoi(argv[++i]);
    else if (arg == "--resolution" && i + 1 < argc) std::sscanf(argv[++i], "%dx%d", &width, &height);
    else {
      fmt::print(stderr, "usage: {} [--resolution WxH] [--frames N] [--pipeline P] [--set node.parameter=value]...\n",
                 argv[0]);
      return 2;
    }
  }
  if (default_sets) sets.push_back("indirect.strategy=per_pixel");
  const std::string root = getuid() == 0 ? "--allow-run-as-root " : "";
  const std::string mpirun = fmt::format("{} {}--oversubscribe -np 2 ", MPIEXEC, root);
  const fs::path out = fs::temp_directory_path() / fmt::format("r2m-distributed-bench-{}", getpid());
  fs::create_directories(out);

  fmt::print("distributed_scaling_bench: {}, {} cores, load {} (1 and 5 min)\n", cpu_model(),
             std::thread::hardware_concurrency(), load_average());
  fmt::print("pipeline {} ({}), {} frames, 1 worker thread per process\n\n", pipeline,
             fmt::join(sets, " "), frames);
  const std::string r1 = fmt::format("{}x{}", width, height), r2 = fmt::format("{}x{}", 2 * width, 2 * height);
  const double p1 = static_cast<double>(width) * height, p2 = 4 * p1;
  const Run one = run("", pipeline, r1, frames, sets, out / "one");
  const Run one_large = run("", pipeline, r2, frames, sets, out / "one-large");
  const Run two_equal = run(mpirun, pipeline, r1, frames, sets, out / "two-equal", "--balance equal");
  const Run two_cost = run(mpirun, pipeline, r1, frames, sets, out / "two-cost", "--balance cost");

  // The transport: in-place allgather of as many bytes as the 2 processes exchanged a frame.
  const std::size_t image_bytes = static_cast<std::size_t>(std::max(1024.0, two_cost.bytes_sent_per_frame));
  const std::string probe_command =
      fmt::format("{}{} --probe {} 2>/dev/null", mpirun, fs::read_symlink("/proc/self/exe").string(), image_bytes);
  double alpha = 0, large = 0;
  {
    std::FILE* pipe = popen(probe_command.c_str(), "r");
    if (!pipe || std::fscanf(pipe, "%lf %lf", &alpha, &large) != 2) throw std::runtime_error("probe failed");
    pclose(pipe);
  }
  const double beta = (image_bytes / 2.0) / std::max(1e-9, large - alpha);  // bytes per second

  // Per node: a + b P from R and 2R; a cost that grew faster than the pixels is taken as
  // proportional at the 2R rate (the nearer one to 1280x720).
  double rest_a = 0, rest_b = 0, band_a = 0, band_b = 0, rest_at_r = 0, band_at_r = 0;
  // CPU time per frame in the band nodes and the rest: of the 1 process, of process 0 of 2.
  double band_cpu_one = 0, rest_cpu_one = 0, band_cpu_two = 0, rest_cpu_two = 0;
  int band_nodes = 0;
  std::vector<std::pair<double, std::string>> repeated_at_hd;  // ms at 1280x720, node
  for (const auto& [name, ms1] : one.node_ms) {
    const double ms2 = one_large.node_ms.count(name) ? one_large.node_ms.at(name) : ms1;
    double b = std::max(0.0, (ms2 - ms1) / (p2 - p1));
    double a = ms1 - b * p1;
    if (a < 0) a = 0, b = ms2 / p2;
    const bool band = two_cost.band.count(name) && two_cost.band.at(name);
    (band ? band_a : rest_a) += a;
    (band ? band_b : rest_b) += b;
    (band ? band_at_r : rest_at_r) += ms1;
    const double cpu1 = one.node_cpu_ms.count(name) ? one.node_cpu_ms.at(name) : 0;
    const double cpu_two = two_cost.node_cpu_ms.count(name) ? two_cost.node_cpu_ms.at(name) : 0;
    (band ? band_cpu_one : rest_cpu_one) += cpu1;
    (band ? band_cpu_two : rest_cpu_two) += cpu_two;
    band_nodes += band ? 1 : 0;
    if (!band) repeated_at_hd.emplace_back(a + b * 1280.0 * 720.0, name);
  }
  std::sort(repeated_at_hd.rbegin(), repeated_at_hd.rend());
  const double bytes_per_pixel = two_cost.bytes_sent_per_frame / p1;
  const auto exchange_ms = [&](int n, double pixels) {
    return 1000 * (band_nodes * (n - 1) * 2 * alpha + (n - 1.0) / n * bytes_per_pixel * pixels / beta);
  };
  // At R the measured per-node costs themselves; elsewhere the fit.
  const auto model_at_r = [&](int n) { return rest_at_r + band_at_r / n + exchange_ms(n, p1); };
  const auto model_ms = [&](int n, double pixels) {
    return rest_a + rest_b * pixels + (band_a + band_b * pixels) / n + exchange_ms(n, pixels);
  };

  fmt::print("measured at {} (steady-state frame time)\n", r1);
  fmt::print("  {:<28} {:>10} {:>11} {:>16} {:>10}\n", "", "frame ms", "efficiency", "bytes/frame", "exchanges");
  const auto row = [&](const std::string& name, const Run& r, int n) {
    fmt::print("  {:<28} {:>10.1f} {:>10.0f}% {:>16.0f} {:>10.0f}\n", name, r.frame_ms,
               100 * one.frame_ms / (n * r.frame_ms), r.bytes_sent_per_frame, r.exchanges_per_frame);
  };
  row("1 process", one, 1);
  row("2 processes, equal bands", two_equal, 2);
  row("2 processes, bands by cost", two_cost, 2);
  fmt::print("  bytes/frame: band rows sent, summed over the processes (no halos, slices or broadcasts:\n"
             "  photons, the light tree, tonemap and the encoder run on every process)\n");
  fmt::print("  per frame, 1 process: band nodes {:.1f} ms ({} nodes), the rest {:.1f} ms\n", band_at_r, band_nodes,
             rest_at_r);
  fmt::print("  allgather of {} bytes in halves: {:.1f} us; latency alpha {:.1f} us, bandwidth beta {:.2f} GB/s\n\n",
             image_bytes, large * 1e6, alpha * 1e6, beta / 1e9);

  // Where each process's frame went. With one worker a process runs a node, or waits for the
  // other processes' rows; a node's wall time beyond its CPU time is time another program
  // had the core.
  fmt::print("per process, per frame: time in nodes, their CPU time (the share of a core it had), waiting on the others\n");
  double lowest_share = 1;
  const auto processes = [&](const std::string& name, const Run& r) {
    for (std::size_t p = 0; p < r.processes.size(); ++p) {
      const Process& process = r.processes[p];
      fmt::print("  {:<28} {:>2}: {:6.1f} ms in nodes, CPU {:6.1f} ms ({:3.0f} % of a core), waiting {:5.1f} ms\n",
                 p == 0 ? name : "", p, process.node_ms, process.node_cpu_ms, 100 * process.core_share(),
                 process.idle_ms);
      lowest_share = std::min(lowest_share, process.core_share());
    }
  };
  processes("1 process", one);
  processes("2 processes, equal bands", two_equal);
  processes("2 processes, bands by cost", two_cost);
  fmt::print("  process 0 of 2 (bands by cost) against the 1 process, CPU ms per frame: band nodes {:.1f} against "
             "{:.1f} / 2 = {:.1f};\n  the repeated nodes {:.1f} against {:.1f}\n\n",
             band_cpu_two, band_cpu_one, band_cpu_one / 2, rest_cpu_two, rest_cpu_one);

  // CPU time does not depend on what else runs on the machine, so this part of the check
  // holds on a loaded one too: what the model divides and what it repeats, per process.
  double measured_cpu_two = 0;
  for (const Process& process : two_cost.processes) measured_cpu_two += process.node_cpu_ms;
  measured_cpu_two /= std::max<std::size_t>(1, two_cost.processes.size());
  const double predicted_cpu_two = rest_cpu_one + band_cpu_one / 2;
  fmt::print("model check of the work at {}: CPU per process of 2, {:.1f} ms predicted (the 1 process's repeated "
             "nodes + band nodes / 2) vs {:.1f} measured (mean of the processes, bands by cost): {:+.1f} %\n",
             r1, predicted_cpu_two, measured_cpu_two, 100 * (predicted_cpu_two - measured_cpu_two) / measured_cpu_two);

  const double predicted_two = model_at_r(2);
  fmt::print("model check at {}: 1 process {:.1f} ms predicted vs {:.1f} measured; 2 processes {:.1f} ms predicted vs "
             "{:.1f} measured (bands by cost): {:+.1f} %\n",
             r1, model_at_r(1), one.frame_ms, predicted_two, two_cost.frame_ms,
             100 * (predicted_two - two_cost.frame_ms) / two_cost.frame_ms);
  if (lowest_share < 0.9) {
    fmt::print("NOT A QUIET-MACHINE FIGURE: a process had only {:.0f} % of a core while it ran nodes; the model assumes\n"
               "each process has a core to itself. Note that with the kernel's autogroup scheduling (on here: {})\n"
               "the cores go in equal shares to the sessions with work, not to processes, so while a program in\n"
               "another session is busy, 2 processes of this one share what 1 would get and cannot be faster.\n\n",
               100 * lowest_share, autogroup_scheduling());
  } else {
    fmt::print("(every process had a core to itself, {:.0f} % at least, as the model assumes)\n\n", 100 * lowest_share);
  }

  const double hd = 1280.0 * 720.0;
  fmt::print("model at 1280x720 (links like this machine's; one process per machine, 1 thread)\n");
  fmt::print("  {:>9} {:>12} {:>11} {:>18}\n", "machines", "frame ms", "efficiency", "bytes sent/frame");
  for (int n : {1, 2, 4, 8, 16, 32, 64})
    fmt::print("  {:>9} {:>12.0f} {:>10.0f}% {:>18.0f}\n", n, model_ms(n, hd), 100 * model_ms(1, hd) / (n * model_ms(n, hd)),
               bytes_per_pixel * hd * (n - 1));
  fmt::print("  limit: the repeated work, {:.0f} ms a frame at 1280x720, which no number of machines divides:\n ",
             rest_a + rest_b * hd);
  for (std::size_t i = 0; i < std::min<std::size_t>(4, repeated_at_hd.size()); ++i)
    fmt::print(" {} {:.0f} ms", repeated_at_hd[i].second, repeated_at_hd[i].first);
  fmt::print("\n");
  fs::remove_all(out);
  return 0;
}
