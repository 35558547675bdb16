// The table of invalid command lines (tests/invalid_command_lines.txt): each must exit with 2,
// as an invalid pipeline does, and say in one line what is wrong; help is no error.
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace r2m {
namespace {

struct Case {
  int line = 0;
  std::string arguments;  // after "r2m"
  std::string expected;
};

std::vector<Case> table() {
  std::vector<Case> cases;
  std::ifstream in(testing::source_dir() / "tests" / "invalid_command_lines.txt");
  const std::string marker = "  # expect: ";
  int number = 0;
  for (std::string line; std::getline(in, line);) {
    ++number;
    if (line.rfind("r2m", 0) != 0) continue;
    const std::size_t at = line.find(marker);
    if (at == std::string::npos) continue;
    cases.push_back({number, line.substr(3, at - 3), line.substr(at + marker.size())});
  }
  return cases;
}

std::vector<std::string> nonempty_lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) lines.push_back(line);
  return lines;
}

TEST(InvalidCommandLines, TableHoldsAtLeastThirtyCases) { EXPECT_GE(table().size(), 30u); }

TEST(InvalidCommandLines, EachExitsWithTwoAndOneLine) {
  for (const Case& c : table()) {
    SCOPED_TRACE("tests/invalid_command_lines.txt:" + std::to_string(c.line) + ": r2m" + c.arguments);
    const testing::CommandResult result = testing::run_r2m(c.arguments);
    EXPECT_EQ(result.exit_code, 2) << result.output;
    const std::vector<std::string> lines = nonempty_lines(result.output);
    ASSERT_EQ(lines.size(), 1u) << result.output;
    EXPECT_NE(lines.front().find(c.expected), std::string::npos)
        << "expected: " << c.expected << "\ngot: " << lines.front();
  }
}

TEST(CommandLineHelp, ExitsWithZeroForEveryVerb) {
  for (const char* arguments : {"--help", "run --help", "compare --help", "bench --help", "validate --help",
                                "nodes --help", "graph --help", "serve --help"}) {
    SCOPED_TRACE(arguments);
    const testing::CommandResult result = testing::run_r2m(arguments);
    EXPECT_EQ(result.exit_code, 0) << result.output;
    EXPECT_NE(result.output.find("Usage:"), std::string::npos) << result.output;
  }
}

// The option descriptions name the range, as the errors do.
TEST(CommandLineHelp, NamesTheAcceptedRanges) {
  const testing::CommandResult result = testing::run_r2m("run --help");
  for (const char* range : {"--frames INT:>=1", "--frames-in-flight INT:1..64", "--resolution TEXT:WxH"})
    EXPECT_NE(result.output.find(range), std::string::npos) << range << "\n" << result.output;
}

}  // namespace
}  // namespace r2m
