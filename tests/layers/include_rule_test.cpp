// The layers hold: the framework includes no node or app code, nodes include no app code, and
// a stage reaches another only through its payloads header and the public library headers
// docs/ARCHITECTURE.md lists (the table there is the rule this test reads).
#include "tests/layers/include_rule.h"

#include <regex>
#include <sstream>

#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace r2m::layers {
namespace {

constexpr const char* small_layout = R"(Some prose.

| folder | kind | payloads header | public library headers |
|---|---|---|---|
| `nodes/scene` | stage | `scene_payloads.h` | `scene.h` |
| `nodes/codec` | stage | `codec_payloads.h` | `coded_picture.h`, `ffmpeg/ffmpeg_encoder.h` |
| `nodes/masking` | library | — | `luma_dct.h` |
| `nodes/shade` | stage | — | |

More prose.
)";

TEST(IncludeRule, ParsesTheLayoutTable) {
  std::vector<std::string> errors;
  const Layout layout = parse_layout(small_layout, errors);
  EXPECT_TRUE(errors.empty()) << errors.front();
  ASSERT_EQ(layout.size(), 4u);
  EXPECT_EQ(layout.at("scene").payloads, "scene_payloads.h");
  EXPECT_EQ(layout.at("codec").public_headers, (std::set<std::string>{"coded_picture.h", "ffmpeg/ffmpeg_encoder.h"}));
  EXPECT_TRUE(layout.at("masking").library);
  EXPECT_TRUE(layout.at("shade").payloads.empty());

  parse_layout("| folder | kind | payloads header | public library headers |\n|---|---|---|---|\n"
               "| `nodes/x` | library | `x_payloads.h` | |\n| scene | stage | | |\n| `nodes/y` | stage | | |\n",
               errors);
  EXPECT_EQ(errors.size(), 2u) << "a library with payloads and a folder not in backquotes are errors";
  errors.clear();
  parse_layout("no table here", errors);
  EXPECT_EQ(errors.size(), 1u);
}

TEST(IncludeRule, FindsQuotedIncludes) {
  EXPECT_EQ(quoted_includes("#include <vector>\n#include \"graph/node.h\"\n  #  include \"nodes/a/b.h\" // why\n"
                            "// #include \"app/x.h\" is prose\n"),
            (std::vector<std::string>{"graph/node.h", "nodes/a/b.h"}));
}

TEST(IncludeRule, RejectsWhatCrossesALayer) {
  std::vector<std::string> errors;
  const Layout layout = parse_layout(small_layout, errors);
  struct Case {
    const char* file;
    const char* included;
    bool allowed;
  };
  const Case cases[] = {
      {"graph/executor.cpp", "graph/node.h", true},
      {"graph/executor.cpp", "nodes/scene/scene.h", false},
      {"graph/executor.cpp", "app/serve/session.h", false},
      {"nodes/shade/x.cpp", "app/compare/bench.h", false},
      {"nodes/shade/x_test.cpp", "app/compare/bench.h", false},
      {"nodes/shade/x.cpp", "nodes/shade/y.h", true},
      {"nodes/shade/x.cpp", "nodes/scene/scene_payloads.h", true},
      {"nodes/shade/x.cpp", "nodes/scene/scene.h", true},
      {"nodes/shade/x.cpp", "nodes/scene/scene_source.h", false},  // a node header
      {"nodes/shade/x.cpp", "nodes/codec/ffmpeg/ffmpeg_encoder.h", true},
      {"nodes/shade/x.cpp", "nodes/codec/ffmpeg_encoder.h", false},
      {"nodes/shade/x.cpp", "nodes/codec/ffmpeg/codec_payloads.h", false},
      {"nodes/shade/x.cpp", "nodes/unlisted/thing.h", false},
      {"nodes/shade/x_test.cpp", "nodes/scene/scene_source.h", true},  // tests drive other nodes
      {"nodes/all_nodes.cpp", "nodes/scene/scene_source.h", true},     // the registry
      {"nodes/masking/model.cpp", "graph/payload.h", false},
      {"nodes/masking/model.cpp", "nodes/masking/luma_dct.h", true},
      {"nodes/codec/encode.cpp", "nodes/masking/luma_dct.h", true},
      {"nodes/codec/encode.cpp", "nodes/masking/fast_math.h", false},
      {"app/main.cpp", "nodes/scene/scene_source.h", true},
      {"tests/x.cpp", "app/main.h", true},
  };
  for (const Case& c : cases)
    EXPECT_EQ(include_violation(layout, c.file, c.included).empty(), c.allowed) << c.file << " -> " << c.included;
}

TEST(IncludeRule, TheTreeKeepsItsLayers) {
  const std::filesystem::path root = testing::source_dir();
  std::vector<std::string> errors;
  const Layout layout = parse_layout(testing::read_bytes(root / "docs" / "ARCHITECTURE.md"), errors);
  for (const std::string& e : errors) ADD_FAILURE() << "docs/ARCHITECTURE.md: " << e;

  // The table is true: every folder under nodes/ is in it, and every header it names exists.
  for (const auto& entry : std::filesystem::directory_iterator(root / "nodes"))
    if (entry.is_directory())
      EXPECT_TRUE(layout.contains(entry.path().filename().string()))
          << "docs/ARCHITECTURE.md's layout table lacks nodes/" << entry.path().filename().string();
  for (const auto& [folder, entry] : layout) {
    std::set<std::string> named = entry.public_headers;
    if (!entry.payloads.empty()) named.insert(entry.payloads);
    for (const std::string& header : named)
      EXPECT_TRUE(std::filesystem::exists(root / "nodes" / folder / header))
          << "docs/ARCHITECTURE.md names nodes/" << folder << "/" << header << ", which does not exist";
  }

  int files = 0;
  static const std::regex binding(R"(^\s*R2M_PAYLOAD_TYPE(_ROWS)?\()");
  for (const char* top : {"graph", "nodes"}) {
    for (const auto& entry : std::filesystem::recursive_directory_iterator(root / top)) {
      const std::string extension = entry.path().extension().string();
      if (!entry.is_regular_file() || (extension != ".h" && extension != ".cpp")) continue;
      const std::string file = std::filesystem::relative(entry.path(), root).generic_string();
      const std::string text = testing::read_bytes(entry.path());
      ++files;
      for (const std::string& included : quoted_includes(text)) {
        const std::string why = include_violation(layout, file, included);
        EXPECT_TRUE(why.empty()) << file << " includes " << included << ": " << why;
      }
      // Payloads have one home per stage: types are bound to payload names only there.
      if (top == std::string("nodes") && !entry.path().filename().string().ends_with("_payloads.h")) {
        std::istringstream lines(text);
        for (std::string line; std::getline(lines, line);)
          EXPECT_FALSE(std::regex_search(line, binding))
              << file << " binds a payload type outside its stage's payloads header: " << line;
      }
    }
  }
  EXPECT_GT(files, 100);
}

}  // namespace
}  // namespace r2m::layers
