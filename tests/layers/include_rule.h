#pragma once
// The include rule of docs/ARCHITECTURE.md as a function, so that the suite can check the
// tree against it and a unit test can show that it rejects what it should.
#include <map>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace r2m::layers {

// One folder under nodes/: a stage (node types, maybe payloads) or a graph-free library.
struct Folder {
  bool library = false;                // graph-free: includes nothing from graph/
  std::string payloads;                // file name of its payloads header, empty if none
  std::set<std::string> public_headers;  // file names other stages' code may include
};
using Layout = std::map<std::string, Folder, std::less<>>;  // by folder name under nodes/

// The layout table of ARCHITECTURE.md (header row "| folder | kind | payloads header | public
// library headers |"); malformed rows are reported in `errors`.
Layout parse_layout(std::string_view markdown, std::vector<std::string>& errors);

// The "..." includes of a source file, in order.
std::vector<std::string> quoted_includes(std::string_view source);

// Why `file` (a path from the repository root) may not include `included` (as written in the
// include); empty when it may.
std::string include_violation(const Layout& layout, std::string_view file, std::string_view included);

}  // namespace r2m::layers
