#pragma once
// What the parts of the scene loader share: the loading context (with the problems collected so
// far), the YAML's material assignment for a mesh file, the texture and material tables, and the
// entry points of the format readers (OBJ/MTL, glTF) and of the whole-scene checks. Not part of
// the scene model's interface.
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "nodes/scene/scene.h"

namespace r2m::scene::loading {

// A place in an input file (1-based line and column; 0 when the format has none).
struct Place {
  std::string file;
  int line = 0;
  int column = 0;
};

struct Located {
  Place place;
  std::string message;
};

struct Context {
  std::filesystem::path file;
  std::filesystem::path folder;
  LoadOptions options;
  std::vector<std::filesystem::path> search_path;
  Scene* scene = nullptr;
  std::map<std::string, std::uint32_t> material_by_name;
  std::map<std::string, int> texture_by_path;
  // Problems in values (a negative emission, an albedo above 1, a material key that matches
  // nothing) do not stop the reading, so one run of the loader reports all of them.
  std::vector<Located> errors;
  // Objects left out for having no triangles, described with their files, for the messages.
  std::vector<std::string> empty_objects;
};

// Records an error to report when the scene is read (see Context::errors).
void defer_error(Context& ctx, Place place, std::string message);
// Throws the collected errors as one SceneError, located at the first, listing the others.
void throw_deferred_errors(const Context& ctx);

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
  std::map<std::string, Place> by_name_where;        // where each `materials:` key is, for its errors
  std::vector<MaterialRule> rules;                   // `material_rules:` first match wins
};

// The `materials:` keys that name no material of the file: an error at each, listing the
// names the file has.
void check_assignment_names(Context& ctx, const MeshAssignment& assignment, const std::vector<std::string>& names,
                            const std::string& file);

// A warning for LoadStatistics and the log.
void warn(Context& ctx, const std::string& message);

// Relative paths resolve against `folder`, then each R2M_ASSETS folder.
std::optional<std::filesystem::path> resolve(const Context& ctx, const std::filesystem::path& folder,
                                             const std::string& name);
std::string search_description(const Context& ctx, const std::filesystem::path& folder);

// An 8-bit sRGB image (1 to 4 channels, row 0 at the top) as a linear texture.
Texture texture_from_bytes(std::string name, int width, int height, int channels, const unsigned char* data);
// Loads (once per resolved path) an image file as a texture; `referrer` names the file whose
// reference it was and `line` its line there, for the error message.
int load_texture(Context& ctx, const std::filesystem::path& folder, const std::string& name,
                 const std::string& referrer, int line);

std::uint32_t add_material(Context& ctx, Material material);
std::uint32_t default_material(Context& ctx);

// ---------------------------------------------------------------------------------------------
// Wavefront OBJ with its MTL files (obj_loader.cpp, mtl_materials.cpp)

TriangleMesh load_obj(Context& ctx, const std::filesystem::path& path, const MeshAssignment& assignment);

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

// ---------------------------------------------------------------------------------------------
// Checks of the whole scene once it is read (scene_checks.cpp)

// A scene must have some light that reaches it: an error when it has none (or when its only
// emitters face away from all of it), a warning for each emitter that faces away.
void check_light_sources(Context& ctx);

}  // namespace r2m::scene::loading
