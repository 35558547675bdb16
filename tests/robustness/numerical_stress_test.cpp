// Numerical stress (robustness): degenerate and sliver triangles, scene scales 1e-3
// and 1e5, no light at all and a light a million times too bright, and a 1,000-frame run.
// Each renders the Cornell box through the global-illumination pipeline (eye rays, direct
// light, photon-traced anchor VPLs, the light tree updated every frame, the irradiance cache)
// with `--dump aux` and reads every buffer back: none may hold a NaN or an infinity, and
// where the physics says the picture must not change, it must not drift.
#include <gtest/gtest.h>

#include "nodes/sink/video_decoder.h"
#include "tests/robustness/stress_support.h"

namespace r2m {
namespace {

using stress::StressRun;

void expect_all_finite(const std::filesystem::path& out, int frames) {
  const stress::AuxScan scan = stress::scan_aux(out);
  EXPECT_GE(scan.files, frames * 2) << "expected at least radiance and luminance per frame";
  for (const char* name : {"radiance", "luminance", "depth", "normal", "motion", "cutsize"})
    EXPECT_EQ(scan.names.count(name), 1u) << "no " << name << " dump";
  for (const std::string& problem : scan.non_finite) ADD_FAILURE() << "non-finite values in " << problem;
}

TEST(NumericalStress, DegenerateAndSliverTrianglesStayFinite) {
  // A mesh in the middle of the box: triangles of zero area (collinear, repeated corners), a
  // sliver 1e-7 wide, a needle across the whole box, a near-degenerate fan, and a triangle
  // whose corners differ only in the last bits of the float mantissa.
  testing::TemporaryFolder mesh_folder;
  const std::filesystem::path mesh = mesh_folder.path() / "slivers.obj";
  std::ofstream(mesh) << "v 0.2 0.2 0.5\nv 0.5 0.5 0.5\nv 0.8 0.8 0.5\n"          // 1-3 collinear
                      << "v 0.3 0.6 0.4\n"                                          // 4 repeated corner
                      << "v 0.1 0.3 0.45\nv 0.9 0.3 0.45\nv 0.5 0.3000001 0.45\n"   // 5-7 sliver
                      << "v 0.01 0.05 0.2\nv 0.99 0.95 0.8\nv 0.01 0.0500002 0.2\n"  // 8-10 needle
                      << "v 0.4 0.7 0.3\nv 0.40000003 0.7 0.3\nv 0.4 0.70000006 0.3\n"  // 11-13 ulp triangle
                      << "v 0.6 0.2 0.3\nv 0.7 0.2 0.3\nv 0.7 0.2000001 0.3\nv 0.6 0.2000001 0.3\n"  // 14-17 thin quad
                      << "f 1 2 3\nf 4 4 4\nf 4 4 2\nf 5 6 7\nf 8 9 10\nf 11 12 13\nf 14 15 16 17\n";
  YAML::Node scene = stress::cornell_box();
  YAML::Node slivers;
  slivers["name"] = "slivers";
  slivers["mesh"] = mesh.string();
  slivers["material"] = "white";
  scene["objects"].push_back(slivers);
  // A quad with all corners equal and a sphere of radius zero, through the primitives.
  YAML::Node point_quad = YAML::Load("{name: point_quad, quad: {corners: [[0.5, 0.5, 0.5], [0.5, 0.5, 0.5], "
                                     "[0.5, 0.5, 0.5], [0.5, 0.5, 0.5]]}, material: white}");
  scene["objects"].push_back(point_quad);

  StressRun run(stress::emit(scene));
  const auto result = run.run("--frames 3");
  ASSERT_EQ(result.exit_code, 0) << result.output;
  expect_all_finite(run.out(), 3);
}

class SceneScale : public ::testing::TestWithParam<double> {};

TEST_P(SceneScale, SameLightingAtEveryScale) {
  // Emission is radiance and every offset and clamp is a fraction of the scene diagonal, so
  // scaling all lengths must leave the picture as it was, up to float rounding.
  StressRun unit(stress::emit(stress::cornell_box()));
  YAML::Node scaled = stress::cornell_box();
  stress::scale_lengths(scaled, GetParam());
  StressRun scaled_run(stress::emit(scaled));
  const std::string arguments = "--frames 2";
  const auto reference_result = unit.run(arguments);
  ASSERT_EQ(reference_result.exit_code, 0) << reference_result.output;
  const auto scaled_result = scaled_run.run(arguments);
  ASSERT_EQ(scaled_result.exit_code, 0) << scaled_result.output;
  expect_all_finite(scaled_run.out(), 2);
  for (int frame = 0; frame < 2; ++frame) {
    const auto reference = stress::read_pfm(stress::aux_file(unit.out(), frame, "radiance"));
    const auto test = stress::read_pfm(stress::aux_file(scaled_run.out(), frame, "radiance"));
    const double difference = stress::relative_rms_difference(reference, test);
    EXPECT_LT(difference, 0.01) << "frame " << frame << ": more than float rounding changed";
    std::printf("scale %g, frame %d: relative RMS difference to scale 1: %.3g\n", GetParam(), frame, difference);
  }
}

INSTANTIATE_TEST_SUITE_P(Extremes, SceneScale, ::testing::Values(1e-3, 1e5),
                         [](const auto& info) { return info.param < 1 ? std::string("Millimetre") : std::string("HundredKilometre"); });

// A scene that nothing lights would render black: it is refused before frame 0, exit 2. (That
// the stages stay finite in the dark is the photon tracer's dark-box test.)
TEST(NumericalStress, NoLightIsRefusedBeforeAnyFrame) {
  YAML::Node scene = stress::cornell_box();
  scene["materials"]["light"]["emission"] = YAML::Load("[0, 0, 0]");
  StressRun run(stress::emit(scene));
  const auto result = run.run("--frames 2");
  EXPECT_EQ(result.exit_code, 2) << result.output;
  EXPECT_NE(result.output.find("the scene has no light source"), std::string::npos) << result.output;
}

TEST(NumericalStress, BlindinglyBrightLightClipsToWhite) {
  YAML::Node scene = stress::cornell_box();
  scene["materials"]["light"]["emission"] = YAML::Load("[1.7e7, 1.2e7, 0.4e7]");
  StressRun run(stress::emit(scene));
  const auto result = run.run("--frames 2");
  ASSERT_EQ(result.exit_code, 0) << result.output;
  expect_all_finite(run.out(), 2);
  for (const image::YuvFrame& frame : sink::decode_video_file((run.out() / "video.m2v").string())) {
    std::size_t white = 0;
    for (std::uint8_t y : frame.y) white += y >= 233 ? 1 : 0;
    EXPECT_GT(white, frame.y.size() * 9 / 10) << "nearly every pixel sees some light, a million times too much";
  }
}

TEST(NumericalStress, ThousandFramesWithoutDriftOrNonFiniteValues) {
  // The ball and the camera loop with a period of 2 s (60 frames), so every frame is rendered
  // anew and the light tree is updated (with swaps) 1,000 times. A frame and the frames whole
  // periods later show the same scene: any growth of their difference is drift.
  YAML::Node scene = stress::cornell_box();
  scene["objects"][8]["animation"]["wrap"] = "loop";
  scene["camera"]["wrap"] = "loop";
  StressRun run(stress::emit(scene));
  const int frames = 1000;
  const auto result = run.run("--frames " + std::to_string(frames) + " " + stress::thousand_frame_settings);
  ASSERT_EQ(result.exit_code, 0) << result.output;
  expect_all_finite(run.out(), frames);

  const int period = 60;
  for (int phase : {1, 31}) {
    const auto first = stress::read_pfm(stress::aux_file(run.out(), phase, "radiance"));
    double worst = 0;
    for (int frame = phase + period; frame < frames; frame += period)
      worst = std::max(worst, stress::relative_rms_difference(
                                  first, stress::read_pfm(stress::aux_file(run.out(), frame, "radiance"))));
    // Frame times differ in the last bits between periods (t mod 2 s), nothing else should:
    // a thousandth is far below what the 2 % lightcut rule lets through, so any accumulation
    // over the sixteen periods would show.
    EXPECT_LT(worst, 1e-3) << "phase " << phase << ": the same scene state drifted over the run";
    std::printf("phase %d: largest relative RMS difference to the same state 1..16 periods later: %.3g\n", phase, worst);
  }
  EXPECT_EQ(sink::decode_video_file((run.out() / "video.m2v").string()).size(), static_cast<std::size_t>(frames));
}

}  // namespace
}  // namespace r2m
