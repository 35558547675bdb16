// Which runs `r2m compare` makes: a ground truth named with --groundtruth beside a pipeline that
// has no <scene>-groundtruth.yaml of its own. One frame at 32x32, few photons, of the static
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

}  // namespace
}  // namespace r2m
