// `r2m compare`'s second error, against a path-traced reference: the new columns and their
// ranges, the paths per pixel it chooses and the scoped --set that overrides them, the maps in
// the report, --reference none, and a default reference of another scene left out. One frame
// at 32x32 of the static Cornell box (see compare_scope_test.cpp), few photons; the reference is
// pipelines/cornell-box-pathtraced.yaml rewritten for the static scene.
#include <regex>
#include <sstream>

#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace r2m {
namespace {

std::filesystem::path write_static_reference(const std::filesystem::path& folder) {
  std::string text = testing::read_bytes(testing::source_dir() / "pipelines" / "cornell-box-pathtraced.yaml");
  text = std::regex_replace(text, std::regex("\npipeline: cornell-box-pathtraced\n"), "\npipeline: static-pathtraced\n");
  text = std::regex_replace(text, std::regex("\nscene: \\.\\./scenes/cornell-box\\.yaml"),
                            "\nscene: " + (testing::source_dir() / "scenes" / "cornell-box-static.yaml").string());
  const std::filesystem::path file = folder / "static-pathtraced.yaml";
  std::ofstream(file) << text;
  return file;
}

std::string common(const std::filesystem::path& out) {
  return "compare pipelines/cornell-box-static.yaml --frames 1 --resolution 32x32 --set photons.photons=2000 "
         "--quiet --out '" + out.string() + "'";
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> fields;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, ',')) fields.push_back(field);
  if (!line.empty() && line.back() == ',') fields.emplace_back();
  return fields;
}

// The one row of compare.csv, by column name.
std::map<std::string, std::string> csv_row(const std::filesystem::path& out) {
  std::istringstream in(testing::read_bytes(out / "compare.csv"));
  std::string header, row;
  std::getline(in, header);
  std::getline(in, row);
  const std::vector<std::string> names = split(header), values = split(row);
  std::map<std::string, std::string> fields;
  for (std::size_t i = 0; i < names.size() && i < values.size(); ++i) fields[names[i]] = values[i];
  return fields;
}

const char* const true_columns[] = {"true_error_p50", "true_error_p99", "true_error_max", "true_error_mean",
                                    "reference_noise_p99"};

TEST(CompareReference, MeasuresTheTrueErrorBesideTheLightcuts) {
  testing::TemporaryFolder folder;
  const std::filesystem::path reference = write_static_reference(folder.path());
  const std::filesystem::path out = folder.path() / "out";
  const testing::CommandResult result = testing::run_r2m(common(out) + " --reference '" + reference.string() + "'");
  ASSERT_EQ(result.exit_code, 0) << result.output;
  // The rule's paths for 32x32, said; the unscoped photon count does not reach the path tracer.
  EXPECT_NE(result.output.find("compare: the path-traced reference " + reference.string() +
                               " takes 1024 paths per pixel per frame at 32x32"),
            std::string::npos)
      << result.output;
  EXPECT_NE(result.output.find("compare: --set photons.photons=2000 applies to every run: "
                               "pipelines/cornell-box-groundtruth.yaml (the ground truth), "
                               "pipelines/cornell-box-static.yaml\n"),
            std::string::npos)
      << result.output;
  EXPECT_EQ(testing::read_json(out / "pathtraced" / "stats.json")["frames"][0]["nodes"]["reference"]["counters"]
                ["samples_per_pixel"],
            1024.0);
  EXPECT_TRUE(std::regex_search(result.output, std::regex("true p50 +true p99 +true max +true mean +ref noise p99")))
      << result.output;
  EXPECT_TRUE(std::regex_search(result.output, std::regex("against static-pathtraced \\([^)]*, 1024 paths per pixel")))
      << result.output;

  const auto row = csv_row(out);
  for (const char* column : true_columns) ASSERT_FALSE(row.at(column).empty()) << column;
  const double p50 = std::stod(row.at("true_error_p50")), p99 = std::stod(row.at("true_error_p99"));
  const double max = std::stod(row.at("true_error_max")), mean = std::stod(row.at("true_error_mean"));
  const double noise = std::stod(row.at("reference_noise_p99"));
  EXPECT_GT(p50, 0);
  EXPECT_LE(p50, p99);
  EXPECT_LE(p99, max);
  EXPECT_LT(p50, 0.2);  // the same scene, seen by the same camera: not another picture
  EXPECT_LT(std::abs(mean), 0.2);
  EXPECT_GT(noise, 0);
  EXPECT_LT(noise, 0.05);  // the rule aims its 99th percentile at 2 %

  // The report draws a true-error map per column (the ground truth and the pipeline).
  const std::string html = testing::read_bytes(out / "report.html");
  std::size_t maps = 0;
  for (std::size_t at = html.find("alt=\"true-error map\""); at != std::string::npos;
       at = html.find("alt=\"true-error map\"", at + 1))
    ++maps;
  EXPECT_EQ(maps, 2u);
  EXPECT_NE(html.find("against an unbiased path tracer"), std::string::npos);
}

TEST(CompareReference, ScopedSetChoosesThePaths) {
  testing::TemporaryFolder folder;
  const std::filesystem::path reference = write_static_reference(folder.path());
  const std::filesystem::path out = folder.path() / "out";
  const testing::CommandResult result = testing::run_r2m(common(out) + " --reference '" + reference.string() +
                                                         "' --set static-pathtraced:reference.samples=16");
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_EQ(result.output.find("takes 1024 paths"), std::string::npos) << result.output;
  EXPECT_EQ(testing::read_json(out / "pathtraced" / "stats.json")["frames"][0]["nodes"]["reference"]["counters"]
                ["samples_per_pixel"],
            16.0);
  EXPECT_FALSE(csv_row(out).at("true_error_p99").empty());
}

TEST(CompareReference, NoneAndAnotherScenesDefaultMeasureNoTrueError) {
  testing::TemporaryFolder folder;
  for (const std::string& option : {std::string(" --reference none"), std::string()}) {
    SCOPED_TRACE(option);
    const std::filesystem::path out = folder.path() / (option.empty() ? "default" : "none");
    const testing::CommandResult result = testing::run_r2m(common(out) + option);
    ASSERT_EQ(result.exit_code, 0) << result.output;
    EXPECT_NE(result.output.find("true error: no path-traced reference"), std::string::npos) << result.output;
    EXPECT_FALSE(std::filesystem::exists(out / "pathtraced"));
    const auto row = csv_row(out);
    for (const char* column : true_columns) EXPECT_TRUE(row.at(column).empty()) << column;
    // cornell-box-pathtraced.yaml shares the stem's prefix, not the static scene.
    if (option.empty()) {
      EXPECT_NE(result.output.find("compare: no true error: pipelines/cornell-box-pathtraced.yaml renders another "
                                   "scene than pipelines/cornell-box-static.yaml"),
                std::string::npos)
          << result.output;
    }
  }
  EXPECT_EQ(testing::run_r2m(common(folder.path() / "missing") + " --reference no-such.yaml").exit_code, 2);
}

}  // namespace
}  // namespace r2m
