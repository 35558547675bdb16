#pragma once
// compare's `--set [PIPELINE:]node.parameter=value`. Unscoped, an override reaches every run,
// the ground truth too; scoped, only the runs of the pipeline it names, so that a pipeline can
// be compared with a parameter that the ground truth's node does not have
// (`--set cornell-box:indirect.strategy=per_pixel` against a brute_force ground truth).
#include <filesystem>
#include <string>

namespace r2m::app {

struct ScopedOverride {
  std::string scope;  // a pipeline file's stem or path; empty: every run
  std::string set;    // node.parameter=value, as `r2m run --set` takes it
};

// Throws std::invalid_argument, naming the form, when `text` is not [PIPELINE:]node.parameter=value.
ScopedOverride parse_scoped_override(const std::string& text);

// Whether the runs of `pipeline` take `override`: its scope is empty, the file's stem or a
// path to the same file.
bool applies_to(const ScopedOverride& override, const std::filesystem::path& pipeline);

}  // namespace r2m::app
