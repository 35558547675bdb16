#pragma once
// Helpers of the numerical stress tests: generated scenes and pipelines in a temporary
// folder, runs of the built r2m with `--dump aux`, and PFM read-back.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "app/compare/image_files.h"
#include "tests/test_support.h"

namespace r2m::stress {

using app::FloatImage;

// An aux buffer the run must have written.
inline FloatImage read_pfm(const std::filesystem::path& path) {
  std::optional<FloatImage> image = app::read_pfm(path);
  if (!image) throw std::runtime_error("missing PFM: " + path.string());
  return std::move(*image);
}

inline std::filesystem::path aux_file(const std::filesystem::path& out, int frame, const std::string& name) {
  char stem[16];
  std::snprintf(stem, sizeof stem, "%04d", frame);
  return out / "aux" / (std::string(stem) + "_" + name + ".pfm");
}

// Every PFM the run dumped, and the number of non-finite values in each that has any.
struct AuxScan {
  int files = 0;
  std::set<std::string> names;  // radiance, luminance, depth, ...
  std::vector<std::string> non_finite;  // "0003_radiance.pfm: 12 of 3072 values"
};

inline AuxScan scan_aux(const std::filesystem::path& out) {
  AuxScan scan;
  for (const auto& entry : std::filesystem::directory_iterator(out / "aux")) {
    if (entry.path().extension() != ".pfm") continue;
    const FloatImage image = read_pfm(entry.path());
    std::size_t bad = 0;
    for (float v : image.pixels) bad += std::isfinite(v) ? 0 : 1;
    ++scan.files;
    const std::string stem = entry.path().stem().string();
    scan.names.insert(stem.substr(stem.find('_') + 1));
    if (bad > 0)
      scan.non_finite.push_back(entry.path().filename().string() + ": " + std::to_string(bad) + " of " +
                                std::to_string(image.pixels.size()) + " values");
  }
  return scan;
}

inline double mean(const FloatImage& image) {
  double sum = 0;
  for (float v : image.pixels) sum += v;
  return image.pixels.empty() ? 0 : sum / static_cast<double>(image.pixels.size());
}

// Root-mean-square difference relative to the reference's RMS value.
inline double relative_rms_difference(const FloatImage& reference, const FloatImage& test) {
  if (reference.pixels.size() != test.pixels.size()) throw std::invalid_argument("image sizes differ");
  double difference = 0, magnitude = 0;
  for (std::size_t i = 0; i < reference.pixels.size(); ++i) {
    const double d = static_cast<double>(test.pixels[i]) - reference.pixels[i];
    difference += d * d;
    magnitude += static_cast<double>(reference.pixels[i]) * reference.pixels[i];
  }
  return magnitude > 0 ? std::sqrt(difference / magnitude) : std::sqrt(difference);
}

// Multiplies every length of a scene (positions, sizes, radii, translations, camera keys)
// by `factor`, leaving angles, colours and times alone.
inline void scale_lengths(YAML::Node node, double factor, bool inside_length = false) {
  static const std::set<std::string> length_keys{"corners", "size", "translate", "position", "target",
                                                 "radius",  "centre", "min",    "max"};
  if (node.IsScalar() && inside_length) {
    node = node.as<double>() * factor;
  } else if (node.IsSequence()) {
    for (std::size_t i = 0; i < node.size(); ++i) scale_lengths(node[i], factor, inside_length);
  } else if (node.IsMap()) {
    for (auto it = node.begin(); it != node.end(); ++it)
      scale_lengths(it->second, factor, inside_length || length_keys.count(it->first.as<std::string>()) > 0);
  }
}

inline std::string emit(const YAML::Node& node) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << node;
  return out.c_str();
}

// A scene and a pipeline written into one folder, and runs of the pipeline.
class StressRun {
 public:
  // `pipeline_file` (relative to the source folder) with its scene pointed at the generated one.
  explicit StressRun(const std::string& scene_yaml,
                     const std::string& pipeline_file = "tests/robustness/pipelines/cornell-box-gi-stress.yaml") {
    const std::filesystem::path scene_file = folder_.path() / "scene.yaml";
    std::ofstream(scene_file) << scene_yaml;
    YAML::Node pipeline = YAML::LoadFile((testing::source_dir() / pipeline_file).string());
    pipeline["scene"] = scene_file.string();
    pipeline_file_ = folder_.path() / "pipeline.yaml";
    std::ofstream(pipeline_file_) << emit(pipeline);
  }

  const std::filesystem::path& folder() const { return folder_.path(); }
  std::filesystem::path out() const { return folder_.path() / "out"; }

  testing::CommandResult run(const std::string& arguments) const {
    return testing::run_r2m("run '" + pipeline_file_.string() + "' --quiet --dump aux --out '" + out().string() + "' " +
                            arguments);
  }

 private:
  testing::TemporaryFolder folder_;
  std::filesystem::path pipeline_file_;
};

// Fewer photons, anchors and cache records than the stress pipeline's own: a thousand frames
// in about ten seconds.
inline const char* thousand_frame_settings =
    "--set photons.photons=2000 --set photons.anchors=100 --set photons.dynamic_photons=128 --set photons.bounces=2 "
    "--set direct.area_samples=4 --set indirect.max_cut=64 --set indirect.accuracy=0.5 --set indirect.min_spacing=4";

inline YAML::Node cornell_box() { return YAML::LoadFile((testing::source_dir() / "scenes/cornell-box.yaml").string()); }

}  // namespace r2m::stress
