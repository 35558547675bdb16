// The table of bad scenes (DESIGN.md "Tests", tier 2, for scenes): each file in
// tests/invalid_scenes/ starts with "# expect: <message>" (refused) or "# expect warning:
// <message>" (loaded, with that warning), and optionally "# at: <file>:<line>", the place the
// message must name (a path relative to the table's folder). Loading it must give that message
// there, and `r2m validate` on a pipeline of that scene must exit 2 for the refused ones and 0
// for the warned ones, printing the message either way: validate loads the scene as run does.
#include <fstream>
#include <optional>
#include <regex>
#include <sstream>

#include <gtest/gtest.h>

#include "nodes/scene/scene.h"
#include "tests/test_support.h"

namespace r2m {
namespace {

namespace fs = std::filesystem;

struct Case {
  fs::path file;
  std::string expected;
  bool warning = false;
  std::optional<fs::path> at_file;
  int at_line = 0;
};

fs::path table_folder() { return testing::source_dir() / "tests" / "invalid_scenes"; }

std::vector<Case> table() {
  std::vector<Case> cases;
  for (const auto& entry : fs::directory_iterator(table_folder())) {
    if (entry.path().extension() != ".yaml") continue;
    std::ifstream in(entry.path());
    std::string first, second;
    std::getline(in, first);
    std::getline(in, second);
    Case c{entry.path(), ""};
    const std::string error = "# expect: ", warning = "# expect warning: ", at = "# at: ";
    if (first.rfind(error, 0) == 0) {
      c.expected = first.substr(error.size());
    } else if (first.rfind(warning, 0) == 0) {
      c.expected = first.substr(warning.size());
      c.warning = true;
    } else {
      continue;
    }
    if (second.rfind(at, 0) == 0) {
      const std::string place = second.substr(at.size());
      const std::size_t colon = place.rfind(':');
      c.at_file = table_folder() / place.substr(0, colon);
      c.at_line = std::stoi(place.substr(colon + 1));
    }
    cases.push_back(c);
  }
  std::sort(cases.begin(), cases.end(), [](const Case& a, const Case& b) { return a.file < b.file; });
  return cases;
}

scene::LoadOptions no_assets() {
  scene::LoadOptions options;
  options.asset_path = {table_folder() / "no-assets"};
  return options;
}

TEST(InvalidScenes, TableCoversTheChecks) { EXPECT_GE(table().size(), 25u); }

TEST(InvalidScenes, EachIsRefusedOrWarnedWithItsLocatedMessage) {
  for (const Case& c : table()) {
    SCOPED_TRACE(c.file.filename().string());
    try {
      const auto scene = scene::load_scene(c.file, no_assets());
      ASSERT_TRUE(c.warning) << "loaded without error";
      std::string all;
      const std::string* found = nullptr;
      for (const std::string& w : scene->statistics.warnings) {
        all += w + "\n";
        if (w.find(c.expected) != std::string::npos) found = &w;
      }
      ASSERT_NE(found, nullptr) << "expected warning: " << c.expected << "\ngot:\n" << all;
      if (c.at_file) {
        EXPECT_NE(found->find(c.at_file->lexically_normal().string() + ":" + std::to_string(c.at_line)),
                  std::string::npos)
            << *found;
      }
    } catch (const scene::SceneError& e) {
      ASSERT_FALSE(c.warning) << "refused: " << e.what();
      EXPECT_NE(std::string(e.what()).find(c.expected), std::string::npos)
          << "expected: " << c.expected << "\ngot: " << e.what();
      if (c.at_file) {
        EXPECT_EQ(fs::weakly_canonical(e.file()), fs::weakly_canonical(*c.at_file)) << e.what();
        EXPECT_EQ(e.line(), c.at_line) << e.what();
      }
    }
  }
}

// A pipeline of the scene: the reference Cornell box pipeline with its scene replaced.
fs::path pipeline_for(const fs::path& scene_file, const fs::path& folder) {
  std::ifstream in(testing::source_dir() / "pipelines" / "cornell-box-reference.yaml");
  std::stringstream text;
  text << in.rdbuf();
  const std::string pipeline =
      std::regex_replace(text.str(), std::regex("scene: \\.\\./scenes/cornell-box\\.yaml"), "scene: " + scene_file.string());
  const fs::path file = folder / (scene_file.stem().string() + "-pipeline.yaml");
  std::ofstream(file) << pipeline;
  return file;
}

TEST(InvalidScenes, ValidateLoadsTheSceneAsRunDoes) {
  testing::TemporaryFolder folder;
  for (const Case& c : table()) {
    SCOPED_TRACE(c.file.filename().string());
    const fs::path pipeline = pipeline_for(c.file, folder.path());
    const auto result = testing::run_r2m("validate '" + pipeline.string() + "'");
    EXPECT_EQ(result.exit_code, c.warning ? 0 : 2) << result.output;
    EXPECT_NE(result.output.find(c.expected), std::string::npos) << result.output;
    if (c.at_file && !c.warning) {
      EXPECT_NE(result.output.find(c.at_file->lexically_normal().string() + ":" + std::to_string(c.at_line)),
                std::string::npos)
          << result.output;
    }
  }
}

TEST(InvalidScenes, RunRefusesAsValidateDoes) {
  // One case through `r2m run`: the same message, exit 2, before any frame.
  testing::TemporaryFolder folder;
  const fs::path scene = table_folder() / "05-no-light-source.yaml";
  const auto result = testing::run_r2m("run '" + pipeline_for(scene, folder.path()).string() + "' --frames 1 --out '" +
                                       (folder.path() / "out").string() + "' --quiet");
  EXPECT_EQ(result.exit_code, 2) << result.output;
  EXPECT_NE(result.output.find("the scene has no light source"), std::string::npos) << result.output;
}

}  // namespace
}  // namespace r2m
