#pragma once
// A shipped pipeline loaded for a benchmark to rewrite (parameters, nodes, edges) and written
// where its run reads it.
#include <filesystem>
#include <fstream>
#include <string>

#include <yaml-cpp/yaml.h>

#include "bench/bench_files.h"

namespace r2m::bench {

// pipelines/<name>.yaml with its scene path made absolute, since the rewritten file lives
// elsewhere; renamed `new_name` unless that is empty.
inline YAML::Node load_pipeline(const std::string& name, const std::string& new_name = {}) {
  const std::filesystem::path original = source_dir() / "pipelines" / (name + ".yaml");
  YAML::Node pipeline = YAML::LoadFile(original.string());
  if (!new_name.empty()) pipeline["pipeline"] = new_name;
  pipeline["scene"] = (original.parent_path() / pipeline["scene"].as<std::string>()).lexically_normal().string();
  return pipeline;
}

// Writes the pipeline as <folder>/<its name>.yaml and returns that path.
inline std::filesystem::path write_pipeline(const YAML::Node& pipeline, const std::filesystem::path& folder) {
  const std::filesystem::path path = folder / (pipeline["pipeline"].as<std::string>() + ".yaml");
  std::ofstream(path) << pipeline;
  return path;
}

}  // namespace r2m::bench
