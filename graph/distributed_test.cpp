// The executor's side of a distributed run without MPI: several "processes" as threads in
// this one, joined by an in-memory cluster, each running the same pipeline with one worker
// thread. Nodes that render by band must see bands that tile the frame, and every process
// must end with the single-process values, however the processes' nodes interleave.
#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <thread>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "graph/cluster.h"
#include "graph/executor.h"
#include "graph/pipeline.h"

namespace r2m::graph {

// One value per pixel row.
struct TestRows {
  std::vector<std::int64_t> rows;
};

inline std::vector<RowSpan> test_rows_of(const TestRows& image) {
  return {{reinterpret_cast<std::byte*>(const_cast<std::int64_t*>(image.rows.data())), sizeof(std::int64_t),
           static_cast<int>(image.rows.size())}};
}

}  // namespace r2m::graph

R2M_PAYLOAD_TYPE_ROWS(r2m::graph::TestRows, "test_rows", "a value per pixel row, for distributed tests",
                      r2m::graph::test_rows_of)

namespace r2m::graph {
namespace {

// Row r of frame f is (f + 1) * 1000 + r * `scale`, computed only inside the band; the cost
// of a row grows with its index so that balancing by cost moves the boundary.
// The band's rows of an image `height` rows high, each after `spin(r)` iterations of busy work.
template <typename Spin>
std::shared_ptr<TestRows> rows_of_band(Context& context, int height, std::int64_t scale, Spin spin) {
  auto image = std::make_shared<TestRows>();
  image->rows.assign(static_cast<std::size_t>(height), 0);
  const RowBand band = context.band().clamped(height);
  volatile std::int64_t sink = 0;
  for (int r = band.begin; r < band.end; ++r) {
    for (int i = 0; i < spin(r); ++i) sink = sink + i;
    image->rows[static_cast<std::size_t>(r)] = (context.frame() + 1) * 1000 + r * scale;
  }
  return image;
}

class BandRows : public Node {
 public:
  explicit BandRows(const NodeSetup& setup)
      : height_(setup.pipeline->height), scale_(setup.parameters.integer("scale")) {}
  void process(Context& context) override {
    context.output<TestRows>("rows", rows_of_band(context, height_, scale_, [](int r) { return r * 2000; }));
  }
  bool renders_by_band() const override { return true; }

 private:
  int height_;
  std::int64_t scale_;
};

const NodeDescriptor band_rows_descriptor{
    .type_name = "test_band_rows",
    .doc = "a value per row, by band",
    .outputs = {port<TestRows>("rows", "the rows")},
    .parameters = {{.name = "scale", .kind = ParamKind::integer, .default_value = "1", .min = 1, .max = 100,
                    .doc = "row multiplier"}},
    .create = &create_node<BandRows>};

// Rows of equal CPU cost, after which the node sleeps `sleep_ms`: wall time that is not work,
// like the time another program has the core on a shared machine.
class SleepyBandRows : public Node {
 public:
  explicit SleepyBandRows(const NodeSetup& setup)
      : height_(setup.pipeline->height), sleep_ms_(static_cast<int>(setup.parameters.integer("sleep_ms"))) {}
  void process(Context& context) override {
    auto image = rows_of_band(context, height_, 1, [](int) { return 200000; });
    std::this_thread::sleep_for(std::chrono::milliseconds(sleep_ms_));
    context.output<TestRows>("rows", std::move(image));
  }
  bool renders_by_band() const override { return true; }

 private:
  int height_;
  int sleep_ms_;
};

const NodeDescriptor sleepy_band_rows_descriptor{
    .type_name = "test_sleepy_band_rows",
    .doc = "rows of equal cost by band, then a sleep",
    .outputs = {port<TestRows>("rows", "the rows")},
    .parameters = {{.name = "sleep_ms", .kind = ParamKind::integer, .default_value = "0", .min = 0, .max = 1000,
                    .doc = "sleep after the rows"}},
    .create = &create_node<SleepyBandRows>};

// The sum of every row of both inputs, per frame, for the test to compare.
std::mutex sums_mutex;
std::map<int, std::map<int, std::int64_t>> sums;  // process -> frame -> sum

class RowsSum : public Node {
 public:
  explicit RowsSum(const NodeSetup& setup) : process_(static_cast<int>(setup.parameters.integer("process"))) {}
  void process(Context& context) override {
    std::int64_t sum = 0;
    for (const char* port : {"a", "b"})
      for (std::size_t r = 0; r < context.input<TestRows>(port)->rows.size(); ++r)
        sum += context.input<TestRows>(port)->rows[r] * static_cast<std::int64_t>(r + 1);
    std::lock_guard lock(sums_mutex);
    sums[process_][context.frame()] = sum;
  }

 private:
  int process_;
};

const NodeDescriptor rows_sum_descriptor{
    .type_name = "test_rows_sum",
    .doc = "records the weighted sum of its inputs' rows",
    .inputs = {port<TestRows>("a", "rows"), port<TestRows>("b", "rows")},
    .parameters = {{.name = "process", .kind = ParamKind::integer, .default_value = "0", .min = 0, .max = 64,
                    .doc = "which process records"}},
    .side_effect = true,
    .stateful = true,
    .create = &create_node<RowsSum>};

// Processes as threads: an exchange completes once every process posted its turn on the
// channel, each buffer then holding every process's band.
class Hub {
 public:
  explicit Hub(int processes) : processes_(processes) {}
  ~Hub() {
    for (std::thread& t : callbacks_) t.join();
  }
  int processes() const { return processes_; }

  void post(int channel, int rank, BandExchange exchange) {
    std::vector<BandExchange> complete;
    {
      std::lock_guard lock(mutex_);
      Turn& turn = turns_[channel][sequence_[{channel, rank}]++];
      turn.posted.resize(static_cast<std::size_t>(processes_));
      turn.posted[static_cast<std::size_t>(rank)] = std::move(exchange);
      if (++turn.count < processes_) return;
      complete = std::move(turn.posted);
    }
    std::vector<double> seconds;
    for (const BandExchange& e : complete) seconds.push_back(e.seconds);
    for (int from = 0; from < processes_; ++from)
      for (int to = 0; to < processes_; ++to) {
        if (from == to) continue;
        const BandExchange& source = complete[static_cast<std::size_t>(from)];
        const BandExchange& target = complete[static_cast<std::size_t>(to)];
        for (std::size_t b = 0; b < source.buffers.size(); ++b) {
          const RowBand band = source.bands[static_cast<std::size_t>(from)].clamped(source.buffers[b].rows);
          std::copy_n(source.buffers[b].first + band.begin * source.buffers[b].row_bytes,
                      band.rows() * source.buffers[b].row_bytes,
                      target.buffers[b].first + band.begin * target.buffers[b].row_bytes);
        }
      }
    // Called back from another thread, as an MPI progress thread would.
    std::lock_guard lock(mutex_);
    callbacks_.emplace_back([complete = std::move(complete), seconds]() mutable {
      for (BandExchange& e : complete) e.done(seconds, {});
    });
  }

 private:
  struct Turn {
    std::vector<BandExchange> posted;
    int count = 0;
  };
  int processes_;
  std::mutex mutex_;
  std::map<int, std::map<int, Turn>> turns_;
  std::map<std::pair<int, int>, int> sequence_;
  std::vector<std::thread> callbacks_;
};

class HubChannel : public BandChannel {
 public:
  HubChannel(Hub& hub, int channel, int rank) : hub_(hub), channel_(channel), rank_(rank) {}
  void post(BandExchange exchange) override { hub_.post(channel_, rank_, std::move(exchange)); }

 private:
  Hub& hub_;
  int channel_, rank_;
};

class HubCluster : public Cluster {
 public:
  HubCluster(Hub& hub, int rank) : hub_(hub), rank_(rank) {}
  int rank() const override { return rank_; }
  int size() const override { return hub_.processes(); }
  std::unique_ptr<BandChannel> open_channel(const std::string&) override {
    return std::make_unique<HubChannel>(hub_, channels_++, rank_);
  }
  ExchangeTotals totals() const override { return {}; }
  ExchangeTotals totals_of_all() const override { return {}; }
  void mark_failed() override {}

 private:
  Hub& hub_;
  int rank_;
  int channels_ = 0;
};

Registry band_registry() {
  Registry registry;
  registry.add(band_rows_descriptor);
  registry.add(rows_sum_descriptor);
  registry.add(sleepy_band_rows_descriptor);
  return registry;
}

Pipeline load_test_pipeline(const std::string& text) {
  static Registry registry = band_registry();
  PipelineLoader loader(registry);
  Diagnostics diagnostics;
  Pipeline pipeline = loader.parse_text(text, "band.yaml", diagnostics);
  loader.create(pipeline, diagnostics);
  loader.apply_parameters(pipeline, {}, diagnostics);
  loader.link(pipeline, diagnostics);
  loader.validate(pipeline, diagnostics);
  loader.instantiate(pipeline, nullptr, diagnostics);
  EXPECT_TRUE(diagnostics.empty()) << diagnostics.format();
  return pipeline;
}

// Two band nodes, so a process with one worker may run either first.
RunResult run_process(Cluster* cluster, int process, bool balance_by_cost) {
  Pipeline pipeline = load_test_pipeline(fmt::format(R"(
frames: 10
resolution: [16, 160]
max_frames_in_flight: 2
nodes:
  first: {{type: test_band_rows, scale: 1}}
  second: {{type: test_band_rows, scale: 3}}
  sum: {{type: test_rows_sum, process: {}}}
edges:
  - first -> sum.a
  - second -> sum.b
)",
                                                 process));
  RunOptions options;
  options.threads = 1;
  options.cluster = cluster;
  options.balance_by_cost = balance_by_cost;
  return run_pipeline(pipeline, options);
}

void expect_every_process_has_the_single_process_sums(int processes, bool balance_by_cost) {
  {
    std::lock_guard lock(sums_mutex);
    sums.clear();
  }
  const RunResult single = run_process(nullptr, 63, balance_by_cost);
  ASSERT_FALSE(single.failure);
  Hub hub(processes);
  std::vector<std::thread> threads;
  std::vector<RunResult> results(static_cast<std::size_t>(processes));
  std::vector<std::unique_ptr<HubCluster>> clusters;
  for (int p = 0; p < processes; ++p) clusters.push_back(std::make_unique<HubCluster>(hub, p));
  for (int p = 0; p < processes; ++p)
    threads.emplace_back([&, p] { results[static_cast<std::size_t>(p)] = run_process(clusters[p].get(), p, balance_by_cost); });
  for (std::thread& t : threads) t.join();
  std::lock_guard lock(sums_mutex);
  ASSERT_EQ(sums[63].size(), 10u);
  for (int p = 0; p < processes; ++p) {
    EXPECT_FALSE(results[static_cast<std::size_t>(p)].failure) << "process " << p;
    EXPECT_EQ(sums[p], sums[63]) << "process " << p;
  }
}

TEST(DistributedExecutor, EveryProcessEndsWithTheSingleProcessRowsEqualBands) {
  expect_every_process_has_the_single_process_sums(2, false);
}

TEST(DistributedExecutor, EveryProcessEndsWithTheSingleProcessRowsBandsByCost) {
  expect_every_process_has_the_single_process_sums(3, true);
}

// With one worker the bands follow the work, not the wall time: process 0 sleeps 30 ms a
// frame (as when another program holds its core), on rows that cost the same CPU everywhere,
// so the bands must stay equal, on average within the one macroblock row that CPU-time noise on a
// loaded machine can move (the full suite at load 4 measured 5.9 ms against ~5 ms for the same
// rows), in every frame within three (at load 10 one frame measured 6.4 ms and moved two).
// Balanced by wall time, process 0 would keep about 20 of its 80 rows against the 30 ms.
TEST(DistributedExecutor, BandsByCostFollowTheCpuTimeWithOneWorker) {
  Hub hub(2);
  std::vector<std::unique_ptr<HubCluster>> clusters;
  for (int p = 0; p < 2; ++p) clusters.push_back(std::make_unique<HubCluster>(hub, p));
  std::vector<RunResult> results(2);
  std::vector<std::thread> threads;
  for (int p = 0; p < 2; ++p)
    threads.emplace_back([&, p] {
      Pipeline pipeline = load_test_pipeline(fmt::format(R"(
frames: 8
resolution: [16, 160]
max_frames_in_flight: 2
nodes:
  rows: {{type: test_sleepy_band_rows, sleep_ms: {}}}
  sum: {{type: test_rows_sum, process: {}}}
edges:
  - rows -> sum.a
  - rows -> sum.b
)",
                                                         p == 0 ? 30 : 0, 10 + p));
      RunOptions options;
      options.threads = 1;
      options.cluster = clusters[static_cast<std::size_t>(p)].get();
      options.balance_by_cost = true;
      results[static_cast<std::size_t>(p)] = run_pipeline(pipeline, options);
    });
  for (std::thread& t : threads) t.join();
  for (int p = 0; p < 2; ++p) ASSERT_FALSE(results[static_cast<std::size_t>(p)].failure) << "process " << p;
  int frames = 0;
  double band_sum = 0.0;
  for (const ExecutionRecord& record : results[0].profile->records()) {
    if (results[0].profile->nodes()[record.node].name != "rows") continue;
    ++frames;
    for (const auto& [name, value] : record.counters) {
      if (name != "band_rows") continue;
      band_sum += value;
      EXPECT_NEAR(value, 80, 3 * kBandRowAlignment) << "frame " << record.frame << ": " << record.thread_cpu_ns / 1e6
                                                    << " ms CPU, " << record.ms() << " ms wall";
    }
  }
  EXPECT_EQ(frames, 8);
  EXPECT_NEAR(band_sum / std::max(frames, 1), 80, kBandRowAlignment);
}

}  // namespace
}  // namespace r2m::graph
