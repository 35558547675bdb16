#pragma once
// r2m's option checks as CLI11 validators: the parser refuses an invalid command line before
// any work, in one line that names the option and what it accepts ("--frames: must be at
// least 1, got 0"). CLI11's PositiveNumber printed the range of a double instead.
#include <CLI/CLI.hpp>

namespace r2m::app {

// An integer no smaller than `minimum`.
CLI::Validator at_least(int minimum);

// An integer from `minimum` to `maximum`.
CLI::Validator between(int minimum, int maximum);

// WxH as load_pipeline accepts it (resolution_range), checked here so that every verb refuses
// it up front rather than the encoder late, inside a run.
CLI::Validator resolution();

// `--set node.parameter=value`.
CLI::Validator parameter_override();

// compare's `--set [PIPELINE:]node.parameter=value`.
CLI::Validator scoped_parameter_override();

}  // namespace r2m::app
