#pragma once
// What the scene YAML loader (loader.cpp) shares with the mesh format readers it calls
// (gltf_loader.cpp): the loading context, the YAML's material assignment for a mesh file, and
// the texture and material tables they both add to. Not part of the scene model's interface.
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "nodes/scene/scene.h"

namespace r2m::scene::loading {

struct Context {
  std::filesystem::path file;
  std::filesystem::path folder;
  LoadOptions options;
  std::vector<std::filesystem::path> search_path;
  Scene* scene = nullptr;
  std::map<std::string, std::uint32_t> material_by_name;
  std::map<std::string, int> texture_by_path;
};

struct MaterialRule {
  std::uint32_t material = 0;
  std::optional<Bounds> box;
  std::optional<glm::vec3> normal;
  float min_cos = 0.7f;
  std::optional<std::string> group;
  bool matches(const glm::vec3& centroid, const glm::vec3& normal_dir, const std::string& group_name) const {
    if (box && (glm::any(glm::lessThan(centroid, box->min)) || glm::any(glm::greaterThan(centroid, box->max))))
      return false;
    if (normal && glm::dot(normal_dir, *normal) < min_cos) return false;
    if (group && *group != group_name) return false;
    return true;
  }
};

struct MeshAssignment {
  std::optional<std::uint32_t> all;                  // `material:` overrides every face
  std::map<std::string, std::uint32_t> by_name;      // `materials:` file material -> scene material
  std::vector<MaterialRule> rules;                   // `material_rules:` first match wins
};

// A warning for LoadStatistics and the log.
void warn(Context& ctx, const std::string& message);

// Relative paths resolve against `folder`, then each R2M_ASSETS folder.
std::optional<std::filesystem::path> resolve(const Context& ctx, const std::filesystem::path& folder,
                                             const std::string& name);
std::string search_description(const Context& ctx, const std::filesystem::path& folder);

// An 8-bit sRGB image (1 to 4 channels, row 0 at the top) as a linear texture.
Texture texture_from_bytes(std::string name, int width, int height, int channels, const unsigned char* data);
// Loads (once per resolved path) an image file as a texture; `referrer` names the file whose
// reference it was, for the error message.
int load_texture(Context& ctx, const std::filesystem::path& folder, const std::string& name,
                 const std::string& referrer, int line);

std::uint32_t add_material(Context& ctx, Material material);
std::uint32_t default_material(Context& ctx);

// ---------------------------------------------------------------------------------------------
// glTF 2.0 (gltf_loader.cpp)

struct GltfOptions {
  bool use_camera = false;          // the file's first perspective camera becomes the scene's
  std::optional<TimeWrap> wrap;     // for the file's animations; default: clamp
};

struct GltfResult {
  std::vector<Object> objects;      // meshes with their node chains (rigid) or deformations
  std::vector<Light> lights;        // KHR_lights_punctual, with their node chains as motion
  std::optional<CameraPath> camera;
};

// Throws SceneError naming the file with every problem found in it (all of them, not the
// first); features it ignores become warnings naming the file and the object.
GltfResult load_gltf(Context& ctx, const std::filesystem::path& path, const MeshAssignment& assignment,
                     const GltfOptions& options);

}  // namespace r2m::scene::loading
