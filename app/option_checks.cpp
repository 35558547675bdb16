#include "app/option_checks.h"

#include <limits>

#include <fmt/format.h>

#include "app/compare/pipeline_run.h"
#include "app/compare/scoped_override.h"
#include "graph/pipeline.h"

namespace r2m::app {
namespace {

// CLI11 runs the checks on the text before converting it, so the check converts it itself:
// "two" is refused with the accepted range too, not with CLI11's conversion error, which has none.
CLI::Validator integer_range(long long minimum, long long maximum, std::string within, std::string integer_within,
                             std::string description) {
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        long long value = 0;
        if (!CLI::detail::lexical_cast(text, value)) return fmt::format("must be {}, got '{}'", integer_within, text);
        if (value < minimum || value > maximum) return fmt::format("must be {}, got {}", within, text);
        return "";
      },
      description);
}

}  // namespace

CLI::Validator at_least(int minimum) {
  return integer_range(minimum, std::numeric_limits<int>::max(), fmt::format("at least {}", minimum),
                       fmt::format("an integer of at least {}", minimum), fmt::format(">={}", minimum));
}

CLI::Validator between(int minimum, int maximum) {
  return integer_range(minimum, maximum, fmt::format("between {} and {}", minimum, maximum),
                       fmt::format("an integer between {} and {}", minimum, maximum),
                       fmt::format("{}..{}", minimum, maximum));
}

CLI::Validator resolution() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        return parse_resolution(text) ? "" : fmt::format("must be {}, got '{}'", resolution_range, text);
      },
      "WxH");
}

CLI::Validator parameter_override() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        try {
          graph::ParameterOverride::parse(text);
        } catch (const std::invalid_argument&) {
          return fmt::format("expects node.parameter=value, got '{}'", text);
        }
        return "";
      },
      "NODE.PARAMETER=VALUE");
}

CLI::Validator scoped_parameter_override() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        try {
          parse_scoped_override(text);
        } catch (const std::invalid_argument& e) {
          return e.what();
        }
        return "";
      },
      "[PIPELINE:]NODE.PARAMETER=VALUE");
}

}  // namespace r2m::app
