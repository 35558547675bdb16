// The framework on its own, with small test node types: loading stages, joins by frame,
// back-edges, caching, pruning, frames in flight, failures and determinism.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "graph/executor.h"
#include "graph/harness.h"
#include "graph/output_files.h"
#include "graph/pipeline.h"

namespace r2m::graph {

struct TestNumber {
  double value = 0;
};
struct TestText {
  std::string text;
};

}  // namespace r2m::graph

R2M_PAYLOAD_TYPE(r2m::graph::TestNumber, "test_number", "a number, for framework tests")
R2M_PAYLOAD_TYPE(r2m::graph::TestText, "test_text", "a string, for framework tests")

namespace r2m::graph {
namespace {

std::atomic<int> frames_open{0};
std::atomic<int> max_frames_open{0};

// Emits frame * step, or a constant (with a content key) when `constant` is set.
class Source : public Node {
 public:
  explicit Source(const NodeSetup& setup) : setup_(setup) {}
  void process(Context& context) override {
    const int open = ++frames_open;
    int seen = max_frames_open.load();
    while (open > seen && !max_frames_open.compare_exchange_weak(seen, open)) {
    }
    if (setup_.parameters.boolean("constant")) {
      context.output("value", std::make_shared<const TestNumber>(TestNumber{7}), 7);
    } else {
      const double v = context.frame() * setup_.parameters.real("step", context.frame());
      context.output("value", std::make_shared<const TestNumber>(TestNumber{v}));
    }
    context.counter("emitted", 1);
  }
  const NodeSetup& setup_;
};

const NodeDescriptor source_descriptor{
    .type_name = "test_source",
    .doc = "emits frame x step",
    .outputs = {port<TestNumber>("value", "the number")},
    .parameters = {{.name = "step", .kind = ParamKind::real, .default_value = "1", .min = -100, .max = 100,
                    .doc = "multiplier", .schedulable = true},
                   {.name = "constant", .kind = ParamKind::boolean, .default_value = "false", .doc = "emit 7 always"}},
    .create = &create_node<Source>};

class Add : public Node {
 public:
  explicit Add(const NodeSetup&) {}
  void process(Context& context) override {
    auto a = context.input<TestNumber>("a");
    auto b = context.input<TestNumber>("b");
    context.output("sum", std::make_shared<const TestNumber>(TestNumber{(a ? a->value : 0) + (b ? b->value : 0)}));
  }
};

const NodeDescriptor add_descriptor{.type_name = "test_add",
                                    .doc = "a + b",
                                    .inputs = {port<TestNumber>("a", "first"), optional_port<TestNumber>("b", "second")},
                                    .outputs = {port<TestNumber>("sum", "a + b")},
                                    .create = &create_node<Add>};

// total(t) = value(t) + total(t-1), with total(-1) = 0: the back-edge's initial value.
class Accumulate : public Node {
 public:
  explicit Accumulate(const NodeSetup&) {}
  void process(Context& context) override {
    auto value = context.input<TestNumber>("value");
    auto previous = context.input<TestNumber>("previous");
    context.output("total", std::make_shared<const TestNumber>(TestNumber{value->value + (previous ? previous->value : 0)}));
  }
};

const NodeDescriptor accumulate_descriptor{
    .type_name = "test_accumulate",
    .doc = "running sum",
    .inputs = {port<TestNumber>("value", "this frame"),
               delayed_port<TestNumber>("previous", "the total of the frame before", "frame 0 starts from zero")},
    .outputs = {port<TestNumber>("total", "running total")},
    .create = &create_node<Accumulate>};

std::mutex sink_mutex;
std::map<std::string, std::vector<std::pair<int, double>>> sink_values;
std::map<std::string, bool> sink_closed;

class Sink : public Node {
 public:
  explicit Sink(const NodeSetup& setup) : name_(setup.instance) {
    std::lock_guard lock(sink_mutex);
    sink_values[name_].clear();
    sink_closed[name_] = false;
  }
  void process(Context& context) override {
    auto value = context.input<TestNumber>("value");
    std::lock_guard lock(sink_mutex);
    sink_values[name_].emplace_back(context.frame(), value->value);
    context.frame_stat("value", value->value);
    --frames_open;
  }
  void close() override {
    std::lock_guard lock(sink_mutex);
    sink_closed[name_] = true;
  }
  std::string name_;
};

const NodeDescriptor sink_descriptor{.type_name = "test_sink",
                                     .doc = "records what it receives",
                                     .inputs = {port<TestNumber>("value", "recorded")},
                                     .side_effect = true,
                                     .stateful = true,
                                     .create = &create_node<Sink>};

class Fail : public Node {
 public:
  explicit Fail(const NodeSetup& setup) : at_(static_cast<int>(setup.parameters.integer("at"))) {}
  void process(Context& context) override {
    if (context.frame() == at_) throw NodeError("deliberate failure");
    context.output("value", context.input<TestNumber>("value"));
  }
  int at_;
};

const NodeDescriptor fail_descriptor{.type_name = "test_fail",
                                     .doc = "passes values on, throws at one frame",
                                     .inputs = {port<TestNumber>("value", "in")},
                                     .outputs = {port<TestNumber>("value", "out")},
                                     .parameters = {{.name = "at", .kind = ParamKind::integer, .default_value = "3",
                                                     .min = 0, .max = 1000, .doc = "frame that fails"}},
                                     .create = &create_node<Fail>};

class Text : public Node {
 public:
  explicit Text(const NodeSetup&) {}
  void process(Context& context) override { context.output("text", std::make_shared<const TestText>()); }
};

const NodeDescriptor text_descriptor{.type_name = "test_text_source",
                                     .doc = "emits text",
                                     .outputs = {port<TestText>("text", "text")},
                                     .parameters = {{.name = "gop.n", .kind = ParamKind::integer, .default_value = "12",
                                                     .min = 1, .max = 100, .doc = "grouped"},
                                                    {.name = "mode", .kind = ParamKind::choice, .default_value = "a",
                                                     .choices = {"a", "b"}, .doc = "a choice"}},
                                     .create = &create_node<Text>};

// Emits the frame on `value`, and on `twice` only when something consumes it; records what
// it was told at construction.
std::map<std::string, bool> pair_twice_connected;

class Pair : public Node {
 public:
  explicit Pair(const NodeSetup& setup) : twice_(setup.output_connected("twice")) {
    pair_twice_connected[setup.instance] = twice_;
  }
  void process(Context& context) override {
    context.output("value", std::make_shared<const TestNumber>(TestNumber{double(context.frame())}));
    if (twice_) context.output("twice", std::make_shared<const TestNumber>(TestNumber{2.0 * context.frame()}));
  }
  bool twice_;
};

const NodeDescriptor pair_descriptor{.type_name = "test_pair",
                                     .doc = "frame and twice the frame",
                                     .outputs = {port<TestNumber>("value", "the frame"),
                                                 port<TestNumber>("twice", "twice the frame")},
                                     .create = &create_node<Pair>};

// Passes its input on and dumps it: a 1x1 PFM of the value and a 1x1 grey PNG.
class Dumping : public Node {
 public:
  explicit Dumping(const NodeSetup&) {}
  void process(Context& context) override {
    auto value = context.input<TestNumber>("value");
    if (context.dump_wanted(DumpKind::aux, "value"))
      context.dump(DumpKind::aux, "value", 1, 1, 1, {static_cast<float>(value->value)});
    const auto grey = static_cast<std::uint8_t>(value->value);
    context.dump(DumpKind::map, "value", 1, 1, {grey, grey, grey});
    context.output("value", value);
  }
};

const NodeDescriptor dumping_descriptor{.type_name = "test_dumping",
                                        .doc = "passes values on and dumps them",
                                        .inputs = {port<TestNumber>("value", "in")},
                                        .outputs = {port<TestNumber>("value", "out")},
                                        .dumps = {{"value", DumpKind::aux, "the value"},
                                                  {"value", DumpKind::map, "the value as grey"}},
                                        .create = &create_node<Dumping>};

// Emits the number of the TestNumber service the run provides.
class ServiceSource : public Node {
 public:
  explicit ServiceSource(const NodeSetup& setup) : number_(setup.service<TestNumber>()) {
    if (!number_) throw NodeError("no number provided");
  }
  void process(Context& context) override {
    context.output("value", std::shared_ptr<const TestNumber>(number_), static_cast<std::uint64_t>(number_->value));
  }
  std::shared_ptr<TestNumber> number_;
};

const NodeDescriptor service_source_descriptor{.type_name = "test_service_source",
                                               .doc = "emits the provided number",
                                               .outputs = {port<TestNumber>("value", "the number")},
                                               .create = &create_node<ServiceSource>};

Registry test_registry() {
  Registry registry;
  for (const NodeDescriptor* d : {&source_descriptor, &add_descriptor, &accumulate_descriptor, &sink_descriptor,
                                  &fail_descriptor, &text_descriptor, &pair_descriptor, &dumping_descriptor,
                                  &service_source_descriptor})
    registry.add(*d);
  return registry;
}

Pipeline load_text(const std::string& yaml, Diagnostics& diagnostics, OutputFiles* files = nullptr,
                   const Services* services = nullptr) {
  static Registry registry = test_registry();
  PipelineLoader loader(registry);
  Pipeline pipeline = loader.parse_text(yaml, "test.yaml", diagnostics);
  loader.create(pipeline, diagnostics);
  loader.apply_parameters(pipeline, {}, diagnostics);
  loader.link(pipeline, diagnostics);
  loader.validate(pipeline, diagnostics);
  if (diagnostics.empty()) loader.instantiate(pipeline, files, diagnostics, services);
  return pipeline;
}

RunResult run_text(const std::string& yaml, int threads = 0) {
  Diagnostics diagnostics;
  Pipeline pipeline = load_text(yaml, diagnostics);
  EXPECT_TRUE(diagnostics.empty()) << diagnostics.format();
  RunOptions options;
  options.threads = threads;
  return run_pipeline(pipeline, options);
}

std::string errors_of(const std::string& yaml) {
  Diagnostics diagnostics;
  load_text(yaml, diagnostics);
  return diagnostics.format();
}

TEST(Graph, JoinsInputsByFrameAndRunsInOrder) {
  const RunResult result = run_text(R"(
frames: 20
nodes:
  x: {type: test_source, step: 2}
  y: {type: test_source, step: 3}
  add: {type: test_add}
  out: {type: test_sink}
edges:
  - x -> add.a
  - y -> add.b
  - add -> out
)");
  ASSERT_FALSE(result.failure) << result.failure->format();
  const auto& values = sink_values["out"];
  ASSERT_EQ(values.size(), 20u);
  for (int f = 0; f < 20; ++f) {
    EXPECT_EQ(values[f].first, f);
    EXPECT_DOUBLE_EQ(values[f].second, 5.0 * f);
  }
  EXPECT_TRUE(sink_closed["out"]);
  EXPECT_EQ(result.frames_completed, 20);
}

TEST(Graph, BackEdgeCarriesFrameTToFrameTPlusOneWithInitialValue) {
  const RunResult result = run_text(R"(
frames: 10
nodes:
  x: {type: test_source}
  sum: {type: test_accumulate}
  out: {type: test_sink}
edges:
  - x -> sum.value
  - "sum.total -> sum.previous {delay: 1}"
  - sum -> out
)");
  ASSERT_FALSE(result.failure);
  const auto& values = sink_values["out"];
  ASSERT_EQ(values.size(), 10u);
  for (int f = 0; f < 10; ++f) EXPECT_DOUBLE_EQ(values[f].second, f * (f + 1) / 2.0);
}

TEST(Graph, UnchangedInputsAreCachedNotRerun) {
  const RunResult result = run_text(R"(
frames: 8
nodes:
  x: {type: test_source, constant: true}
  add: {type: test_add}
  out: {type: test_sink}
edges:
  - x -> add.a
  - add -> out
)");
  ASSERT_FALSE(result.failure);
  int cached = 0, ran = 0;
  for (const ExecutionRecord& r : result.profile->records())
    if (result.profile->nodes()[r.node].name == "add") (r.cached ? cached : ran)++;
  EXPECT_EQ(ran, 1);
  EXPECT_EQ(cached, 7);
  for (const auto& [frame, value] : sink_values["out"]) EXPECT_DOUBLE_EQ(value, 7);
}

std::string file_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(Graph, TheFrameworkWritesDumpsOfCachedFramesToo) {
  const std::filesystem::path directory = std::filesystem::temp_directory_path() / fmt::format("r2m-dumps-{}", ::getpid());
  std::filesystem::remove_all(directory);
  OutputFiles files(directory, DumpOptions{.aux = true, .maps = true});
  Diagnostics diagnostics;
  Pipeline pipeline = load_text(R"(
frames: 4
nodes:
  x: {type: test_source, constant: true}
  dump: {type: test_dumping}
  out: {type: test_sink}
edges:
  - x -> dump
  - dump -> out
)", diagnostics, &files);
  ASSERT_TRUE(diagnostics.empty()) << diagnostics.format();
  const RunResult result = run_pipeline(pipeline, RunOptions{});
  ASSERT_FALSE(result.failure) << result.failure->format();
  int cached = 0;
  for (const ExecutionRecord& r : result.profile->records())
    if (result.profile->nodes()[r.node].name == "dump" && r.cached) ++cached;
  EXPECT_EQ(cached, 3);
  const std::string pfm = file_bytes(directory / "aux" / "0000_value.pfm");
  const std::string png = file_bytes(directory / "maps" / "0000_value.png");
  EXPECT_EQ(pfm, "Pf\n1 1\n-1.0\n" + std::string("\x00\x00\xe0\x40", 4));  // 7.0f, little-endian
  ASSERT_FALSE(png.empty());
  for (int frame = 1; frame < 4; ++frame) {
    EXPECT_EQ(file_bytes(directory / "aux" / fmt::format("{:04d}_value.pfm", frame)), pfm) << "frame " << frame;
    EXPECT_EQ(file_bytes(directory / "maps" / fmt::format("{:04d}_value.png", frame)), png) << "frame " << frame;
  }
  std::filesystem::remove_all(directory);
}

TEST(Graph, ADumpNodesDidNotDeclareIsANodeBug) {
  const NodeDescriptor descriptor{.type_name = "test_undeclared",
                                  .doc = "dumps what it did not declare",
                                  .create = [](const NodeSetup&) -> std::unique_ptr<Node> {
                                    struct Undeclared : Node {
                                      void process(Context& context) override {
                                        context.dump(DumpKind::aux, "nothing", 1, 1, 1, {0.0f});
                                      }
                                    };
                                    return std::make_unique<Undeclared>();
                                  }};
  NodeHarness harness(descriptor);
  EXPECT_THROW(harness.run(0), std::logic_error);
}

TEST(Graph, NodesFindTheServicesOfTheirRunAndTheHookSeesEachProcessedFrame) {
  Services services;
  services.provide(std::make_shared<TestNumber>(TestNumber{5}));
  Diagnostics diagnostics;
  const std::string yaml = R"(
frames: 3
nodes:
  x: {type: test_service_source}
  add: {type: test_add}
  out: {type: test_sink}
edges:
  - x -> add.a
  - add -> out
)";
  load_text(yaml, diagnostics);
  EXPECT_NE(diagnostics.format().find("no number provided"), std::string::npos) << diagnostics.format();
  Diagnostics with_services;
  Pipeline pipeline = load_text(yaml, with_services, nullptr, &services);
  ASSERT_TRUE(with_services.empty()) << with_services.format();
  std::mutex mutex;
  std::vector<std::pair<std::string, int>> processed;
  RunOptions options;
  options.on_node_processed = [&](const Context& context, double ms) {
    EXPECT_GE(ms, 0.0);
    std::lock_guard lock(mutex);
    processed.emplace_back(context.setup().instance, context.frame());
  };
  const RunResult result = run_pipeline(pipeline, options);
  ASSERT_FALSE(result.failure) << result.failure->format();
  for (const auto& [frame, value] : sink_values["out"]) EXPECT_DOUBLE_EQ(value, 5);
  std::sort(processed.begin(), processed.end());
  // x is a source and runs every frame; add sees the same value and is cached after frame 0.
  const std::vector<std::pair<std::string, int>> expected{{"add", 0}, {"out", 0}, {"out", 1}, {"out", 2},
                                                          {"x", 0},   {"x", 1},   {"x", 2}};
  EXPECT_EQ(processed, expected);
}

TEST(Graph, ScheduledParameterChangeRerunsNode) {
  const RunResult result = run_text(R"(
frames: 6
nodes:
  x: {type: test_source, step: {schedule: {0: 1, 3: 10}}}
  out: {type: test_sink}
edges:
  - x -> out
)");
  ASSERT_FALSE(result.failure);
  const auto& values = sink_values["out"];
  EXPECT_DOUBLE_EQ(values[2].second, 2);
  EXPECT_DOUBLE_EQ(values[4].second, 40);
}

TEST(Graph, NodesThatReachNoSinkArePruned) {
  Diagnostics diagnostics;
  Pipeline pipeline = load_text(R"(
frames: 3
nodes:
  x: {type: test_source}
  lonely: {type: test_add}
  out: {type: test_sink}
edges:
  - x -> out
  - x -> lonely.a
)",
                                diagnostics);
  ASSERT_TRUE(diagnostics.empty()) << diagnostics.format();
  EXPECT_TRUE(pipeline.nodes[pipeline.find_node("lonely")].pruned);
  EXPECT_FALSE(pipeline.nodes[pipeline.find_node("x")].pruned);
  ASSERT_EQ(pipeline.notes.size(), 1u);
  EXPECT_NE(pipeline.notes[0].find("lonely"), std::string::npos);
}

TEST(Graph, AnOutputFeedingOnlyPrunedNodesIsUnconnected) {
  Diagnostics diagnostics;
  Pipeline pipeline = load_text(R"(
frames: 3
nodes:
  p: {type: test_pair}
  lonely: {type: test_add}
  out: {type: test_sink}
edges:
  - p.value -> out
  - p.twice -> lonely.a
)",
                                diagnostics);
  ASSERT_TRUE(diagnostics.empty()) << diagnostics.format();
  ASSERT_TRUE(pipeline.nodes[pipeline.find_node("lonely")].pruned);
  const NodeSetup& setup = pipeline.nodes[pipeline.find_node("p")].setup;
  EXPECT_TRUE(setup.output_connected("value"));
  EXPECT_FALSE(setup.output_connected("twice"));
  EXPECT_FALSE(pair_twice_connected.at("p"));
  // Leaving the unconsumed output empty is no failure.
  const RunResult result = run_pipeline(pipeline, {});
  EXPECT_FALSE(result.failure);

  Pipeline consumed = load_text(R"(
frames: 3
nodes:
  p: {type: test_pair}
  out: {type: test_sink}
  twice: {type: test_sink}
edges:
  - p.value -> out
  - p.twice -> twice
)",
                                diagnostics);
  ASSERT_TRUE(diagnostics.empty()) << diagnostics.format();
  EXPECT_TRUE(pair_twice_connected.at("p"));
}

TEST(Graph, FramesInFlightAreBounded) {
  for (int limit : {1, 3}) {
    max_frames_open = 0;
    frames_open = 0;
    const RunResult result = run_text(fmt::format(R"(
frames: 30
max_frames_in_flight: {}
nodes:
  x: {{type: test_source}}
  out: {{type: test_sink}}
edges:
  - x -> out
)",
                                                  limit));
    ASSERT_FALSE(result.failure);
    EXPECT_LE(max_frames_open.load(), limit);
  }
}

TEST(Graph, FailureNamesNodeAndFrameAndClosesSinks) {
  const RunResult result = run_text(R"(
frames: 10
nodes:
  x: {type: test_source}
  broken: {type: test_fail, at: 4}
  out: {type: test_sink}
edges:
  - x -> broken
  - broken -> out
)");
  ASSERT_TRUE(result.failure);
  EXPECT_EQ(result.failure->format(), "node 'broken' (test_fail) failed at frame 4: deliberate failure");
  EXPECT_TRUE(sink_closed["out"]);
  const auto& values = sink_values["out"];
  ASSERT_EQ(values.size(), 4u);  // frames 0..3 were delivered, in order
  for (int f = 0; f < 4; ++f) EXPECT_EQ(values[f].first, f);
}

TEST(Graph, ResultsDoNotDependOnThreadCount) {
  const std::string yaml = R"(
frames: 25
nodes:
  x: {type: test_source, step: 0.1}
  y: {type: test_source, step: 0.7}
  add: {type: test_add}
  sum: {type: test_accumulate}
  out: {type: test_sink}
edges:
  - x -> add.a
  - y -> add.b
  - add -> sum.value
  - "sum.total -> sum.previous {delay: 1}"
  - sum -> out
)";
  run_text(yaml, 1);
  const auto one = sink_values["out"];
  run_text(yaml, 2);
  EXPECT_EQ(one, sink_values["out"]);
}

TEST(Graph, ProfileHasRecordsPerNodeAndFrame) {
  const RunResult result = run_text(R"(
frames: 5
nodes:
  x: {type: test_source}
  out: {type: test_sink}
edges:
  - x -> out
)");
  EXPECT_EQ(result.profile->records().size(), 10u);
  const CriticalPath path = result.profile->critical_path();
  EXPECT_GT(path.work_ms, 0);
  EXPECT_GE(path.work_ms + 1e-9, path.length_ms);
  EXPECT_FALSE(path.chain.empty());
  EXPECT_NE(result.profile->summary_table().find("test_source"), std::string::npos);
}

struct BadPipeline {
  const char* yaml;
  const char* expected;
};

class InvalidPipeline : public ::testing::TestWithParam<BadPipeline> {};

TEST_P(InvalidPipeline, ReportsExpectedMessage) {
  const std::string errors = errors_of(GetParam().yaml);
  EXPECT_NE(errors.find(GetParam().expected), std::string::npos) << errors;
}

INSTANTIATE_TEST_SUITE_P(
    Framework, InvalidPipeline,
    ::testing::Values(
        BadPipeline{"nodes:\n  x: {type: test_sorce}\n  out: {type: test_sink}\nedges:\n  - x -> out\n",
                    "test.yaml:2:3: error: unknown node type 'test_sorce' for node 'x'; did you mean 'test_source'?"},
        BadPipeline{"nodes:\n  x: {type: test_source, stepp: 2}\n  out: {type: test_sink}\nedges:\n  - x -> out\n",
                    "test.yaml:2:26: error: unknown parameter 'stepp' for node 'x' (test_source); did you mean 'step'?"},
        BadPipeline{"nodes:\n  x: {type: test_source, step: 1000}\n  out: {type: test_sink}\nedges:\n  - x -> out\n",
                    "parameter 'step' of node 'x' (test_source) is 1000, outside its range -100..100"},
        BadPipeline{"nodes:\n  x: {type: test_source, step: abc}\n  out: {type: test_sink}\nedges:\n  - x -> out\n",
                    "parameter 'step' of node 'x' (test_source) expects a real, got 'abc'"},
        BadPipeline{"nodes:\n  x: {type: test_source}\n  out: {type: test_sink}\nedges:\n  - x.nope -> out\n",
                    "node 'x' (test_source) has no output port 'nope'; its outputs: value (test_number)"},
        BadPipeline{"nodes:\n  t: {type: test_text_source}\n  out: {type: test_sink}\nedges:\n  - t.text -> out.value\n",
                    "type mismatch: t.text (test_text) -> out.value (test_number)"},
        BadPipeline{"nodes:\n  x: {type: test_source}\n  out: {type: test_sink}\n",
                    "required input out.value (test_number) of node 'out' (test_sink) is not connected"},
        BadPipeline{"nodes:\n  x: {type: test_source}\n  y: {type: test_source}\n  out: {type: test_sink}\nedges:\n"
                    "  - x -> out\n  - y -> out\n",
                    "input out.value (test_number) has two sources: x.value (line 6) and y.value"},
        BadPipeline{"nodes:\n  x: {type: test_source}\n  a: {type: test_add}\n  b: {type: test_add}\n  out: {type: "
                    "test_sink}\nedges:\n  - x -> a.a\n  - a -> b.a\n  - b -> a.b\n  - b -> out\n",
                    "cycle without a delayed edge: a -> b -> a"},
        BadPipeline{"nodes:\n  x: {type: test_source}\n  a: {type: test_add}\n  out: {type: test_sink}\nedges:\n"
                    "  - x -> a.a\n  - \"a -> a.b {delay: 1}\"\n  - a -> out\n",
                    "input a.b (test_number) takes no delayed edge"},
        BadPipeline{"nodes:\n  t: {type: test_text_source, mode: c}\n  x: {type: test_source}\n  out: {type: test_sink}\n"
                    "edges:\n  - x -> out\n",
                    "parameter 'mode' of node 't' (test_text_source) is 'c', not one of: a, b"},
        BadPipeline{"nodes:\n  t: {type: test_text_source, gop: {n: 0}}\n  x: {type: test_source}\n  out: {type: "
                    "test_sink}\nedges:\n  - x -> out\n",
                    "parameter 'gop.n' of node 't' (test_text_source) is 0, outside its range 1..100"},
        BadPipeline{"nodes:\n  x: {type: test_source}\n  a: {type: test_add}\nedges:\n  - x -> a.a\n",
                    "the pipeline has no sink"},
        BadPipeline{"scene: nowhere/missing.yaml\nnodes:\n  x: {type: test_source}\n  out: {type: test_sink}\nedges:\n"
                    "  - x -> out\n",
                    "test.yaml:1:8: error: scene file 'nowhere/missing.yaml' not found"},
        BadPipeline{"nodes:\n  x: {type: test_source}\n  out: {type: test_sink}\nedges:\n  - x => out\n",
                    "edge 'x => out' must have the form \"source -> target\""},
        BadPipeline{"nodes:\n  x: {type: test_source}\n  out: {type: test_sink}\nedges:\n  - x -> outt\n",
                    "edge names node 'outt', which the pipeline does not define; did you mean 'out'?"},
        BadPipeline{"nodes:\n  x: {type: test_source}\n  out: {type: test_sink}\nedges:\n  - x -> out {delay: 1}\n",
                    "quote the whole edge"},
        BadPipeline{"nodez:\n  x: {type: test_source}\n", "unknown pipeline key 'nodez'; did you mean 'nodes'?"},
        BadPipeline{"nodes: [\n", "test.yaml:2:1: error: YAML syntax"}));

}  // namespace
}  // namespace r2m::graph
