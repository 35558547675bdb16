// The node catalogue as a whole: every registered type is complete and documented, its
// defaults are valid values of its own parameters, its source carries the doc block whose
// parameter table agrees with the descriptor (kind, default, range), and every pipeline
// shipped in pipelines/ validates.
#include <array>
#include <cmath>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include <gtest/gtest.h>

#include "graph/pipeline.h"
#include "nodes/all_nodes.h"
#include "tests/test_support.h"

namespace r2m {
namespace {

// The source file that defines a node type (the one whose descriptor names it).
std::filesystem::path source_of(std::string_view type_name) {
  const std::string needle = ".type_name = \"" + std::string(type_name) + "\"";
  for (const auto& entry : std::filesystem::recursive_directory_iterator(testing::source_dir() / "nodes"))
    if (entry.path().extension() == ".cpp" && testing::read_bytes(entry.path()).find(needle) != std::string::npos)
      return entry.path();
  return {};
}

// The rows of a doc block's parameter table ("// | name | kind | default | range | doc |"), by
// parameter name: {kind, default, range}.
std::map<std::string, std::array<std::string, 3>> parameter_rows(const std::string& header) {
  std::map<std::string, std::array<std::string, 3>> rows;
  static const std::regex row(R"(^// \|\s*([A-Za-z0-9_.]+)\s*\|\s*([^|]*?)\s*\|\s*([^|]*?)\s*\|\s*([^|]*?)\s*\|)");
  std::istringstream lines(header);
  std::smatch match;
  for (std::string line; std::getline(lines, line);)
    if (std::regex_search(line, match, row) && match[1] != "parameter") rows[match[1]] = {match[2], match[3], match[4]};
  return rows;
}

// A number as doc blocks write it: 0.5, 1e-6, 10^7, 2^53; NaN when it is none.
double number_in(const std::string& text) {
  const std::size_t power = text.find('^');
  try {
    std::size_t used = 0;
    if (power != std::string::npos)
      return std::pow(std::stod(text.substr(0, power)), std::stod(text.substr(power + 1), &used));
    const double value = std::stod(text, &used);
    return used == text.size() ? value : std::nan("");
  } catch (const std::exception&) {
    return std::nan("");
  }
}

bool same_value(const std::string& documented, std::string_view declared) {
  const double a = number_in(documented), b = number_in(std::string(declared));
  if (!std::isnan(a) || !std::isnan(b)) return a == b;
  const auto unquoted = [](std::string_view t) { return t == "\"\"" ? std::string_view{} : t; };
  return unquoted(documented) == unquoted(declared);
}

// The range column: "a..b" for numbers (empty when unbounded), "x, y" for choices.
bool same_range(const std::string& documented, const graph::ParamSpec& p) {
  if (p.kind == graph::ParamKind::choice) {
    std::string choices;
    for (std::string_view c : p.choices) choices += (choices.empty() ? "" : ", ") + std::string(c);
    return documented == choices;
  }
  if (std::isinf(p.min) && std::isinf(p.max)) return documented.empty();
  const std::size_t dots = documented.find("..");
  return dots != std::string::npos && number_in(documented.substr(0, dots)) == p.min &&
         number_in(documented.substr(dots + 2)) == p.max;
}

TEST(Registry, EveryNodeTypeIsCompleteAndDocumented) {
  const auto& all = nodes::registry().all();
  ASSERT_FALSE(all.empty());
  for (const graph::NodeDescriptor* d : all) {
    SCOPED_TRACE(std::string(d->type_name));
    EXPECT_FALSE(d->doc.empty());
    EXPECT_NE(d->create, nullptr);
    EXPECT_TRUE(d->side_effect || !d->outputs.empty()) << "a node with no output must be a sink";
    for (const auto& p : d->inputs) {
      EXPECT_NE(p.type, nullptr);
      EXPECT_FALSE(p.doc.empty()) << p.name;
      if (p.accepts_delayed) EXPECT_FALSE(p.initial_doc.empty()) << p.name;
    }
    for (const auto& p : d->outputs) {
      EXPECT_NE(p.type, nullptr);
      EXPECT_FALSE(p.doc.empty()) << p.name;
    }
    // The doc block at the top of the source lists every parameter (Mitsuba-style plugin docs).
    const std::filesystem::path source = source_of(d->type_name);
    ASSERT_FALSE(source.empty()) << "no source names this type";
    const std::string text = testing::read_bytes(source);
    const std::string header = text.substr(0, text.find("#include"));
    EXPECT_NE(header.find("Example"), std::string::npos) << source << " has no YAML example in its doc block";
    std::set<std::string_view> names;
    for (const auto& p : d->parameters)
      EXPECT_TRUE(names.insert(p.name).second) << "parameter declared twice: " << p.name;
    const auto rows = parameter_rows(header);
    for (const auto& p : d->parameters) {
      EXPECT_FALSE(p.doc.empty()) << p.name;
      const auto row = rows.find(std::string(p.name));
      if (row == rows.end()) {
        ADD_FAILURE() << source << ": doc block lacks parameter " << p.name;
        continue;
      }
      const auto& [kind, default_value, range] = row->second;
      EXPECT_EQ(kind, graph::to_string(p.kind)) << source << ": doc block's kind of " << p.name;
      EXPECT_TRUE(same_value(default_value, p.default_value))
          << source << ": doc block says " << p.name << " defaults to " << default_value << ", the descriptor "
          << p.default_value;
      EXPECT_TRUE(same_range(range, p)) << source << ": doc block's range of " << p.name << " is '" << range << "'";
    }
    EXPECT_EQ(rows.size(), names.size()) << source << ": doc block lists parameters the descriptor lacks";
  }
}

TEST(Registry, DefaultsAreValidValues) {
  // Loading a one-node pipeline per type applies every default through the normal checks.
  for (const graph::NodeDescriptor* d : nodes::registry().all()) {
    graph::PipelineLoader loader(nodes::registry());
    graph::Diagnostics diagnostics;
    graph::Pipeline pipeline = loader.parse_text(
        "nodes:\n  n: {type: " + std::string(d->type_name) + "}\n", "defaults.yaml", diagnostics);
    loader.create(pipeline, diagnostics);
    EXPECT_NO_THROW(loader.apply_parameters(pipeline, {}, diagnostics)) << d->type_name;
    for (const auto& item : diagnostics.items())
      EXPECT_EQ(item.message.find("needs parameter"), std::string::npos) << item.format();
  }
}

TEST(Registry, ShippedPipelinesValidate) {
  int checked = 0;
  for (const auto& entry : std::filesystem::directory_iterator(testing::source_dir() / "pipelines")) {
    if (entry.path().extension() != ".yaml") continue;
    graph::PipelineLoader loader(nodes::registry());
    try {
      loader.load(entry.path(), {}, nullptr, false);
    } catch (const graph::PipelineError& e) {
      // Asset pipelines name scenes under scenes/ that load models through R2M_ASSETS; the
      // pipelines themselves must still be well formed.
      ADD_FAILURE() << e.what();
    }
    ++checked;
  }
  EXPECT_GT(checked, 0);
}

}  // namespace
}  // namespace r2m
