// The coupling's promise: on the Cornell box and Sponza the mean relative threshold rises
// monotonically with qscale (2, 16, 48) and the mean lightcut size falls, in the full coupled
// pipeline (encoder DCT -> dct_threshold -> reproject -> cached_indirect). Frame 0 is left out
// of the means: no map exists yet, it renders with the 2 % rule whatever the qscale.
#include <gtest/gtest.h>

#include <cstdio>
#include <vector>

#include "tests/coupling/coupling_support.h"

namespace r2m {
namespace {

void expect_trend(const std::string& pipeline) {
  testing::TemporaryFolder folder;
  double previous_threshold = 0, previous_cut = 1e30;
  for (int qscale : {2, 16, 48}) {
    coupling::RunSettings settings;
    settings.qscale = qscale;
    const coupling::Run run =
        coupling::run_pipeline(pipeline, settings, folder.path() / ("q" + std::to_string(qscale)));
    ASSERT_TRUE(run.ok()) << run.result.output;
    const double threshold = coupling::mean_statistic(run, "mean_relative_threshold");
    const double cut = coupling::mean_statistic(run, "mean_cut_size");
    std::printf("%s qscale %2d: mean relative threshold %.4f, mean cut size %.1f\n", pipeline.c_str(), qscale,
                threshold, cut);
    EXPECT_GT(threshold, previous_threshold) << "qscale " << qscale;
    EXPECT_LT(cut, previous_cut) << "qscale " << qscale;
    previous_threshold = threshold;
    previous_cut = cut;
  }
}

TEST(ThresholdTrend, CornellBoxThresholdRisesAndCutFallsWithQscale) { expect_trend("cornell-box.yaml"); }

TEST(ThresholdTrend, SponzaThresholdRisesAndCutFallsWithQscale) {
  if (!testing::assets_available("sponza")) GTEST_SKIP() << "R2M_ASSETS has no sponza";
  expect_trend("sponza.yaml");
}

// intra_propagated evaluates Eq. 1-4 on I-pictures only and carries the map through the GOP;
// the map made after frame t is relaxed when frame t+1 is a B-picture. GOP I B B P B B P: maps
// after frames 0, 1, 3, 4 steer B-pictures, those after 2 and 5 steer P-pictures.
TEST(IntraPropagated, EvaluatesOnIPicturesAndRelaxesForBPictures) {
  testing::TemporaryFolder folder;
  coupling::RunSettings settings;
  settings.frames = 7;
  const coupling::Run run = coupling::run_pipeline("cornell-box-intra-propagated.yaml", settings, folder.path() / "ip");
  ASSERT_TRUE(run.ok()) << run.result.output;
  ASSERT_EQ(run.frame_count(), 7);
  std::vector<double> relative;
  for (int frame = 0; frame < 7; ++frame) {
    const auto& stats = run.frame(frame);
    const double evaluated = stats.at("nodes").at("threshold").at("counters").at("model_evaluated").get<double>();
    EXPECT_EQ(evaluated, stats.at("picture_type") == "I" ? 1.0 : 0.0) << "frame " << frame;
    relative.push_back(stats.at("mean_relative_threshold").get<double>());
  }
  // relaxation 1.5 in the pipeline; the carried map moves a little between frames, and the 2 %
  // floor is not relaxed, so the ratios sit somewhat under 1.5.
  for (int frame : {2, 5}) {
    const double ratio = relative[frame - 1] / relative[frame];
    std::printf("map after frame %d / after frame %d: %.3f\n", frame - 1, frame, ratio);
    EXPECT_GT(ratio, 1.25) << "frame " << frame;
    EXPECT_LT(ratio, 1.55) << "frame " << frame;
  }
  // Un-relaxed when it comes back at the B-picture, re-relaxed for the next: no compounding.
  EXPECT_NEAR(relative[1] / relative[0], 1.0, 0.15);
  EXPECT_EQ(static_cast<int>(sink::decode_video_file(run.video().string()).size()), 7);
}

}  // namespace
}  // namespace r2m
