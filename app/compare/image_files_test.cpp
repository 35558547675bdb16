#include "app/compare/image_files.h"

#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <stb_image.h>

#include "app/compare/measurement.h"
#include "graph/output_files.h"

namespace r2m::app {
namespace {

std::filesystem::path scratch(const std::string& name) {
  const auto path = std::filesystem::temp_directory_path() / ("r2m_compare_test_" + name);
  std::filesystem::remove_all(path);
  std::filesystem::create_directories(path);
  return path;
}

TEST(ImageFiles, Base64MatchesTheRfcVectors) {
  auto bytes = [](std::string s) { return std::vector<std::uint8_t>(s.begin(), s.end()); };
  EXPECT_EQ(base64(bytes("")), "");
  EXPECT_EQ(base64(bytes("f")), "Zg==");
  EXPECT_EQ(base64(bytes("fo")), "Zm8=");
  EXPECT_EQ(base64(bytes("foo")), "Zm9v");
  EXPECT_EQ(base64(bytes("foobar")), "Zm9vYmFy");
}

TEST(ImageFiles, PfmRoundTripKeepsRowOrderAndChannels) {
  const auto directory = scratch("pfm");
  const std::vector<float> rows = {1, 2, 3, 4, 5, 6};  // 3 wide, 2 high, top row first
  graph::write_pfm(directory / "a.pfm", 3, 2, 1, rows.data());
  const auto image = read_pfm(directory / "a.pfm");
  ASSERT_TRUE(image);
  EXPECT_EQ(image->width, 3);
  EXPECT_EQ(image->height, 2);
  EXPECT_EQ(image->channels, 1);
  EXPECT_EQ(image->pixels, rows);
  EXPECT_FALSE(read_pfm(directory / "missing.pfm"));
  std::ofstream(directory / "bad.pfm") << "P6\n1 1\n255\n";
  EXPECT_THROW(read_pfm(directory / "bad.pfm"), std::runtime_error);
}

TEST(ImageFiles, PngInMemoryDecodesToTheSamePixels) {
  RgbImage image{2, 2, {255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 20, 30}};
  const std::vector<std::uint8_t> png = png_bytes(image);
  int w = 0, h = 0, n = 0;
  stbi_uc* decoded = stbi_load_from_memory(png.data(), static_cast<int>(png.size()), &w, &h, &n, 3);
  ASSERT_NE(decoded, nullptr);
  EXPECT_EQ(std::vector<std::uint8_t>(decoded, decoded + 12), image.pixels);
  stbi_image_free(decoded);
  EXPECT_EQ(png_data_uri(image).rfind("data:image/png;base64,iVBOR", 0), 0u);
}

// A run directory as `r2m run --save-frames --dump aux` lays it out, with known errors.
void write_run(const std::filesystem::path& directory, float luminance_offset, std::uint8_t grey, bool thresholds,
               const std::vector<float>& threshold = {0.05f, 0.1f, 0.2f, 0.4f}) {
  std::filesystem::create_directories(directory / "aux");
  std::filesystem::create_directories(directory / "frames");
  nlohmann::json stats = {{"pipeline", directory.filename().string()}, {"fps", 10.0}, {"wall_s", 0.5}};
  stats["nodes"] = {{"indirect", {{"type", "cached_indirect"}, {"mean_ms", 40.0}, {"runs", 2}, {"cached", 0}}}};
  stats["frames"] = nlohmann::json::array();
  for (int frame = 0; frame < 2; ++frame) {
    stats["frames"].push_back({{"index", frame},
                               {"bits", 1000.0},
                               {"mean_cut_size", 10.0 + frame},
                               {"nodes", {{"indirect", {{"ms", 40.0}, {"cached", false}, {"counters", {{"mean_cut_size", 10.0 + frame}}}}}}}});
    // Four pixels of luminance 1 (+ offset); thresholds 0.05, 0.1, 0.2, 0.4 unless given.
    const std::vector<float> luminance(4, 1.0f + luminance_offset);
    graph::write_pfm(directory / "aux" / (graph::frame_file_stem(frame) + "_luminance.pfm"), 2, 2, 1, luminance.data());
    if (thresholds) {
      graph::write_pfm(directory / "aux" / (graph::frame_file_stem(frame) + "_threshold.pfm"), 2, 2, 1, threshold.data());
    }
    const std::vector<std::uint8_t> rgb(12, grey);
    graph::write_png_rgb(directory / "frames" / (graph::frame_file_stem(frame) + ".png"), 2, 2, rgb.data());
  }
  std::ofstream(directory / "stats.json") << stats.dump();
}

TEST(Measurement, ReadsStatsAndMeasuresErrorsAgainstTheTruth) {
  const auto directory = scratch("measure");
  write_run(directory / "truth", 0.0f, 100, false);
  write_run(directory / "ours", 0.15f, 110, true);
  const RunMeasurement truth = read_run(directory / "truth", "");
  RunMeasurement ours = read_run(directory / "ours", "");
  EXPECT_EQ(ours.frames, 2);
  EXPECT_DOUBLE_EQ(ours.bitrate_kbps, 2000.0 / 0.2 / 1000.0);
  EXPECT_DOUBLE_EQ(ours.frame_ms, 250.0);
  EXPECT_DOUBLE_EQ(ours.mean_cut_size, 10.5);
  EXPECT_EQ(ours.shading_node, "indirect");
  // Thresholds over luminance 1.15, the 2 %-rule fallback reading of the PFMs.
  EXPECT_NEAR(ours.mean_relative_threshold, (0.05 + 0.1 + 0.2 + 0.4) / 4 / 1.15, 1e-6);

  measure_against(ours, truth);
  // Grey 110 against 100: luma differs by 219 * 10 / 255 codes everywhere.
  EXPECT_NEAR(ours.render_rmse, 219.0 * 10 / 255, 1e-4);
  EXPECT_NEAR(ours.render_psnr, 10 * std::log10(255.0 * 255 / std::pow(219.0 * 10 / 255, 2)), 1e-3);
  EXPECT_NEAR(ours.luminance_rmse_relative, 0.15, 1e-6);
  // Error 0.15 exceeds the thresholds 0.05 and 0.1: half the pixels are outliers.
  EXPECT_DOUBLE_EQ(ours.outlier_fraction, 0.5);
  double counted = 0;
  for (double c : ours.ratio_histogram) counted += c;
  EXPECT_EQ(counted, 8);
  EXPECT_EQ(ours.ratio_histogram[ratio_bins - 1], 2);  // ratio 3 lands in the open last bin
  EXPECT_FALSE(std::isfinite(ours.coded_psnr));        // no video: not measured, not zero

  measure_against(ours, truth, 1);
  EXPECT_DOUBLE_EQ(ours.outlier_fraction, 0.5);
  counted = 0;
  for (double c : ours.ratio_histogram) counted += c;
  EXPECT_EQ(counted, 4);  // frame 0 left out
}

// A threshold of a few denormals (seen on Sponza) makes the error ratio larger than any int:
// it counts in the open last bin instead of indexing before the histogram.
TEST(Measurement, HugeRatiosLandInTheLastBin) {
  const auto directory = scratch("huge_ratio");
  write_run(directory / "truth", 0.0f, 100, false);
  write_run(directory / "ours", 0.15f, 100, true, {1e-40f, 0.1f, 0.2f, 0.4f});
  const RunMeasurement truth = read_run(directory / "truth", "");
  RunMeasurement ours = read_run(directory / "ours", "");
  measure_against(ours, truth);
  EXPECT_DOUBLE_EQ(ours.outlier_fraction, 0.5);
  EXPECT_EQ(ours.ratio_histogram[ratio_bins - 1], 2);
  double counted = 0;
  for (double c : ours.ratio_histogram) counted += c;
  EXPECT_EQ(counted, 8);
}

}  // namespace
}  // namespace r2m::app
