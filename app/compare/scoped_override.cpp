#include "app/compare/scoped_override.h"

#include <stdexcept>

#include <fmt/format.h>

#include "graph/pipeline.h"

namespace r2m::app {

ScopedOverride parse_scoped_override(const std::string& text) {
  // Node and parameter names hold no ':', and a value may (a path, a YAML map), so the scope
  // ends at the last ':' before the '='; a path with ':' in it still reads as one scope.
  const std::size_t equals = text.find('=');
  const std::size_t colon = text.rfind(':', equals);
  ScopedOverride result{.scope = "", .set = text};
  if (colon != std::string::npos) {
    result.scope = text.substr(0, colon);
    result.set = text.substr(colon + 1);
  }
  const auto invalid = [&] {
    return std::invalid_argument(fmt::format("expects [PIPELINE:]node.parameter=value, got '{}'", text));
  };
  if (colon != std::string::npos && result.scope.empty()) throw invalid();
  try {
    graph::ParameterOverride::parse(result.set);
  } catch (const std::invalid_argument&) {
    throw invalid();
  }
  return result;
}

bool applies_to(const ScopedOverride& override, const std::filesystem::path& pipeline) {
  if (override.scope.empty() || override.scope == pipeline.stem().string()) return true;
  std::error_code ec;
  return std::filesystem::equivalent(override.scope, pipeline, ec);
}

}  // namespace r2m::app
