#include "nodes/perceptual/dct_threshold.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>

#include "graph/harness.h"
#include "graph/output_files.h"
#include "nodes/codec/codec_payloads.h"
#include "nodes/image/image_payloads.h"
#include "nodes/masking/threshold_model.h"
#include "nodes/perceptual/perceptual_payloads.h"
#include "nodes/perceptual/threshold_maps.h"
#include "nodes/masking/threshold_model.h"
#include "tests/reference_dct.h"

namespace r2m::perceptual {
namespace {

// A textured display frame and the DCT an encoder would publish for it at `qscale`.
struct Inputs {
  std::shared_ptr<image::DisplayFrame> display;
  std::shared_ptr<masking::LumaDct> dct;
};

Inputs make_inputs(int frame, int width, int height, int qscale, int seed) {
  Inputs in;
  in.display = std::make_shared<image::DisplayFrame>();
  in.display->frame = frame;
  in.display->yuv = image::YuvFrame(width, height);
  in.display->luminance.resize(static_cast<std::size_t>(width) * height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * width + x;
      const int code = 40 + (x * 5 + y * 3) % 150 + ((x * 7 + y * 13 + seed) % 11) * 4;
      in.display->yuv.y[p] = static_cast<std::uint8_t>(std::min(code, 235));
      in.display->luminance[p] = in.display->tone_curve.luma_code_to_linear(in.display->yuv.y[p]);
    }
  in.dct = std::make_shared<masking::LumaDct>(
      r2m::testing::reference_luma_dct(in.display->yuv.y, width, height, qscale, masking::mpeg2_default_intra_matrix));
  in.dct->frame = frame;
  return in;
}

std::vector<float> tolerance_of(const Inputs& in, masking::Strategy strategy) {
  masking::ThresholdParameters parameters;
  parameters.strategy = strategy;
  parameters.tone = in.display->tone_curve;
  std::vector<float> e(in.display->luminance.size());
  masking::ThresholdModel(parameters)
      .compute(*in.dct, in.display->luminance, in.display->yuv.width, in.display->yuv.height, e);
  return e;
}

double frame_stat(const graph::NodeHarness& harness, const std::string& name) {
  for (const auto& stat : harness.frame_stats())
    if (stat.name == name) return std::get<double>(stat.value);
  ADD_FAILURE() << "no frame stat " << name;
  return 0.0;
}

TEST(DctThresholdNode, FirstFrameMapIsTheToleranceAndReportsItsMeanRelativeThreshold) {
  for (const char* strategy : {"motion_compensated", "quantization_dependent"}) {
    graph::NodeHarness harness(dct_threshold_descriptor(), {{"strategy", strategy}});
    const Inputs in = make_inputs(0, 32, 16, 16, 1);
    harness.set_input<image::DisplayFrame>("frame", in.display);
    // Each strategy reads only its own DCT input: the other one carries nothing.
    const bool quantised = std::string(strategy) == "quantization_dependent";
    harness.set_input<masking::LumaDct>(quantised ? "quantised_dct" : "dct", in.dct);
    harness.set_empty_input(quantised ? "dct" : "quantised_dct");
    harness.set_empty_input("previous");
    harness.run(0);
    const auto map = harness.output<ThresholdMap>("map");
    ASSERT_TRUE(map);
    EXPECT_EQ(map->frame, 0);
    EXPECT_EQ(map->width, 32);
    EXPECT_EQ(map->height, 16);
    EXPECT_TRUE(map->valid.empty());
    const masking::Strategy s = std::string(strategy) == "quantization_dependent"
                                    ? masking::Strategy::quantization_dependent
                                    : masking::Strategy::motion_compensated;
    EXPECT_EQ(map->threshold, tolerance_of(in, s)) << strategy;
    EXPECT_DOUBLE_EQ(frame_stat(harness, "mean_relative_threshold"),
                     mean_relative_threshold(map->threshold, in.display->luminance));
  }
}

TEST(DctThresholdNode, BlendsWithThePreviousMapWhereItHolds) {
  graph::NodeHarness harness(dct_threshold_descriptor(), {{"blend", "0.25"}});
  const Inputs in = make_inputs(3, 16, 16, 48, 2);
  auto previous = std::make_shared<ThresholdMap>();
  previous->frame = 3;
  previous->width = 16;
  previous->height = 16;
  previous->threshold.assign(256, 0.5f);
  previous->valid.assign(256, 1);
  for (int p = 0; p < 256; p += 3) previous->valid[p] = 0;
  harness.set_input<image::DisplayFrame>("frame", in.display);
  harness.set_input<masking::LumaDct>("dct", in.dct);
  harness.set_input<ThresholdMap>("previous", previous);
  harness.run(3);
  const auto map = harness.output<ThresholdMap>("map");
  const std::vector<float> e = tolerance_of(in, masking::Strategy::motion_compensated);
  for (int p = 0; p < 256; ++p) {
    const float expected = previous->valid[p] ? 0.75f * e[p] + 0.25f * 0.5f : e[p];
    ASSERT_FLOAT_EQ(map->threshold[p], expected) << p;
  }
}

TEST(DctThresholdNode, HigherQscaleGivesAHigherMeanRelativeThreshold) {
  double previous = 0.0;
  for (int qscale : {2, 16, 48}) {
    graph::NodeHarness harness(dct_threshold_descriptor());
    const Inputs in = make_inputs(0, 32, 32, qscale, 5);
    harness.set_input<image::DisplayFrame>("frame", in.display);
    harness.set_input<masking::LumaDct>("dct", in.dct);
    harness.set_empty_input("previous");
    harness.run(0);
    const double relative = frame_stat(harness, "mean_relative_threshold");
    EXPECT_GT(relative, previous) << qscale;
    previous = relative;
  }
}

TEST(DctThresholdNode, WritesToleranceAndMapDumps) {
  const std::filesystem::path directory = std::filesystem::temp_directory_path() / "r2m_dct_threshold_test";
  std::filesystem::remove_all(directory);
  graph::OutputFiles files(directory, graph::DumpOptions{.aux = true, .maps = true});
  graph::NodeHarness harness(dct_threshold_descriptor(), {}, graph::PipelineInfo{}, &files);
  const Inputs in = make_inputs(0, 16, 16, 16, 3);
  harness.set_input<image::DisplayFrame>("frame", in.display);
  harness.set_input<masking::LumaDct>("dct", in.dct);
  harness.set_empty_input("previous");
  harness.run(0);
  EXPECT_TRUE(std::filesystem::exists(directory / "aux" / "0000_tolerance.pfm"));
  EXPECT_TRUE(std::filesystem::exists(directory / "maps" / "0000_threshold.png"));
  // The steering map's aux dump belongs to the shading node, which applies the fallback.
  EXPECT_FALSE(std::filesystem::exists(directory / "aux" / "0000_threshold.pfm"));
  std::filesystem::remove_all(directory);
}

TEST(DctThresholdNode, RejectsMismatchedInputs) {
  graph::NodeHarness harness(dct_threshold_descriptor());
  const Inputs in = make_inputs(0, 16, 16, 16, 1);
  const Inputs other = make_inputs(1, 16, 16, 16, 1);
  harness.set_input<image::DisplayFrame>("frame", in.display);
  harness.set_input<masking::LumaDct>("dct", other.dct);
  harness.set_empty_input("previous");
  EXPECT_THROW(harness.run(0), graph::NodeError);
  auto small = std::make_shared<ThresholdMap>();
  small->width = 8;
  small->height = 8;
  small->threshold.assign(64, 0.1f);
  harness.set_input<masking::LumaDct>("dct", in.dct);
  harness.set_input<ThresholdMap>("previous", small);
  EXPECT_THROW(harness.run(0), graph::NodeError);
  EXPECT_THROW(graph::NodeHarness(dct_threshold_descriptor(), {{"map_low", "2"}, {"map_high", "1"}}),
               std::invalid_argument);
}

// The problems validation reports for `strategy` with only `wired` of the two DCT inputs connected.
std::vector<graph::ParameterProblem> problems_with(const char* strategy, const char* wired) {
  const graph::NodeHarness harness(dct_threshold_descriptor(), {{"strategy", strategy}});
  graph::NodeSetup setup = harness.setup();
  std::erase_if(setup.connected_inputs,
                [&](const std::string& port) { return (port == "dct" || port == "quantised_dct") && port != wired; });
  std::vector<graph::ParameterProblem> problems;
  dct_threshold_descriptor().check(setup, problems);
  return problems;
}

TEST(DctThresholdNode, ValidationRejectsAStrategyWhoseDctInputIsNotWired) {
  EXPECT_TRUE(problems_with("motion_compensated", "dct").empty());
  EXPECT_TRUE(problems_with("intra_propagated", "dct").empty());
  EXPECT_TRUE(problems_with("quantization_dependent", "quantised_dct").empty());
  const auto wrong = problems_with("quantization_dependent", "dct");
  ASSERT_EQ(wrong.size(), 1u);
  EXPECT_EQ(wrong[0].parameter, "strategy");
  EXPECT_NE(wrong[0].message.find("luma_dct_quantised -> node.quantised_dct"), std::string::npos) << wrong[0].message;
  const auto missing = problems_with("motion_compensated", "quantised_dct");
  ASSERT_EQ(missing.size(), 1u);
  EXPECT_NE(missing[0].message.find("luma_dct -> node.dct"), std::string::npos) << missing[0].message;
}

}  // namespace
}  // namespace r2m::perceptual
