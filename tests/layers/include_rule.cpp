#include "tests/layers/include_rule.h"

#include <regex>
#include <sstream>

namespace r2m::layers {
namespace {

std::string trim(std::string_view text) {
  const std::size_t begin = text.find_first_not_of(" \t");
  if (begin == std::string_view::npos) return {};
  const std::size_t end = text.find_last_not_of(" \t");
  return std::string(text.substr(begin, end - begin + 1));
}

// The cells of a Markdown table row "| a | b |", trimmed.
std::vector<std::string> cells_of(const std::string& line) {
  std::vector<std::string> cells;
  std::size_t start = line.find('|') + 1;
  for (std::size_t bar = line.find('|', start); bar != std::string::npos; bar = line.find('|', start)) {
    cells.push_back(trim(std::string_view(line).substr(start, bar - start)));
    start = bar + 1;
  }
  return cells;
}

// "`a.h`, `b.h`" -> {a.h, b.h}; "—" or empty -> {}.
std::set<std::string> names_in(const std::string& cell) {
  std::set<std::string> names;
  static const std::regex quoted("`([^`]+)`");
  for (auto it = std::sregex_iterator(cell.begin(), cell.end(), quoted); it != std::sregex_iterator(); ++it)
    names.insert((*it)[1]);
  return names;
}

// nodes/<folder>/... -> <folder>; a file directly in nodes/ (the registry) or elsewhere -> "".
std::string_view folder_of(std::string_view path) {
  if (!path.starts_with("nodes/")) return {};
  const std::string_view rest = path.substr(6);
  const std::size_t slash = rest.find('/');
  return slash == std::string_view::npos ? std::string_view{} : rest.substr(0, slash);
}

bool is_test(std::string_view path) {
  const std::string_view name = path.substr(path.rfind('/') + 1);
  return name.ends_with("_test.cpp");
}

}  // namespace

Layout parse_layout(std::string_view markdown, std::vector<std::string>& errors) {
  Layout layout;
  std::istringstream in{std::string(markdown)};
  std::string line;
  bool in_table = false;
  int line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    if (!in_table) {
      in_table = cells_of(line) == std::vector<std::string>{"folder", "kind", "payloads header", "public library headers"};
      continue;
    }
    if (line.rfind("|", 0) != 0) break;  // the table ends at its first line that is not a row
    const std::vector<std::string> cells = cells_of(line);
    if (cells.size() == 4 && cells[0].find_first_not_of("-: ") == std::string::npos) continue;  // separator
    const std::set<std::string> folder = names_in(cells.empty() ? "" : cells[0]);
    const std::set<std::string> payloads = names_in(cells.size() > 2 ? cells[2] : "");
    if (cells.size() != 4 || folder.size() != 1 || !folder.begin()->starts_with("nodes/") ||
        (cells[1] != "stage" && cells[1] != "library") || payloads.size() > 1 ||
        (cells[1] == "library" && !payloads.empty())) {
      errors.push_back("layout table line " + std::to_string(line_number) + ": expected | `nodes/<folder>` | " +
                       "stage or library | `<folder>_payloads.h` or — | `header.h`, ... |, got: " + line);
      continue;
    }
    Folder entry;
    entry.library = cells[1] == "library";
    if (!payloads.empty()) entry.payloads = *payloads.begin();
    entry.public_headers = names_in(cells[3]);
    layout[folder.begin()->substr(6)] = entry;
  }
  if (layout.empty()) errors.push_back("no layout table (| folder | kind | payloads header | public library headers |)");
  return layout;
}

std::vector<std::string> quoted_includes(std::string_view source) {
  std::vector<std::string> includes;
  static const std::regex include(R"re(^\s*#\s*include\s*"([^"]+)")re");
  std::istringstream in{std::string(source)};
  std::string line;
  std::smatch match;
  while (std::getline(in, line))
    if (std::regex_search(line, match, include)) includes.push_back(match[1]);
  return includes;
}

std::string include_violation(const Layout& layout, std::string_view file, std::string_view included) {
  const bool from_graph = file.starts_with("graph/");
  const bool from_nodes = file.starts_with("nodes/");
  if (from_graph && (included.starts_with("nodes/") || included.starts_with("app/")))
    return "the framework (graph/) includes nothing from nodes/ or app/";
  if (from_nodes && included.starts_with("app/")) return "nodes never include app code";
  if (!from_nodes) return {};

  const std::string_view source = folder_of(file);
  const auto own = layout.find(source);
  if (own != layout.end() && own->second.library && included.starts_with("graph/"))
    return "nodes/" + std::string(source) + " is a graph-free library: it includes nothing from graph/";

  const std::string_view target = folder_of(included);
  // The registry (nodes/all_nodes.*) names every node type; tests drive other stages' nodes.
  if (source.empty() || target.empty() || source == target || is_test(file)) return {};
  const auto other = layout.find(target);
  if (other == layout.end()) return "nodes/" + std::string(target) + " is not in ARCHITECTURE.md's layout table";
  const std::string inside(included.substr(6 + target.size() + 1));  // the path within the folder
  if (inside == other->second.payloads || other->second.public_headers.contains(inside)) return {};
  return "another stage's code includes only its payloads header and the public library headers "
         "ARCHITECTURE.md lists for it";
}

}  // namespace r2m::layers
