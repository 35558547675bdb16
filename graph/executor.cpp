#include "graph/executor.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <limits>
#include <map>
#include <mutex>

#include <fmt/format.h>
#include <oneapi/tbb/flow_graph.h>
#include <oneapi/tbb/task_arena.h>
#include <spdlog/spdlog.h>

namespace r2m::graph {

namespace flow = oneapi::tbb::flow;

std::string RunFailure::format() const {
  return fmt::format("node '{}' ({}) failed at frame {}: {}", node, type, frame, message);
}

namespace {

// A value on its way into one input slot of a node (slot -1: the clock tick of a source).
struct PortMessage {
  int slot = -1;
  int frame = 0;
  Value value;
  bool failed = false;  // the producing frame was cancelled: pass the failure on, do not run
};

struct FrameInputs {
  int frame = 0;
  std::vector<Value> values;  // by descriptor input index
  bool failed = false;
};

struct FrameOutputs {
  int frame = 0;
  std::shared_ptr<const std::vector<Value>> values;  // by descriptor output index
  bool failed = false;
  // A node rendered by band: the bands of this frame and this process's time on its band,
  // for the exchange that completes the outputs. Negative: nothing to exchange.
  std::vector<RowBand> bands;
  double band_seconds = -1;
};

}  // namespace

class Executor {
 public:
  Executor(Pipeline& pipeline, const RunOptions& options) : pipeline_(pipeline), options_(options) {
    for (int i = 0; i < static_cast<int>(pipeline_.nodes.size()); ++i)
      if (!pipeline_.nodes[i].pruned) {
        profile_index_[i] = static_cast<int>(kept_.size());
        kept_.push_back(i);
      }
    std::vector<ProfiledNode> profiled;
    for (int i : kept_) profiled.push_back({pipeline_.nodes[i].name, pipeline_.nodes[i].type, {}});
    for (const Edge& e : pipeline_.edges) profiled[profile_index_.at(e.to.node)].inputs.emplace_back(
        profile_index_.at(e.from.node), e.delay);
    profile_ = std::make_unique<Profile>(std::move(profiled));
    profile_->set_window(options_.profile_window_frames);
    states_.resize(kept_.size());
    band_states_.resize(kept_.size());
    Cluster* cluster = options_.cluster;
    if (cluster && cluster->size() > 1)
      for (std::size_t k = 0; k < kept_.size(); ++k) {
        NodeInstance& instance = pipeline_.nodes[kept_[k]];
        if (!instance.node || !instance.node->renders_by_band()) continue;
        if (std::none_of(instance.descriptor->outputs.begin(), instance.descriptor->outputs.end(),
                         [](const PortSpec& port) { return port.type->rows != nullptr; }))
          throw std::logic_error(fmt::format("node '{}' renders by band, but none of its outputs has rows", instance.name));
        auto state = std::make_unique<BandState>();
        state->channel = cluster->open_channel(instance.name);
        band_states_[k] = std::move(state);
      }
  }

  RunResult run() {
    const int threads = options_.threads > 0 ? options_.threads : oneapi::tbb::info::default_concurrency();
    single_worker_ = threads == 1;
    oneapi::tbb::task_arena arena(threads);
    const auto start = std::chrono::steady_clock::now();
    arena.execute([&] { build_and_run(); });
    // Sinks finish their files whether or not the run completed, so what was written
    // so far stays valid.
    for (int i : pipeline_.topological_order()) {
      NodeInstance& instance = pipeline_.nodes[i];
      if (instance.pruned || !instance.node) continue;
      try {
        instance.node->close();
      } catch (const std::exception& e) {
        record_failure(i, pipeline_.info.last_frame, e.what());
      }
    }
    profile_->set_wall_seconds(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    RunResult result;
    result.profile = std::move(profile_);
    result.failure = failure_;
    result.frames_completed = frames_completed_.load();
    return result;
  }

 private:
  struct NodeState {
    bool has_previous = false;
    std::vector<std::uint64_t> previous_versions;
    std::uint64_t previous_parameters = 0;
    std::shared_ptr<const std::vector<Value>> previous_outputs;
    std::vector<Context::FrameStat> previous_frame_stats;
    std::shared_ptr<const std::vector<DumpImage>> previous_dumps;
    std::uint64_t runs = 0;
  };

  // A node rendered by band: its channel, and the bands and costs of the frames exchanged
  // so far (only the latest few are kept).
  struct BandState {
    std::unique_ptr<BandChannel> channel;
    std::mutex mutex;
    std::map<int, std::pair<std::vector<RowBand>, std::vector<double>>> measured;
  };

  // The same on every process: frame f is admitted only once frame f - max_frames_in_flight
  // completed here, exchanges included, so those figures are known to all of them.
  std::vector<RowBand> bands_for(BandState& state, int frame) {
    const int processes = options_.cluster->size();
    const int height = pipeline_.info.height;
    if (!options_.balance_by_cost) return plan_bands(height, processes);
    std::lock_guard lock(state.mutex);
    auto latest = state.measured.upper_bound(frame - pipeline_.info.max_frames_in_flight);
    if (latest == state.measured.begin()) return plan_bands(height, processes);
    --latest;
    std::vector<RowBand> bands = plan_bands(height, processes, latest->second.first, latest->second.second);
    state.measured.erase(state.measured.begin(), latest);
    return bands;
  }

  void record_failure(int node, int frame, const std::string& message) {
    std::lock_guard lock(failure_mutex_);
    failed_.store(true);
    if (frame < failed_from_.load()) failed_from_.store(frame);
    // Report the earliest frame's failure: later ones are often consequences.
    if (!failure_ || frame < failure_->frame)
      failure_ = RunFailure{pipeline_.nodes[node].name, pipeline_.nodes[node].type, frame, message};
  }

  FrameOutputs execute(int node_index, int kept_index, const FrameInputs& inputs) {
    // Frames before the failed one were admitted before it and still run to the end, so the
    // files written so far hold exactly the frames that precede the failure.
    if (inputs.failed || inputs.frame >= failed_from_.load()) return {inputs.frame, nullptr, true};
    NodeInstance& instance = pipeline_.nodes[node_index];
    NodeState& state = states_[kept_index];
    const NodeDescriptor& descriptor = *instance.descriptor;

    std::vector<std::uint64_t> versions;
    versions.reserve(inputs.values.size());
    for (const Value& v : inputs.values) versions.push_back(v.version);
    const std::uint64_t parameters = instance.setup.parameters.fingerprint_at(inputs.frame);
    const bool is_source = instance.setup.connected_inputs.empty();
    const bool cached = !descriptor.stateful && !is_source && state.has_previous &&
                        versions == state.previous_versions && parameters == state.previous_parameters;

    ExecutionRecord record;
    record.node = kept_index;
    record.frame = inputs.frame;
    record.thread = oneapi::tbb::this_task_arena::current_thread_index();
    record.cached = cached;
    record.begin_ns = profile_->now_ns();
    const std::int64_t cpu_begin_ns = Profile::thread_cpu_now_ns();
    FrameOutputs outputs{inputs.frame, nullptr, false};
    std::vector<Context::FrameStat> frame_stats;
    if (cached) {
      outputs.values = state.previous_outputs;
      for (Context::FrameStat stat : state.previous_frame_stats) {
        stat.frame = inputs.frame;
        frame_stats.push_back(std::move(stat));
      }
      // The frame it reuses gets its dumps too: a cached frame's files are that frame's.
      try {
        if (state.previous_dumps) write_dumps(*instance.setup.files, inputs.frame, *state.previous_dumps);
      } catch (const std::exception& e) {
        record_failure(node_index, inputs.frame, e.what());
        return {inputs.frame, nullptr, true};
      }
    } else {
      Context context(instance.setup, inputs.frame, static_cast<std::uint64_t>(node_index) + 1, ++state.runs);
      context.inputs_ = inputs.values;
      BandState* band_state = band_states_[kept_index].get();
      if (band_state) {
        outputs.bands = bands_for(*band_state, inputs.frame);
        context.band_ = outputs.bands[static_cast<std::size_t>(options_.cluster->rank())];
      }
      try {
        const auto begin = std::chrono::steady_clock::now();
        const std::int64_t band_cpu_begin_ns = Profile::thread_cpu_now_ns();
        instance.node->process(context);
        const auto processed = std::chrono::steady_clock::now();
        if (band_state) {
          // The cost the bands are balanced by. With one worker thread the node's CPU time:
          // on a shared machine its wall time also counts the time others had the core, and
          // bands sized by that swing from one process to the other frame after frame. With
          // more workers the node's own work is spread over threads that also run other nodes,
          // so there only the wall time measures it.
          outputs.band_seconds =
              single_worker_ ? (Profile::thread_cpu_now_ns() - band_cpu_begin_ns) / 1e9
                             : std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
          context.counter("band_rows", context.band_.rows());
        }
        for (std::size_t p = 0; p < descriptor.outputs.size(); ++p)
          if (!context.output_set_[p] && instance.setup.output_connected(descriptor.outputs[p].name))
            throw std::logic_error(fmt::format("produced no value on output '{}'", descriptor.outputs[p].name));
        if (!context.dumps_.empty()) write_dumps(*instance.setup.files, inputs.frame, context.dumps_);
        if (options_.on_node_processed)
          options_.on_node_processed(context, std::chrono::duration<double, std::milli>(processed - begin).count());
      } catch (const std::exception& e) {
        record_failure(node_index, inputs.frame, e.what());
        return {inputs.frame, nullptr, true};
      }
      outputs.values = std::make_shared<const std::vector<Value>>(std::move(context.outputs_));
      record.counters = std::move(context.counters_);
      frame_stats = std::move(context.frame_stats_);
      state.has_previous = true;
      state.previous_versions = std::move(versions);
      state.previous_parameters = parameters;
      state.previous_outputs = outputs.values;
      state.previous_dumps =
          context.dumps_.empty() ? nullptr : std::make_shared<const std::vector<DumpImage>>(std::move(context.dumps_));
      state.previous_frame_stats.clear();
      for (const Context::FrameStat& stat : frame_stats)
        if (stat.frame == inputs.frame) state.previous_frame_stats.push_back(stat);
    }
    record.end_ns = profile_->now_ns();
    record.thread_cpu_ns = Profile::thread_cpu_now_ns() - cpu_begin_ns;
    for (const Context::FrameStat& stat : frame_stats) profile_->add_frame_stat(stat);
    profile_->add(std::move(record));
    return outputs;
  }

  void build_and_run() {
    flow::graph graph;
    const PipelineInfo& info = pipeline_.info;
    const int first = info.first_frame;
    const int last = info.last_frame;
    const int kept_count = static_cast<int>(kept_.size());

    using Gather = flow::multifunction_node<PortMessage, std::tuple<FrameInputs>>;
    using Sequencer = flow::sequencer_node<FrameInputs>;
    using Body = flow::function_node<FrameInputs, FrameOutputs>;
    using Adapter = flow::multifunction_node<FrameOutputs, std::tuple<PortMessage>>;
    using Completion = flow::multifunction_node<FrameOutputs, std::tuple<flow::continue_msg>>;
    using Exchange = flow::async_node<FrameOutputs, FrameOutputs>;

    // Gathers: a frame is complete when every connected input (or the clock) delivered it.
    struct Pending {
      std::vector<Value> values;
      int received = 0;
      bool failed = false;
    };
    struct GatherState {
      std::mutex mutex;
      std::map<int, Pending> pending;
      int needed = 0;
      std::size_t input_count = 0;
      bool is_source = false;  // no connected inputs: driven by the clock
    };
    std::vector<std::unique_ptr<GatherState>> gather_states;
    std::vector<std::unique_ptr<Gather>> gathers;
    std::vector<std::unique_ptr<Sequencer>> sequencers;
    std::vector<std::unique_ptr<Body>> bodies;
    std::vector<std::unique_ptr<Adapter>> adapters;
    std::vector<std::unique_ptr<Exchange>> exchanges;
    // What a node's frame leaves through: its body, or for a node rendered by band the
    // exchange that completes its rows.
    std::vector<flow::sender<FrameOutputs>*> finished(kept_count);

    for (int k = 0; k < kept_count; ++k) {
      const NodeInstance& instance = pipeline_.nodes[kept_[k]];
      auto state = std::make_unique<GatherState>();
      state->input_count = instance.descriptor->inputs.size();
      int connected = 0;
      for (const Edge& e : pipeline_.edges) connected += e.to.node == kept_[k] ? 1 : 0;
      state->needed = connected > 0 ? connected : 1;  // sources wait for the clock
      state->is_source = connected == 0;
      GatherState* raw = state.get();
      gather_states.push_back(std::move(state));
      gathers.push_back(std::make_unique<Gather>(
          graph, flow::unlimited, [raw](const PortMessage& message, Gather::output_ports_type& ports) {
            FrameInputs ready;
            bool complete = false;
            {
              std::lock_guard lock(raw->mutex);
              Pending& pending = raw->pending[message.frame];
              if (pending.values.empty()) pending.values.resize(raw->input_count);
              if (message.slot >= 0) pending.values[message.slot] = message.value;
              pending.failed |= message.failed;
              if (++pending.received == raw->needed) {
                ready = FrameInputs{message.frame, std::move(pending.values), pending.failed};
                raw->pending.erase(message.frame);
                complete = true;
              }
            }
            if (complete) std::get<0>(ports).try_put(std::move(ready));
          }));
      sequencers.push_back(std::make_unique<Sequencer>(
          graph, [first](const FrameInputs& inputs) { return static_cast<std::size_t>(inputs.frame - first); }));
      const int node_index = kept_[k];
      bodies.push_back(std::make_unique<Body>(graph, flow::serial, [this, node_index, k](const FrameInputs& inputs) {
        return execute(node_index, k, inputs);
      }));
      flow::make_edge(flow::output_port<0>(*gathers.back()), *sequencers.back());
      flow::make_edge(*sequencers.back(), *bodies.back());
      finished[k] = bodies.back().get();
      if (BandState* band_state = band_states_[k].get()) {
        exchanges.push_back(std::make_unique<Exchange>(
            // Serial: a channel's exchanges are posted in frame order, as on every process.
            graph, flow::serial, [this, node_index, band_state](const FrameOutputs& outputs, Exchange::gateway_type& gateway) {
              exchange_bands(node_index, *band_state, outputs, gateway);
            }));
        flow::make_edge(*bodies.back(), *exchanges.back());
        // An async node's successors attach to its port, not to the node.
        finished[k] = &flow::output_port<0>(*exchanges.back());
      }
    }

    // Edges: adapters pick the port and apply the delay.
    for (const Edge& e : pipeline_.edges) {
      const int source = profile_index_.at(e.from.node);
      const int target = profile_index_.at(e.to.node);
      const int out_port = e.from.port_index;
      const int slot = e.to.port_index;
      const int delay = e.delay;
      adapters.push_back(std::make_unique<Adapter>(
          graph, flow::unlimited,
          [out_port, slot, delay, last](const FrameOutputs& outputs, Adapter::output_ports_type& ports) {
            const int frame = outputs.frame + delay;
            if (frame > last) return;  // a back-edge from the last frame feeds nothing
            PortMessage message{slot, frame, {}, outputs.failed};
            if (!outputs.failed) message.value = (*outputs.values)[out_port];
            std::get<0>(ports).try_put(std::move(message));
          }));
      flow::make_edge(*finished[source], *adapters.back());
      flow::make_edge(flow::output_port<0>(*adapters.back()), *gathers[target]);
    }

    // Frames in flight: the clock admits a frame through the limiter; the completion node
    // releases it once every node has finished that frame.
    flow::limiter_node<int> limiter(graph, static_cast<std::size_t>(info.max_frames_in_flight));
    int next_frame = first;
    flow::input_node<int> clock(graph, [&](oneapi::tbb::flow_control& control) -> int {
      if (next_frame > last || failed_.load()) {
        control.stop();
        return 0;
      }
      return next_frame++;
    });
    using Tick = flow::function_node<int, PortMessage>;
    Tick tick(graph, flow::unlimited, [](int frame) { return PortMessage{-1, frame, {}, false}; });
    flow::make_edge(clock, limiter);
    flow::make_edge(limiter, tick);
    for (int k = 0; k < kept_count; ++k)
      if (gather_states[k]->is_source) flow::make_edge(tick, *gathers[k]);

    std::mutex completion_mutex;
    std::map<int, int> finished_per_frame;
    Completion completion(graph, flow::unlimited,
                          [&](const FrameOutputs& outputs, Completion::output_ports_type& ports) {
                            bool frame_done = false;
                            {
                              std::lock_guard lock(completion_mutex);
                              if (++finished_per_frame[outputs.frame] == kept_count) {
                                finished_per_frame.erase(outputs.frame);
                                frame_done = true;
                              }
                            }
                            if (!frame_done) return;
                            const int done = ++frames_completed_;
                            if (options_.on_frame_done && !failed_.load()) options_.on_frame_done(done, info.frame_count());
                            std::get<0>(ports).try_put(flow::continue_msg());
                          });
    for (flow::sender<FrameOutputs>* node : finished) flow::make_edge(*node, completion);
    flow::make_edge(flow::output_port<0>(completion), limiter.decrementer());

    // Frame 0 of every delayed input receives the port's initial (empty) value.
    for (const Edge& e : pipeline_.edges)
      if (e.delay == 1) gathers[profile_index_.at(e.to.node)]->try_put(PortMessage{e.to.port_index, first, {}, false});

    clock.activate();
    graph.wait_for_all();
    if (failed_.load()) {
      // Failed frames count as finished for the limiter but not for the caller.
      std::lock_guard lock(failure_mutex_);
      frames_completed_.store(std::min(frames_completed_.load(), failure_ ? failure_->frame - first : 0));
    }
  }

  // Completes a frame's outputs with the other processes' rows without holding a worker
  // thread: the channel calls back when the rows are in, and the frame goes on from there.
  template <class Gateway>
  void exchange_bands(int node_index, BandState& state, const FrameOutputs& outputs, Gateway& gateway) {
    if (outputs.failed || outputs.band_seconds < 0) {
      gateway.try_put(outputs);
      return;
    }
    BandExchange exchange;
    for (const Value& value : *outputs.values)
      if (!value.empty() && value.type->rows)
        for (const RowSpan& span : value.type->rows(value.data.get())) exchange.buffers.push_back(span);
    exchange.bands = outputs.bands;
    exchange.seconds = outputs.band_seconds;
    gateway.reserve_wait();
    exchange.done = [this, node_index, &state, outputs, &gateway](std::vector<double> seconds, std::string error) {
      FrameOutputs completed = outputs;
      if (!error.empty()) {
        record_failure(node_index, outputs.frame, error);
        completed = FrameOutputs{outputs.frame, nullptr, true};
      } else {
        std::lock_guard lock(state.mutex);
        state.measured[outputs.frame] = {outputs.bands, std::move(seconds)};
      }
      gateway.try_put(completed);
      gateway.release_wait();
    };
    state.channel->post(std::move(exchange));
  }

  Pipeline& pipeline_;
  const RunOptions& options_;
  std::vector<int> kept_;               // pipeline node index per kept instance
  std::map<int, int> profile_index_;    // pipeline node index -> kept index
  std::vector<NodeState> states_;
  std::vector<std::unique_ptr<BandState>> band_states_;  // by kept index; null: not rendered by band
  std::unique_ptr<Profile> profile_;
  std::atomic<bool> failed_{false};
  std::atomic<int> failed_from_{std::numeric_limits<int>::max()};  // earliest failed frame
  std::mutex failure_mutex_;
  std::optional<RunFailure> failure_;
  std::atomic<int> frames_completed_{0};
  bool single_worker_ = false;
};

RunResult run_pipeline(Pipeline& pipeline, const RunOptions& options) {
  Executor executor(pipeline, options);
  return executor.run();
}

}  // namespace r2m::graph
