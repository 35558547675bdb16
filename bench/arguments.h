#pragma once
// What the benchmarks' key=value arguments hold: lists, comma-separated.
#include <sstream>
#include <string>
#include <vector>

namespace r2m::bench {

// The non-empty parts of `text` between separators.
inline std::vector<std::string> split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  std::stringstream in(text);
  for (std::string part; std::getline(in, part, separator);)
    if (!part.empty()) parts.push_back(part);
  return parts;
}

}  // namespace r2m::bench
