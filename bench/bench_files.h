#pragma once
// Where a benchmark finds the repository (its pipelines) and the shared scene assets.
#include <cstdlib>
#include <filesystem>
#include <string>

namespace r2m::bench {

inline std::filesystem::path source_dir() {
  if (const char* dir = std::getenv("R2M_SOURCE_DIR")) return dir;
#ifdef R2M_BENCH_SOURCE_DIR
  return R2M_BENCH_SOURCE_DIR;
#else
  // A relative __FILE__ (ccache's base_dir rewrites it) is relative to the folder this was
  // compiled in, which is the one the executable is built into.
  const std::filesystem::path file(__FILE__);
  const std::filesystem::path absolute =
      file.is_absolute() ? file : std::filesystem::read_symlink("/proc/self/exe").parent_path() / file;
  return absolute.lexically_normal().parent_path().parent_path();
#endif
}

// Whether R2M_ASSETS holds `name` (a scene folder such as "sponza").
inline bool asset_present(const std::string& name) {
  const char* assets = std::getenv("R2M_ASSETS");
  return assets && std::filesystem::exists(std::filesystem::path(assets) / name);
}

}  // namespace r2m::bench
