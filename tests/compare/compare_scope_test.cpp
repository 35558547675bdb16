// Which runs `r2m compare` makes, and with what: a ground truth named with --groundtruth beside
// a pipeline that has no <scene>-groundtruth.yaml of its own, and --set scoped to one pipeline
// against unscoped --set, which every run takes. One frame at 32x32, few photons, of the static
// Cornell box: nothing moves there, so there are no dynamic VPLs, and shading with those aborted
// in Embree (an invalid shadow ray) in a third of such runs of pipelines/cornell-box.yaml.
#include <regex>

#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace r2m {
namespace {

// pipelines/cornell-box-static.yaml as a user's own file, `my-test.yaml` in `folder`, whose name
// leads to no ground truth.
std::filesystem::path write_freely_named_pipeline(const std::filesystem::path& folder) {
  std::string text = testing::read_bytes(testing::source_dir() / "pipelines" / "cornell-box-static.yaml");
  text = std::regex_replace(text, std::regex("\npipeline: cornell-box-static\n"), "\npipeline: my-test\n");
  text = std::regex_replace(text, std::regex("\nscene: \\.\\./scenes/"),
                            "\nscene: " + (testing::source_dir() / "scenes").string() + "/");
  const std::filesystem::path file = folder / "my-test.yaml";
  std::ofstream(file) << text;
  return file;
}

std::vector<int> qscales_of(const std::filesystem::path& run_directory) {
  const nlohmann::json stats = testing::read_json(run_directory / "stats.json");
  std::vector<int> qscales;
  for (const auto& frame : stats.at("frames")) qscales.push_back(frame.at("qscale").get<int>());
  return qscales;
}

TEST(CompareGroundtruth, WorksWithPipelinesNamedFreely) {
  testing::TemporaryFolder folder;
  const std::filesystem::path mine = write_freely_named_pipeline(folder.path());
  const std::string common = "compare '" + mine.string() + "' --frames 1 --resolution 32x32 --set photons.photons=2000 " +
                             "--quiet --out '" + (folder.path() / "out").string() + "'";

  const testing::CommandResult named = testing::run_r2m(common + " --groundtruth pipelines/cornell-box-groundtruth.yaml");
  ASSERT_EQ(named.exit_code, 0) << named.output;
  EXPECT_TRUE(std::regex_search(named.output, std::regex("\nmy-test +- +[0-9.]+"))) << named.output;
  EXPECT_NE(named.output.find("against cornell-box-groundtruth (pipelines/cornell-box-groundtruth.yaml)"),
            std::string::npos)
      << named.output;

  const testing::CommandResult unnamed = testing::run_r2m(common);
  EXPECT_EQ(unnamed.exit_code, 2) << unnamed.output;
  EXPECT_NE(unnamed.output.find("no <scene>-groundtruth.yaml beside " + mine.string() + "; name one with --groundtruth"),
            std::string::npos)
      << unnamed.output;
}

TEST(CompareScopedSet, ChangesOnlyTheRunsItNames) {
  testing::TemporaryFolder folder;
  const std::filesystem::path mine = write_freely_named_pipeline(folder.path());
  const std::filesystem::path out = folder.path() / "out";
  // By path and by stem; the second is a parameter that the ground truth's brute_force lacks.
  const testing::CommandResult result = testing::run_r2m(
      "compare pipelines/cornell-box-static.yaml '" + mine.string() + "' --frames 1 --resolution 32x32 --quiet " +
      "--set photons.photons=2000 --set '" + mine.string() + ":encode.qscale=30' " +
      "--set my-test:indirect.strategy=per_pixel --out '" + out.string() + "'");
  ASSERT_EQ(result.exit_code, 0) << result.output;

  EXPECT_EQ(qscales_of(out / "1-my-test" / "own"), std::vector<int>{30});
  EXPECT_EQ(qscales_of(out / "0-cornell-box-static" / "own"), std::vector<int>{16});
  EXPECT_EQ(qscales_of(out / "groundtruth" / "own"), std::vector<int>{16});

  // Each override says which runs took it.
  EXPECT_NE(result.output.find(
                "compare: --set photons.photons=2000 applies to every run: "
                "pipelines/cornell-box-groundtruth.yaml (the ground truth), pipelines/cornell-box-static.yaml, " +
                mine.string() + "\n"),
            std::string::npos)
      << result.output;
  EXPECT_NE(result.output.find("compare: --set my-test:indirect.strategy=per_pixel applies to the runs of " +
                               mine.string() + "\n"),
            std::string::npos)
      << result.output;
}

}  // namespace
}  // namespace r2m
