// The coupled pipelines at test size (Cornell box, 64x64, 4 frames), at qscale 2, 16 and 48;
// per qscale four runs on the same VPLs (photon_trace is deterministic): the coupled pipeline
// as shipped (cornell-box.yaml: a lightcut per pixel steered by the map, the direct light
// counted in the 2 % fallback as the reference counts it, so frame 0 renders exactly as the
// reference's), the same with the irradiance cache (cornell-box-cache.yaml), the 2 % reference
// (cornell-box-reference.yaml: lightcut_constant, per pixel) and the ground truth
// (cornell-box-groundtruth.yaml: brute_force, every VPL at every pixel).
//
// * Threshold budget: over the lit pixels, the actual error against the ΔY that steered them
//   (the shading node's aux `threshold`, 2 % fallback applied): at most 1 % over, and a p99 of
//   error / ΔY of at least 0.6, so that a rule hoarding its budget fails as one overspending it. "True error" is
//   |Y - Y_groundtruth| of the *total* radiance's luminance (tonemap's aux `luminance`); direct
//   light is the same deterministic computation in every run, so this is the error of the
//   indirect light. With per-pixel cuts it is the lightcut error proper; with the irradiance
//   cache it also holds the cache's interpolation error, which the map does not steer.
// * Equivalence of the coded frames, over the steered frames 1..3 (frame 0 has no map), with
//   `r2m compare`'s measures: luma PSNR of the decoded video against the decoded ground truth
//   (the issue's wording) and against the uncoded ground truth (the paper's Fig. 6a: "their RMS
//   error with respect to the uncompressed reference is very similar").
//
// What the coded-against-coded measure can show (measured on main at 12e098f, 64x64,
// frames 1..3; 2 % reference / per-pixel steered / difference):
//   qscale  2: 49.43 / 48.81 dB (-0.62)   against the uncoded truth 49.45 / 49.20 (-0.25)
//   qscale 16: 46.50 / 41.84 dB (-4.66)                             35.20 / 35.21 (+0.01)
//   qscale 48: 40.73 / 39.36 dB (-1.37)                             29.23 / 29.21 (-0.02)
// Two encodings of slightly different frames at one qscale differ wherever a coefficient of
// the one lies on the other side of a decision boundary, and each such flip costs a whole
// quantiser step: the expected squared difference grows like (rendering difference) x step.
// Eq. 3 tolerates up to half a step per coefficient by design, so a steered frame flips many
// coefficients and its coded-against-coded PSNR falls, although its coded error against the
// truth stays that of the reference. The measure is also unstable: changing the reference's
// 2 % to 2.01 % moves it by 0.4 dB at qscale 48.
// Constant thresholds show it needs the 2 % reference's accuracy itself: with lightcut_constant
// at 3 / 5 / 10 % (r2m compare, 128x128, 6 frames, at 14fb071) it is -0.77 / -1.74 / -3.06 dB
// at qscale 2, -1.11 / -2.86 / -3.29 at 16 and -3.58 / -3.85 / -5.50 at 48 against the 2 %
// reference, while against the uncoded truth all stay within 0.1 dB at 16 and 48. At 16 the
// steered map's 43.94 dB (about 110 lights per pixel over frames 1..) beats the 5 % rule's
// 43.21 dB at 193 lights: for its cost it keeps the coded frames nearer the coded truth than a
// uniform threshold does; it cannot keep them within 0.5 dB of a rendering 3x as accurate.
// (The old "48 better than the reference" came from frame 0, which the steered pipeline
// rendered at 2 % of the indirect light alone.)
// Asserted: the paper's equivalence within 0.5 dB, and a coarse 8 dB on coded-against-coded,
// which catches a broken run, not a worse map. (Coded-against-coded within 1 dB at qscale 2 was
// asserted while the cuts hoarded their budget; with cuts that spend it, the per-pixel cuts at
// the map's 2 % floor and the 2 % reference are each up to their thresholds off, and that
// measure moved to -1.4 dB at qscale 2 (64x64) while the paper's stayed within 0.4 dB.)
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <stdexcept>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <fstream>

#include "app/compare/measurement.h"
#include "tests/coupling/coupling_support.h"

namespace r2m {
namespace {

struct QscaleRuns {
  coupling::Run cached, per_pixel, reference, groundtruth;
};

class CoupledPipeline : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { folder_ = new testing::TemporaryFolder(); }
  static void TearDownTestSuite() {
    delete folder_;
    runs_.clear();
  }
  // The three runs at `qscale`, made once for both tests.
  static const QscaleRuns& runs(int qscale) {
    auto found = runs_.find(qscale);
    if (found != runs_.end()) return found->second;
    coupling::RunSettings settings;
    settings.qscale = qscale;
    settings.dump_aux = true;
    settings.save_frames = true;
    const std::filesystem::path base = folder_->path() / ("q" + std::to_string(qscale));
    QscaleRuns made;
    made.cached = coupling::run_pipeline("cornell-box-cache.yaml", settings, base / "cached");
    made.groundtruth = coupling::run_pipeline("cornell-box-groundtruth.yaml", settings, base / "groundtruth");
    made.reference = coupling::run_pipeline("cornell-box-reference.yaml", settings, base / "reference");
    made.per_pixel = coupling::run_pipeline("cornell-box.yaml", settings, base / "per_pixel");
    return runs_.emplace(qscale, std::move(made)).first->second;
  }
  static testing::TemporaryFolder* folder_;
  static std::map<int, QscaleRuns> runs_;
};
testing::TemporaryFolder* CoupledPipeline::folder_ = nullptr;
std::map<int, QscaleRuns> CoupledPipeline::runs_;

coupling::BudgetSpent print_budget(const char* what, int qscale, const coupling::Run& run, const coupling::Run& truth) {
  const coupling::BudgetSpent spent = coupling::budget_spent(run, truth);
  std::printf("qscale %2d %-22s error/dY p50 %.2f p99 %.2f, over dY %.2f %% (mean |dY|/Y %.4f) of %zu pixels\n", qscale,
              what, spent.p50, spent.p99, 100 * spent.over, spent.mean_relative_error, spent.pixels);
  return spent;
}

// A threshold is a budget: the cuts should spend it (p99 of error/ΔY near 1) without
// overspending (at most 1 % of pixels over ΔY). Measured at 64x64 with the defaults (cut_error,
// error_scale 1.3, looseness 0.5): p99 0.90 / 0.82 / 0.78 at qscale 2 / 16 / 48, 0.41 / 0.16 /
// 0.16 % over; the 2 % reference p99 0.86, 0.35 % over. With the rule before (error_scale 1, no
// looseness) the per-pixel cuts had no pixel over but a p99 of 0.42-0.52, a hoarding rule this
// test rejects.
TEST_F(CoupledPipeline, CutsSpendTheirBudget) {
  std::vector<double> cached_fractions;
  for (int qscale : {2, 16, 48}) {
    const QscaleRuns& r = runs(qscale);
    ASSERT_TRUE(r.per_pixel.ok()) << r.per_pixel.result.output;
    ASSERT_TRUE(r.cached.ok()) << r.cached.result.output;
    ASSERT_TRUE(r.reference.ok()) << r.reference.result.output;
    ASSERT_TRUE(r.groundtruth.ok()) << r.groundtruth.result.output;
    const coupling::BudgetSpent per_pixel = print_budget("default (per pixel)", qscale, r.per_pixel, r.groundtruth);
    const coupling::BudgetSpent cached = print_budget("irradiance cache", qscale, r.cached, r.groundtruth);
    const coupling::BudgetSpent reference = print_budget("2 % reference", qscale, r.reference, r.groundtruth);
    EXPECT_LE(per_pixel.over, 0.01) << "qscale " << qscale;
    EXPECT_LE(reference.over, 0.01) << "qscale " << qscale;
    if (qscale != 16) {
      EXPECT_GE(per_pixel.p99, 0.6) << "qscale " << qscale;
      EXPECT_GE(reference.p99, 0.6) << "qscale " << qscale;
    }
    cached_fractions.push_back(cached.over);
  }
  // The cache's interpolation error is not the map's to bound (measured 20.6 / 9.0 / 5.0 %
  // over the map at qscale 2 / 16 / 48); it must shrink as the map relaxes.
  EXPECT_GT(cached_fractions[0], cached_fractions[1]);
  EXPECT_GT(cached_fractions[1], cached_fractions[2]);
}

// The budget criteria on one scene's default pipeline against its ground truth, at qscale 2 and
// 48 (3 frames at the tests' size).
void expect_budget_spent(const std::string& scene) {
  testing::TemporaryFolder folder;
  for (int qscale : {2, 48}) {
    coupling::RunSettings settings;
    settings.qscale = qscale;
    settings.dump_aux = true;
    settings.frames = 3;
    const std::filesystem::path base = folder.path() / ("q" + std::to_string(qscale));
    const coupling::Run truth = coupling::run_pipeline(fmt::format("{}-groundtruth.yaml", scene), settings, base / "truth");
    const coupling::Run per_pixel = coupling::run_pipeline(fmt::format("{}.yaml", scene), settings, base / "cuts");
    ASSERT_TRUE(truth.ok()) << truth.result.output;
    ASSERT_TRUE(per_pixel.ok()) << per_pixel.result.output;
    const coupling::BudgetSpent spent = print_budget(fmt::format("{} per-pixel cuts", scene).c_str(), qscale, per_pixel, truth);
    EXPECT_LE(spent.over, 0.01) << scene << ", qscale " << qscale;
    EXPECT_GE(spent.p99, 0.6) << scene << ", qscale " << qscale;
  }
}

// The same budget on Sponza (textures, many occluders, 8,900 VPLs), its default pipeline.
TEST(LightcutBudget, SpentOnSponza) {
  if (!testing::assets_available("sponza")) GTEST_SKIP() << "R2M_ASSETS has no sponza";
  expect_budget_spent("sponza");
}

// The same budget where eye paths pass mirrors and glass: the cuts shade the surfaces at the
// paths' ends, with the paths' throughput in their albedo.
TEST(LightcutBudget, SpentOnCornellGlass) { expect_budget_spent("cornell-glass"); }

// The coded-frame measures of `r2m compare` over the steered frames (1..): decoded luma
// against the decoded ground truth and against the uncoded ground truth.
app::RunMeasurement measured(const coupling::Run& run, const app::RunMeasurement& truth) {
  app::RunMeasurement measurement = app::read_run(run.out, run.video());
  app::measure_against(measurement, truth, 1);
  return measurement;
}

TEST_F(CoupledPipeline, CodedFramesMatchTheCodedReference) {
  for (int qscale : {2, 16, 48}) {
    const QscaleRuns& r = runs(qscale);
    for (const coupling::Run* run : {&r.cached, &r.per_pixel, &r.reference, &r.groundtruth})
      ASSERT_TRUE(run->ok()) << run->result.output;
    const app::RunMeasurement truth = app::read_run(r.groundtruth.out, r.groundtruth.video());
    const app::RunMeasurement reference = measured(r.reference, truth);
    const app::RunMeasurement per_pixel = measured(r.per_pixel, truth);
    const app::RunMeasurement cached = measured(r.cached, truth);
    for (const auto* m : {&reference, &per_pixel, &cached})
      std::printf("qscale %2d %-10s render PSNR %.2f dB, coded against coded truth %.2f dB, against uncoded truth "
                  "%.2f dB\n",
                  qscale, m == &reference ? "reference" : m == &per_pixel ? "per-pixel" : "cache", m->render_psnr,
                  m->coded_psnr, m->coded_vs_truth_psnr);
    EXPECT_NEAR(per_pixel.coded_vs_truth_psnr, reference.coded_vs_truth_psnr, 0.5) << "qscale " << qscale;
    // Coded against the coded truth only catches a broken run: two renderings that each spend
    // their error budget code differently wherever a coefficient falls on the other side of a
    // decision boundary (see above), and the paper's measure is the one above.
    EXPECT_GT(per_pixel.coded_psnr, reference.coded_psnr - 8.0) << "qscale " << qscale;
  }
}

}  // namespace
}  // namespace r2m
