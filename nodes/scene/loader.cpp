// Scene YAML loader (format: nodes/scene/README.md). Meshes come from OBJ/MTL (tinyobjloader),
// glTF 2.0 (tinygltf) or procedural primitives; every input error becomes a SceneError naming
// the file and, where the format has lines, the line.
#include <algorithm>
#include <array>
#include <cstring>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <unordered_map>

#include <fmt/format.h>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtx/matrix_decompose.hpp>
#include <spdlog/spdlog.h>
// File-local stb_image, so no other library linking its own copy can clash with it.
#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#include <stb_image.h>
#pragma GCC diagnostic pop
#include <tiny_obj_loader.h>
#include <yaml-cpp/yaml.h>

#include "nodes/scene/loader_internal.h"
#include "nodes/scene/primitives.h"
#include "nodes/scene/scene.h"

namespace r2m::scene {

namespace fs = std::filesystem;

namespace loading {

void warn(Context& ctx, const std::string& message) {
  spdlog::warn("{}", message);
  ctx.scene->statistics.warnings.push_back(message);
}

}  // namespace loading

namespace {

using namespace loading;

// ---------------------------------------------------------------------------------------------
// YAML helpers: every error carries the mark of the offending node.

[[noreturn]] void fail_at(const Context& ctx, const YAML::Node& node, const std::string& message) {
  const YAML::Mark mark = node.Mark();
  throw SceneError(ctx.file.string(), mark.line >= 0 ? mark.line + 1 : 0, mark.column >= 0 ? mark.column + 1 : 0,
                   message);
}

void check_keys(const Context& ctx, const YAML::Node& node, std::initializer_list<const char*> allowed,
                const char* what) {
  if (!node.IsMap()) fail_at(ctx, node, fmt::format("{} must be a mapping", what));
  for (const auto& entry : node) {
    const std::string key = entry.first.as<std::string>();
    if (std::none_of(allowed.begin(), allowed.end(), [&](const char* a) { return key == a; })) {
      std::string list;
      for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      fail_at(ctx, entry.first, fmt::format("unknown key '{}' in {} (allowed: {})", key, what, list));
    }
  }
}

double read_number(const Context& ctx, const YAML::Node& node, const char* what) {
  try {
    const double value = node.as<double>();
    if (!std::isfinite(value)) fail_at(ctx, node, fmt::format("{} must be finite", what));
    return value;
  } catch (const YAML::Exception&) {
    fail_at(ctx, node, fmt::format("{} must be a number", what));
  }
}

float read_float(const Context& ctx, const YAML::Node& node, const char* what) {
  return static_cast<float>(read_number(ctx, node, what));
}

// A vec3 from [x, y, z], or from a scalar s as (s, s, s) where `scalar_ok`.
glm::vec3 read_vec3(const Context& ctx, const YAML::Node& node, const char* what, bool scalar_ok = false) {
  if (scalar_ok && node.IsScalar()) return glm::vec3(read_float(ctx, node, what));
  if (!node.IsSequence() || node.size() != 3) fail_at(ctx, node, fmt::format("{} must be [x, y, z]", what));
  return {read_float(ctx, node[0], what), read_float(ctx, node[1], what), read_float(ctx, node[2], what)};
}

glm::vec2 read_vec2(const Context& ctx, const YAML::Node& node, const char* what) {
  if (node.IsScalar()) return glm::vec2(read_float(ctx, node, what));
  if (!node.IsSequence() || node.size() != 2) fail_at(ctx, node, fmt::format("{} must be [u, v] or a number", what));
  return {read_float(ctx, node[0], what), read_float(ctx, node[1], what)};
}

std::string read_string(const Context& ctx, const YAML::Node& node, const char* what) {
  if (!node.IsScalar()) fail_at(ctx, node, fmt::format("{} must be a string", what));
  return node.as<std::string>();
}

bool read_bool(const Context& ctx, const YAML::Node& node, const char* what) {
  try {
    return node.as<bool>();
  } catch (const YAML::Exception&) {
    fail_at(ctx, node, fmt::format("{} must be true or false", what));
  }
}

TimeWrap read_wrap(const Context& ctx, const YAML::Node& node) {
  const std::string value = read_string(ctx, node, "wrap");
  if (value == "clamp") return TimeWrap::clamp;
  if (value == "loop") return TimeWrap::loop;
  if (value == "ping_pong") return TimeWrap::ping_pong;
  fail_at(ctx, node, fmt::format("unknown wrap '{}' (clamp, loop, ping_pong)", value));
}

glm::quat read_rotation(const Context& ctx, const YAML::Node& node) {
  check_keys(ctx, node, {"axis", "degrees", "euler_degrees", "quaternion"}, "rotate");
  if (node["quaternion"]) {
    const YAML::Node q = node["quaternion"];
    if (!q.IsSequence() || q.size() != 4) fail_at(ctx, q, "quaternion must be [w, x, y, z]");
    const glm::quat value(read_float(ctx, q[0], "quaternion"), read_float(ctx, q[1], "quaternion"),
                          read_float(ctx, q[2], "quaternion"), read_float(ctx, q[3], "quaternion"));
    if (glm::length(value) < 1e-6f) fail_at(ctx, q, "quaternion must not be zero");
    return glm::normalize(value);
  }
  if (node["euler_degrees"]) {
    // glm's Euler constructor: rotation about x, then y, then z (extrinsic).
    return glm::quat(glm::radians(read_vec3(ctx, node["euler_degrees"], "euler_degrees")));
  }
  if (node["axis"] && node["degrees"]) {
    const glm::vec3 axis = read_vec3(ctx, node["axis"], "axis");
    if (glm::length(axis) < 1e-6f) fail_at(ctx, node["axis"], "rotation axis must not be zero");
    return glm::angleAxis(glm::radians(read_float(ctx, node["degrees"], "degrees")), glm::normalize(axis));
  }
  fail_at(ctx, node, "rotate needs {axis, degrees}, euler_degrees or quaternion");
}

TransformTrack read_transform(const Context& ctx, const YAML::Node& node) {
  check_keys(ctx, node, {"translate", "rotate", "scale"}, "transform");
  TransformTrack track;
  if (node["translate"]) track.translation = read_vec3(ctx, node["translate"], "translate");
  if (node["rotate"]) track.rotation = read_rotation(ctx, node["rotate"]);
  if (node["scale"]) track.scale = read_vec3(ctx, node["scale"], "scale", true);
  return track;
}

TransformTrack read_animation(const Context& ctx, const YAML::Node& node) {
  check_keys(ctx, node, {"wrap", "keys"}, "animation");
  TransformTrack track;
  if (node["wrap"]) track.wrap = read_wrap(ctx, node["wrap"]);
  const YAML::Node keys = node["keys"];
  if (!keys || !keys.IsSequence() || keys.size() == 0) fail_at(ctx, node, "animation needs a non-empty 'keys' list");
  double previous = -std::numeric_limits<double>::infinity();
  for (const YAML::Node& key : keys) {
    check_keys(ctx, key, {"time", "translate", "rotate", "scale"}, "animation key");
    if (!key["time"]) fail_at(ctx, key, "animation key needs 'time'");
    const double time = read_number(ctx, key["time"], "time");
    if (time < previous) fail_at(ctx, key["time"], "animation keys must be sorted by time");
    previous = time;
    if (key["translate"]) track.translation_keys.push_back({time, read_vec3(ctx, key["translate"], "translate")});
    if (key["rotate"]) track.rotation_keys.push_back({time, read_rotation(ctx, key["rotate"])});
    if (key["scale"]) track.scale_keys.push_back({time, read_vec3(ctx, key["scale"], "scale", true)});
  }
  return track;
}

}  // namespace

namespace loading {

// ---------------------------------------------------------------------------------------------
// Files

// Relative paths resolve against the scene file's folder, then each R2M_ASSETS folder.
std::optional<fs::path> resolve(const Context& ctx, const fs::path& folder, const std::string& name) {
  const fs::path relative(name);
  if (relative.is_absolute()) return fs::exists(relative) ? std::optional<fs::path>(relative) : std::nullopt;
  if (fs::exists(folder / relative)) return fs::weakly_canonical(folder / relative);
  for (const fs::path& root : ctx.search_path)
    if (fs::exists(root / relative)) return fs::weakly_canonical(root / relative);
  return std::nullopt;
}

std::string search_description(const Context& ctx, const fs::path& folder) {
  std::string text = folder.string();
  for (const fs::path& root : ctx.search_path) text += ", " + root.string();
  if (ctx.search_path.empty()) text += " (R2M_ASSETS unset)";
  return text;
}

float srgb_to_linear(float c) { return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f); }

const std::array<float, 256>& srgb_table() {
  static const std::array<float, 256> table = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) t[i] = srgb_to_linear(static_cast<float>(i) / 255.0f);
    return t;
  }();
  return table;
}

Texture texture_from_bytes(std::string name, int width, int height, int channels, const unsigned char* data) {
  const auto& table = srgb_table();
  std::vector<glm::vec3> texels(static_cast<std::size_t>(width) * height);
  for (std::size_t i = 0; i < texels.size(); ++i) {
    const unsigned char* p = data + i * static_cast<std::size_t>(channels);
    texels[i] = channels >= 3 ? glm::vec3(table[p[0]], table[p[1]], table[p[2]]) : glm::vec3(table[p[0]]);
  }
  return Texture(std::move(name), width, height, std::move(texels));
}

// Loads (once per resolved path) an sRGB image as a texture. `referrer` names the file whose
// reference it was, for the error message.
int load_texture(Context& ctx, const fs::path& folder, const std::string& name, const std::string& referrer,
                 int line) {
  const auto path = resolve(ctx, folder, name);
  const std::string key = path ? path->string() : "missing:" + name;
  if (auto it = ctx.texture_by_path.find(key); it != ctx.texture_by_path.end()) return it->second;
  Scene& scene = *ctx.scene;
  int width = 0, height = 0, channels = 0;
  unsigned char* data = path ? stbi_load(path->c_str(), &width, &height, &channels, 0) : nullptr;
  if (!data) {
    const std::string reason =
        path ? fmt::format("cannot decode texture '{}' ({})", path->string(), stbi_failure_reason())
             : fmt::format("texture file '{}' not found (searched {})", name, search_description(ctx, folder));
    if (ctx.options.missing_textures == MissingTexturePolicy::error) throw SceneError(referrer, line, 0, reason);
    warn(ctx, fmt::format("{}: {}; using a magenta stand-in", referrer, reason));
    scene.textures.push_back(Texture::missing(name));
  } else {
    scene.textures.push_back(texture_from_bytes(key, width, height, channels, data));
    stbi_image_free(data);
  }
  const int index = static_cast<int>(scene.textures.size()) - 1;
  ctx.texture_by_path[key] = index;
  return index;
}

// ---------------------------------------------------------------------------------------------
// Materials

std::uint32_t add_material(Context& ctx, Material material) {
  const std::uint32_t index = static_cast<std::uint32_t>(ctx.scene->materials.size());
  ctx.material_by_name[material.name] = index;
  ctx.scene->materials.push_back(std::move(material));
  return index;
}

std::uint32_t default_material(Context& ctx) {
  if (auto it = ctx.material_by_name.find("default"); it != ctx.material_by_name.end()) return it->second;
  Material material;
  material.name = "default";
  return add_material(ctx, material);
}

}  // namespace loading

namespace {

std::uint32_t find_material(const Context& ctx, const YAML::Node& node) {
  const std::string name = read_string(ctx, node, "material");
  auto it = ctx.material_by_name.find(name);
  if (it == ctx.material_by_name.end()) fail_at(ctx, node, fmt::format("unknown material '{}'", name));
  return it->second;
}

void read_pattern_colors(const Context& ctx, const YAML::Node& node, Material& material) {
  if (!node.IsSequence() || node.size() != 2) fail_at(ctx, node, "colors must be [[r, g, b], [r, g, b]]");
  material.pattern_colors[0] = read_vec3(ctx, node[0], "colors", true);
  material.pattern_colors[1] = read_vec3(ctx, node[1], "colors", true);
}

Material read_material(Context& ctx, const std::string& name, const YAML::Node& node) {
  check_keys(ctx, node, {"albedo", "emission", "texture", "checker", "noise"}, "material");
  Material material;
  material.name = name;
  const int patterns = (node["texture"] ? 1 : 0) + (node["checker"] ? 1 : 0) + (node["noise"] ? 1 : 0);
  if (patterns > 1) fail_at(ctx, node, "a material takes at most one of texture, checker, noise");
  // A pattern carries the colour itself unless an albedo tints it.
  material.albedo = node["albedo"] ? read_vec3(ctx, node["albedo"], "albedo", true) : glm::vec3(patterns ? 1.0f : 0.8f);
  if (node["emission"]) material.emission = read_vec3(ctx, node["emission"], "emission", true);
  if (node["texture"]) {
    material.pattern = AlbedoPattern::image;
    const YAML::Node texture = node["texture"];
    material.texture = load_texture(ctx, ctx.folder, read_string(ctx, texture, "texture"), ctx.file.string(),
                                    texture.Mark().line + 1);
  }
  if (node["checker"]) {
    const YAML::Node checker = node["checker"];
    check_keys(ctx, checker, {"scale", "colors"}, "checker");
    material.pattern = AlbedoPattern::checker;
    if (checker["scale"]) material.pattern_scale = read_vec2(ctx, checker["scale"], "scale");
    if (checker["colors"]) read_pattern_colors(ctx, checker["colors"], material);
  }
  if (node["noise"]) {
    const YAML::Node noise = node["noise"];
    check_keys(ctx, noise, {"scale", "colors", "octaves", "seed"}, "noise");
    material.pattern = AlbedoPattern::noise;
    if (noise["scale"]) material.pattern_scale = read_vec2(ctx, noise["scale"], "scale");
    if (noise["colors"]) read_pattern_colors(ctx, noise["colors"], material);
    // Clamped as doubles: a float-to-integer conversion out of range is undefined (the scene
    // fuzzer found a seed of -17).
    if (noise["octaves"])
      material.noise_octaves = static_cast<int>(std::clamp(read_number(ctx, noise["octaves"], "octaves"), 1.0, 12.0));
    if (noise["seed"]) {
      const double seed = read_number(ctx, noise["seed"], "seed");
      if (!(seed >= 0.0 && seed <= 4294967295.0))
        fail_at(ctx, noise["seed"], "noise seed must be an integer from 0 to 4294967295");
      material.noise_seed = static_cast<std::uint32_t>(seed);
    }
  }
  return material;
}

// ---------------------------------------------------------------------------------------------
// Meshes

// Drops degenerate triangles (zero area or non-finite), repairs shading normals the source left
// zero or non-finite, and counts what it dropped.
void clean_mesh(TriangleMesh& mesh, LoadStatistics& statistics, const std::string& source, bool is_file) {
  std::size_t kept = 0;
  const std::size_t read = mesh.triangles.size();
  for (std::size_t t = 0; t < read; ++t) {
    const glm::uvec3 tri = mesh.triangles[t];
    const glm::vec3 cross =
        glm::cross(mesh.positions[tri.y] - mesh.positions[tri.x], mesh.positions[tri.z] - mesh.positions[tri.x]);
    const float length = glm::length(cross);
    if (!(length > 0.0f) || !std::isfinite(length)) continue;
    mesh.triangles[kept] = tri;
    mesh.triangle_materials[kept] = mesh.triangle_materials[t];
    ++kept;
  }
  mesh.triangles.resize(kept);
  mesh.triangle_materials.resize(kept);
  const std::size_t dropped = read - kept;
  statistics.triangles_read += read;
  statistics.degenerate_dropped += dropped;
  statistics.triangles_loaded += kept;
  if (dropped > 0) spdlog::info("{}: dropped {} degenerate triangles of {}", source, dropped, read);
  if (is_file) {
    auto it = std::find_if(statistics.mesh_files.begin(), statistics.mesh_files.end(),
                           [&](const MeshFileStatistics& f) { return f.file == source; });
    if (it == statistics.mesh_files.end()) it = statistics.mesh_files.insert(it, MeshFileStatistics{source, 0, 0});
    it->triangles_read += read;
    it->degenerate_dropped += dropped;
  }

  std::vector<glm::vec3> accumulated;
  for (std::size_t v = 0; v < mesh.normals.size(); ++v) {
    const glm::vec3 n = mesh.normals[v];
    const float length = glm::length(n);
    if (length > 1e-12f && std::isfinite(length)) {
      mesh.normals[v] = n / length;
      continue;
    }
    // Rare: average the geometric normals of the triangles around this vertex.
    if (accumulated.empty()) {
      accumulated.assign(mesh.positions.size(), glm::vec3(0.0f));
      for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
        const glm::vec3 g = mesh.geometric_normal(t);
        const glm::uvec3 tri = mesh.triangles[t];
        accumulated[tri.x] += g;
        accumulated[tri.y] += g;
        accumulated[tri.z] += g;
      }
    }
    const float a = glm::length(accumulated[v]);
    mesh.normals[v] = a > 0.0f ? accumulated[v] / a : glm::vec3(0.0f, 1.0f, 0.0f);
  }
}

void apply_transform(TriangleMesh& mesh, const glm::mat4& m) {
  const glm::mat3 normal_matrix = glm::transpose(glm::inverse(glm::mat3(m)));
  for (auto& p : mesh.positions) p = glm::vec3(m * glm::vec4(p, 1.0f));
  for (auto& n : mesh.normals) n = glm::normalize(normal_matrix * n);
  // A mirroring transform flips the winding; swap two corners so geometric normals still
  // face the way the shading normals do.
  if (glm::determinant(glm::mat3(m)) < 0.0f)
    for (auto& t : mesh.triangles) std::swap(t.y, t.z);
}

// Line numbers of the 'v' and 'f' records of an OBJ, and the first non-finite vertex: tinyobjloader
// reports neither lines nor NaN (it reads "nan" as 0), so this pass supplies both.
struct ObjLines {
  std::vector<std::uint32_t> vertex_lines;
  std::vector<std::uint32_t> face_lines;
};

ObjLines scan_obj(const fs::path& path) {
  ObjLines lines;
  std::ifstream in(path, std::ios::binary);
  std::string line;
  std::uint32_t number = 0;
  while (std::getline(in, line)) {
    ++number;
    std::size_t i = line.find_first_not_of(" \t");
    if (i == std::string::npos || i + 1 >= line.size()) continue;
    if (line[i] == 'v' && (line[i + 1] == ' ' || line[i + 1] == '\t')) {
      lines.vertex_lines.push_back(number);
      const char* p = line.c_str() + i + 1;
      for (int component = 0; component < 3; ++component) {
        char* end = nullptr;
        const float value = std::strtof(p, &end);
        if (end == p) break;
        if (!std::isfinite(value))
          throw SceneError(path.string(), static_cast<int>(number), 0,
                           fmt::format("vertex {} has a non-finite coordinate", lines.vertex_lines.size()));
        p = end;
      }
    } else if (line[i] == 'f' && (line[i + 1] == ' ' || line[i + 1] == '\t')) {
      lines.face_lines.push_back(number);
    }
  }
  return lines;
}

// A welded vertex: position, texture coordinate and normal indices of an OBJ corner.
struct WeldKey {
  std::uint32_t vertex;
  std::int32_t texcoord;
  std::uint64_t normal;
  bool operator==(const WeldKey&) const = default;
};

struct WeldKeyHash {
  std::size_t operator()(const WeldKey& k) const {
    std::uint64_t h = k.vertex * 0x9E3779B97F4A7C15ull;
    h ^= (static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.texcoord)) + 0x632BE59BD9B4E019ull) * 0xC2B2AE3D27D4EB4Full;
    h ^= (k.normal + 0x165667B19E3779F9ull) * 0xD6E8FEB86659FD93ull;
    return static_cast<std::size_t>(h ^ (h >> 29));
  }
};

TriangleMesh load_obj(Context& ctx, const fs::path& path, const MeshAssignment& assignment) {
  const std::string file = path.string();
  const ObjLines lines = scan_obj(path);
  tinyobj::ObjReaderConfig config;
  config.triangulate = false;
  config.vertex_color = false;
  config.mtl_search_path = path.parent_path().string();
  tinyobj::ObjReader reader;
  if (!reader.ParseFromFile(file, config)) throw SceneError(file, 0, 0, "cannot parse OBJ: " + reader.Error());
  if (!reader.Warning().empty()) {
    std::istringstream warnings(reader.Warning());
    for (std::string w; std::getline(warnings, w);) {
      if (w.empty()) continue;
      spdlog::warn("{}: {}", file, w);
      ctx.scene->statistics.warnings.push_back(file + ": " + w);
    }
  }
  const tinyobj::attrib_t& attrib = reader.GetAttrib();
  const auto& shapes = reader.GetShapes();
  const auto& file_materials = reader.GetMaterials();

  // File material -> scene material: the override table first, else converted from the MTL.
  const fs::path mtl_folder = path.parent_path();
  std::vector<std::uint32_t> material_map(file_materials.size());
  for (std::size_t m = 0; m < file_materials.size(); ++m) {
    const tinyobj::material_t& source = file_materials[m];
    if (auto it = assignment.by_name.find(source.name); it != assignment.by_name.end()) {
      material_map[m] = it->second;
      continue;
    }
    if (assignment.all) {
      material_map[m] = *assignment.all;
      continue;
    }
    Material material;
    material.name = path.stem().string() + "/" + source.name;
    material.albedo = glm::vec3(source.diffuse[0], source.diffuse[1], source.diffuse[2]);
    material.emission = glm::vec3(source.emission[0], source.emission[1], source.emission[2]);
    if (!source.diffuse_texname.empty()) {
      material.pattern = AlbedoPattern::image;
      std::string texture_name = source.diffuse_texname;
      std::replace(texture_name.begin(), texture_name.end(), '\\', '/');
      material.texture = load_texture(ctx, mtl_folder, texture_name, (mtl_folder / "(mtllib)").string(), 0);
    }
    material_map[m] = add_material(ctx, material);
  }

  TriangleMesh mesh;
  const std::size_t vertex_count = attrib.vertices.size() / 3;
  const std::size_t normal_count = attrib.normals.size() / 3;
  const std::size_t uv_count = attrib.texcoords.size() / 2;
  // Welds (position, normal, uv) triples; faces without normals get flat ones, keyed by face.
  std::unordered_map<WeldKey, std::uint32_t, WeldKeyHash> welded;
  welded.reserve(vertex_count * 2);
  std::size_t face_number = 0;
  std::vector<std::uint32_t> corners;
  for (const tinyobj::shape_t& shape : shapes) {
    std::size_t offset = 0;
    for (std::size_t f = 0; f < shape.mesh.num_face_vertices.size(); ++f, ++face_number) {
      const int face_line = face_number < lines.face_lines.size() ? static_cast<int>(lines.face_lines[face_number]) : 0;
      const std::size_t count = shape.mesh.num_face_vertices[f];
      bool has_normals = true;
      for (std::size_t k = 0; k < count; ++k) {
        const tinyobj::index_t idx = shape.mesh.indices[offset + k];
        if (idx.vertex_index < 0 || static_cast<std::size_t>(idx.vertex_index) >= vertex_count)
          throw SceneError(file, face_line, 0,
                           fmt::format("face vertex index {} out of range (the file has {} vertices)",
                                       idx.vertex_index + 1, vertex_count));
        if (idx.normal_index >= 0 && static_cast<std::size_t>(idx.normal_index) >= normal_count)
          throw SceneError(file, face_line, 0,
                           fmt::format("face normal index {} out of range (the file has {} normals)",
                                       idx.normal_index + 1, normal_count));
        if (idx.texcoord_index >= 0 && static_cast<std::size_t>(idx.texcoord_index) >= uv_count)
          throw SceneError(file, face_line, 0,
                           fmt::format("face texture coordinate index {} out of range (the file has {})",
                                       idx.texcoord_index + 1, uv_count));
        if (idx.normal_index < 0) has_normals = false;
      }
      corners.clear();
      glm::vec3 flat_normal(0.0f);
      if (!has_normals && count >= 3) {
        auto position = [&](std::size_t k) {
          const int v = shape.mesh.indices[offset + k].vertex_index;
          return glm::vec3(attrib.vertices[3 * v], attrib.vertices[3 * v + 1], attrib.vertices[3 * v + 2]);
        };
        // Newell's method: a polygon normal robust to a degenerate first corner.
        for (std::size_t k = 0; k < count; ++k) {
          const glm::vec3 a = position(k), b = position((k + 1) % count);
          flat_normal += glm::vec3((a.y - b.y) * (a.z + b.z), (a.z - b.z) * (a.x + b.x), (a.x - b.x) * (a.y + b.y));
        }
      }
      for (std::size_t k = 0; k < count; ++k) {
        const tinyobj::index_t idx = shape.mesh.indices[offset + k];
        // Flat-normal corners are keyed by their face so they never weld across faces.
        const WeldKey key{static_cast<std::uint32_t>(idx.vertex_index), static_cast<std::int32_t>(idx.texcoord_index),
                          has_normals ? static_cast<std::uint64_t>(idx.normal_index)
                                      : (std::uint64_t{1} << 40) + face_number};
        auto [it, inserted] = welded.try_emplace(key, static_cast<std::uint32_t>(mesh.positions.size()));
        if (inserted) {
          const int v = idx.vertex_index;
          mesh.positions.emplace_back(attrib.vertices[3 * v], attrib.vertices[3 * v + 1], attrib.vertices[3 * v + 2]);
          if (has_normals) {
            const int n = idx.normal_index;
            mesh.normals.emplace_back(attrib.normals[3 * n], attrib.normals[3 * n + 1], attrib.normals[3 * n + 2]);
          } else {
            mesh.normals.push_back(flat_normal);
          }
          if (idx.texcoord_index >= 0) {
            const int t = idx.texcoord_index;
            mesh.uvs.emplace_back(attrib.texcoords[2 * t], attrib.texcoords[2 * t + 1]);
          } else {
            mesh.uvs.emplace_back(0.0f);
          }
        }
        corners.push_back(it->second);
      }
      const int file_material = f < shape.mesh.material_ids.size() ? shape.mesh.material_ids[f] : -1;
      std::uint32_t material;
      if (assignment.all) {
        material = *assignment.all;
      } else if (file_material >= 0 && static_cast<std::size_t>(file_material) < material_map.size()) {
        material = material_map[static_cast<std::size_t>(file_material)];
      } else {
        material = default_material(ctx);
      }
      // Polygons become fans; the models used here are triangles or convex quads.
      for (std::size_t k = 1; k + 1 < count; ++k) {
        mesh.triangles.emplace_back(corners[0], corners[k], corners[k + 1]);
        std::uint32_t chosen = material;
        if (!assignment.rules.empty()) {
          const glm::vec3 p0 = mesh.positions[corners[0]], p1 = mesh.positions[corners[k]],
                          p2 = mesh.positions[corners[k + 1]];
          const glm::vec3 centroid = (p0 + p1 + p2) / 3.0f;
          glm::vec3 normal = glm::cross(p1 - p0, p2 - p0);
          const float length = glm::length(normal);
          normal = length > 0.0f ? normal / length : glm::vec3(0.0f);
          for (const MaterialRule& rule : assignment.rules) {
            if (rule.matches(centroid, normal, shape.name)) {
              chosen = rule.material;
              break;
            }
          }
        }
        mesh.triangle_materials.push_back(chosen);
      }
      offset += count;
    }
  }
  return mesh;
}

// ---------------------------------------------------------------------------------------------
// Objects

MeshAssignment read_assignment(const Context& ctx, const YAML::Node& node) {
  MeshAssignment assignment;
  if (node["material"]) assignment.all = find_material(ctx, node["material"]);
  if (const YAML::Node table = node["materials"]) {
    if (!table.IsMap()) fail_at(ctx, table, "materials must map file material names to scene materials");
    for (const auto& entry : table) assignment.by_name[entry.first.as<std::string>()] = find_material(ctx, entry.second);
  }
  if (const YAML::Node rules = node["material_rules"]) {
    if (!rules.IsSequence()) fail_at(ctx, rules, "material_rules must be a list");
    for (const YAML::Node& rule_node : rules) {
      check_keys(ctx, rule_node, {"material", "box", "normal", "min_cos", "group"}, "material rule");
      if (!rule_node["material"]) fail_at(ctx, rule_node, "a material rule needs 'material'");
      MaterialRule rule;
      rule.material = find_material(ctx, rule_node["material"]);
      if (const YAML::Node box = rule_node["box"]) {
        check_keys(ctx, box, {"min", "max"}, "box");
        if (!box["min"] || !box["max"]) fail_at(ctx, box, "box needs min and max");
        Bounds b;
        b.min = read_vec3(ctx, box["min"], "min");
        b.max = read_vec3(ctx, box["max"], "max");
        rule.box = b;
      }
      if (rule_node["normal"]) {
        const glm::vec3 n = read_vec3(ctx, rule_node["normal"], "normal");
        if (glm::length(n) < 1e-6f) fail_at(ctx, rule_node["normal"], "normal must not be zero");
        rule.normal = glm::normalize(n);
      }
      if (rule_node["min_cos"]) rule.min_cos = read_float(ctx, rule_node["min_cos"], "min_cos");
      if (rule_node["group"]) rule.group = read_string(ctx, rule_node["group"], "group");
      assignment.rules.push_back(rule);
    }
  }
  return assignment;
}

void add_objects(Context& ctx, const YAML::Node& node) {
  check_keys(ctx, node,
             {"name", "mesh", "box", "quad", "sphere", "material", "materials", "material_rules", "transform",
              "dynamic", "animation", "use_camera", "wrap"},
             "object");
  Scene& scene = *ctx.scene;
  const int shapes = (node["mesh"] ? 1 : 0) + (node["box"] ? 1 : 0) + (node["quad"] ? 1 : 0) + (node["sphere"] ? 1 : 0);
  if (shapes != 1) fail_at(ctx, node, "an object needs exactly one of mesh, box, quad, sphere");
  const std::string name = node["name"] ? read_string(ctx, node["name"], "name") : fmt::format("object{}", scene.objects.size());
  const MeshAssignment assignment = read_assignment(ctx, node);
  Motion placement;
  if (node["transform"]) placement.tracks.push_back(read_transform(ctx, node["transform"]));
  std::optional<TransformTrack> animation;
  if (node["animation"]) animation = read_animation(ctx, node["animation"]);
  const bool dynamic = node["dynamic"] ? read_bool(ctx, node["dynamic"], "dynamic") : animation.has_value();

  std::vector<Object> created;
  std::string source = ctx.file.string();
  if (node["mesh"]) {
    const YAML::Node mesh_node = node["mesh"];
    const std::string mesh_name = read_string(ctx, mesh_node, "mesh");
    const auto path = resolve(ctx, ctx.folder, mesh_name);
    const std::string extension = path ? path->extension().string() : std::string();
    if (node["wrap"] && path && extension != ".gltf" && extension != ".glb")
      fail_at(ctx, node["wrap"], "wrap applies to a glTF file's own animations (an object's animation has its own wrap)");
    if (!path)
      fail_at(ctx, mesh_node,
              fmt::format("mesh file '{}' not found (searched {})", mesh_name, search_description(ctx, ctx.folder)));
    source = path->string();
    if (extension == ".obj" || extension == ".OBJ") {
      Object object;
      object.name = name;
      object.mesh = load_obj(ctx, *path, assignment);
      created.push_back(std::move(object));
    } else if (extension == ".gltf" || extension == ".glb") {
      GltfOptions gltf_options;
      gltf_options.use_camera = node["use_camera"] && read_bool(ctx, node["use_camera"], "use_camera");
      if (node["wrap"]) gltf_options.wrap = read_wrap(ctx, node["wrap"]);
      GltfResult gltf = load_gltf(ctx, *path, assignment, gltf_options);
      if (gltf_options.use_camera) {
        if (!gltf.camera) fail_at(ctx, node["use_camera"], fmt::format("'{}' has no perspective camera", mesh_name));
        scene.camera = *gltf.camera;
      }
      for (Object& object : gltf.objects) {
        object.name = name + "/" + object.name;
        created.push_back(std::move(object));
      }
      // The file's lights sit in its node tree, so the object's placement and animation move
      // them as they move its meshes.
      for (Light& light : gltf.lights) {
        light.name = name + "/" + light.name;
        std::vector<TransformTrack> tracks = placement.tracks;
        tracks.insert(tracks.end(), light.motion.tracks.begin(), light.motion.tracks.end());
        if (animation) tracks.push_back(*animation);
        light.motion.tracks = std::move(tracks);
        scene.lights.push_back(std::move(light));
      }
    } else {
      fail_at(ctx, mesh_node, fmt::format("unsupported mesh format '{}' (obj, gltf, glb)", extension));
    }
  } else {
    if (node["wrap"]) fail_at(ctx, node["wrap"], "wrap applies to a glTF file's own animations (an object's animation has its own wrap)");
    Object object;
    object.name = name;
    if (!assignment.all) fail_at(ctx, node, "a primitive needs a 'material'");
    if (node["box"]) {
      const YAML::Node box = node["box"];
      check_keys(ctx, box, {"size", "min", "max"}, "box");
      Bounds b;
      if (box["size"]) {
        const glm::vec3 size = read_vec3(ctx, box["size"], "size", true);
        b.min = -0.5f * size;
        b.max = 0.5f * size;
      } else if (box["min"] && box["max"]) {
        b.min = read_vec3(ctx, box["min"], "min");
        b.max = read_vec3(ctx, box["max"], "max");
      } else {
        fail_at(ctx, box, "box needs size or min and max");
      }
      object.mesh = make_box(b.min, b.max, *assignment.all);
    } else if (node["quad"]) {
      const YAML::Node quad = node["quad"];
      check_keys(ctx, quad, {"corners", "uv_scale"}, "quad");
      const YAML::Node corners = quad["corners"];
      if (!corners || !corners.IsSequence() || corners.size() != 4)
        fail_at(ctx, quad, "quad needs 'corners': four [x, y, z] points, counter-clockwise seen from the front");
      std::array<glm::vec3, 4> points;
      for (std::size_t i = 0; i < 4; ++i) points[i] = read_vec3(ctx, corners[i], "corner");
      const glm::vec2 uv_scale = quad["uv_scale"] ? read_vec2(ctx, quad["uv_scale"], "uv_scale") : glm::vec2(1.0f);
      object.mesh = make_quad(points, uv_scale, *assignment.all);
    } else {
      const YAML::Node sphere = node["sphere"];
      check_keys(ctx, sphere, {"radius", "centre", "segments", "rings"}, "sphere");
      const float radius = sphere["radius"] ? read_float(ctx, sphere["radius"], "radius") : 1.0f;
      if (!(radius > 0.0f)) fail_at(ctx, sphere["radius"], "radius must be positive");
      const glm::vec3 centre = sphere["centre"] ? read_vec3(ctx, sphere["centre"], "centre") : glm::vec3(0.0f);
      const int segments = sphere["segments"] ? static_cast<int>(read_number(ctx, sphere["segments"], "segments")) : 48;
      const int rings = sphere["rings"] ? static_cast<int>(read_number(ctx, sphere["rings"], "rings")) : 24;
      if (segments < 3 || rings < 2) fail_at(ctx, sphere, "a sphere needs segments >= 3 and rings >= 2");
      object.mesh = make_sphere(centre, radius, segments, rings, *assignment.all);
    }
    created.push_back(std::move(object));
  }

  for (Object& object : created) {
    clean_mesh(object.mesh, scene.statistics, source, node["mesh"].IsDefined());
    // The placement is the parent of the object's own (glTF) tracks and its animation.
    std::vector<TransformTrack> tracks = placement.tracks;
    tracks.insert(tracks.end(), object.motion.tracks.begin(), object.motion.tracks.end());
    if (animation) tracks.push_back(*animation);
    object.motion.tracks = std::move(tracks);
    object.dynamic = dynamic || object.motion.animated() || object.deforms();
    if (!object.dynamic) {
      apply_transform(object.mesh, object.motion.at(0.0));
      object.motion.tracks.clear();
    }
    scene.objects.push_back(std::move(object));
  }
}

// ---------------------------------------------------------------------------------------------
// Lights and camera

void add_light(Context& ctx, const YAML::Node& node) {
  check_keys(ctx, node,
             {"name", "type", "position", "direction", "target", "intensity", "inner_degrees", "outer_degrees",
              "animation"},
             "light");
  if (!node["type"]) fail_at(ctx, node, "a light needs 'type' (point, spot, directional)");
  Light light;
  light.name = node["name"] ? read_string(ctx, node["name"], "name") : fmt::format("light{}", ctx.scene->lights.size());
  const std::string type = read_string(ctx, node["type"], "type");
  if (type == "point") light.type = LightType::point;
  else if (type == "spot") light.type = LightType::spot;
  else if (type == "directional") light.type = LightType::directional;
  else fail_at(ctx, node["type"], fmt::format("unknown light type '{}' (point, spot, directional)", type));
  if (light.type != LightType::directional) {
    if (!node["position"]) fail_at(ctx, node, "this light needs 'position'");
    light.position = read_vec3(ctx, node["position"], "position");
  }
  if (light.type != LightType::point) {
    glm::vec3 direction;
    if (node["direction"]) direction = read_vec3(ctx, node["direction"], "direction");
    else if (node["target"]) direction = read_vec3(ctx, node["target"], "target") - light.position;
    else fail_at(ctx, node, "this light needs 'direction' or 'target'");
    if (glm::length(direction) < 1e-9f) fail_at(ctx, node, "light direction must not be zero");
    light.direction = glm::normalize(direction);
  }
  if (!node["intensity"]) fail_at(ctx, node, "a light needs 'intensity'");
  light.intensity = read_vec3(ctx, node["intensity"], "intensity", true);
  if (light.type == LightType::spot) {
    const float outer = node["outer_degrees"] ? read_float(ctx, node["outer_degrees"], "outer_degrees") : 30.0f;
    const float inner = node["inner_degrees"] ? read_float(ctx, node["inner_degrees"], "inner_degrees") : 0.8f * outer;
    if (!(inner >= 0.0f && inner <= outer && outer < 180.0f))
      fail_at(ctx, node, "spot cones need 0 <= inner_degrees <= outer_degrees < 180");
    light.inner_cone = glm::radians(inner);
    light.outer_cone = glm::radians(outer);
  }
  if (node["animation"]) light.motion.tracks.push_back(read_animation(ctx, node["animation"]));
  ctx.scene->lights.push_back(light);
}

CameraPath read_camera(const Context& ctx, const YAML::Node& node) {
  check_keys(ctx, node, {"interpolation", "wrap", "keys"}, "camera");
  CameraPath path;
  if (node["interpolation"]) {
    const std::string value = read_string(ctx, node["interpolation"], "interpolation");
    if (value == "linear") path.interpolation = Interpolation::linear;
    else if (value == "catmull_rom") path.interpolation = Interpolation::catmull_rom;
    else fail_at(ctx, node["interpolation"], fmt::format("unknown interpolation '{}' (linear, catmull_rom)", value));
  }
  if (node["wrap"]) path.wrap = read_wrap(ctx, node["wrap"]);
  const YAML::Node keys = node["keys"];
  if (!keys || !keys.IsSequence() || keys.size() == 0) fail_at(ctx, node, "camera path has no keyframes");
  double previous = -std::numeric_limits<double>::infinity();
  for (const YAML::Node& key_node : keys) {
    check_keys(ctx, key_node, {"time", "position", "target", "up", "fov"}, "camera key");
    if (!key_node["position"] || !key_node["target"]) fail_at(ctx, key_node, "camera key needs position and target");
    CameraKey key;
    key.time = key_node["time"] ? read_number(ctx, key_node["time"], "time") : 0.0;
    if (key.time < previous) fail_at(ctx, key_node, "camera keys must be sorted by time");
    previous = key.time;
    key.position = read_vec3(ctx, key_node["position"], "position");
    key.target = read_vec3(ctx, key_node["target"], "target");
    if (key_node["up"]) key.up = read_vec3(ctx, key_node["up"], "up");
    if (key_node["fov"]) key.fov_degrees = read_float(ctx, key_node["fov"], "fov");
    if (!(key.fov_degrees > 0.0f && key.fov_degrees < 180.0f)) fail_at(ctx, key_node, "fov must be in (0, 180) degrees");
    if (glm::length(key.target - key.position) < 1e-9f) fail_at(ctx, key_node, "camera target equals its position");
    path.keys.push_back(key);
  }
  return path;
}

std::shared_ptr<const Scene> load(const YAML::Node& root, Context& ctx) {
  auto scene = std::make_shared<Scene>();
  ctx.scene = scene.get();
  scene->source_file = ctx.file;
  check_keys(ctx, root, {"scene", "time", "materials", "objects", "lights", "camera"}, "scene");
  scene->name = root["scene"] ? read_string(ctx, root["scene"], "scene") : ctx.file.stem().string();
  if (const YAML::Node time = root["time"]) {
    check_keys(ctx, time, {"start", "end"}, "time");
    if (time["start"]) scene->start_time = read_number(ctx, time["start"], "start");
    if (time["end"]) scene->end_time = read_number(ctx, time["end"], "end");
    if (scene->end_time < scene->start_time) fail_at(ctx, time, "time end precedes start");
  }
  if (const YAML::Node materials = root["materials"]) {
    if (!materials.IsMap()) fail_at(ctx, materials, "materials must be a mapping of name to material");
    for (const auto& entry : materials) {
      const std::string name = entry.first.as<std::string>();
      if (ctx.material_by_name.count(name)) fail_at(ctx, entry.first, fmt::format("material '{}' defined twice", name));
      add_material(ctx, read_material(ctx, name, entry.second));
    }
  }
  const YAML::Node objects = root["objects"];
  if (!objects || !objects.IsSequence() || objects.size() == 0) fail_at(ctx, root, "scene needs a non-empty 'objects' list");
  for (const YAML::Node& object : objects) add_objects(ctx, object);
  if (const YAML::Node lights = root["lights"]) {
    if (!lights.IsSequence()) fail_at(ctx, lights, "lights must be a list");
    for (const YAML::Node& light : lights) add_light(ctx, light);
  }
  if (root["camera"]) scene->camera = read_camera(ctx, root["camera"]);
  if (scene->camera.keys.empty()) fail_at(ctx, root, "camera path has no keyframes (add 'camera: {keys: [...]}')");
  scene->index_emitters();
  for (const Object& object : scene->objects)
    if (object.emissive && object.deforms())
      warn(ctx, fmt::format("{}: object '{}' deforms and emits; its area light stays in its rest pose (the lights "
                            "follow rigid transforms only)",
                            ctx.file.string(), object.name));
  if (scene->triangle_count() == 0) fail_at(ctx, root, "the scene has no (non-degenerate) triangles");
  spdlog::info("{}: {} objects, {} triangles ({} read, {} degenerate dropped), {} materials, {} textures, {} emissive triangles",
               ctx.file.string(), scene->objects.size(), scene->triangle_count(), scene->statistics.triangles_read,
               scene->statistics.degenerate_dropped, scene->materials.size(), scene->textures.size(),
               scene->emissive_triangles.size());
  return scene;
}

std::shared_ptr<const Scene> load_text(const std::string& text, const fs::path& file, const LoadOptions& options) {
  Context ctx;
  ctx.file = file;
  ctx.folder = file.parent_path().empty() ? fs::current_path() : file.parent_path();
  ctx.options = options;
  ctx.search_path = options.asset_path.empty() ? asset_search_path() : options.asset_path;
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw SceneError(file.string(), e.mark.line >= 0 ? e.mark.line + 1 : 0, e.mark.column >= 0 ? e.mark.column + 1 : 0,
                     e.msg);
  }
  try {
    return load(root, ctx);
  } catch (const YAML::Exception& e) {
    throw SceneError(file.string(), e.mark.line >= 0 ? e.mark.line + 1 : 0, e.mark.column >= 0 ? e.mark.column + 1 : 0,
                     e.msg);
  }
}

}  // namespace

std::vector<fs::path> asset_search_path() {
  std::vector<fs::path> folders;
  const char* value = std::getenv("R2M_ASSETS");
  if (!value) return folders;
  std::string text(value);
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t end = std::min(text.find(':', start), text.size());
    if (end > start) folders.emplace_back(text.substr(start, end - start));
    start = end + 1;
  }
  return folders;
}

std::shared_ptr<const Scene> load_scene(const fs::path& scene_file, const LoadOptions& options) {
  std::ifstream in(scene_file);
  if (!in) throw SceneError(scene_file.string(), 0, 0, "cannot open scene file");
  std::stringstream text;
  text << in.rdbuf();
  return load_text(text.str(), scene_file, options);
}

std::shared_ptr<const Scene> load_scene_from_string(const std::string& yaml_text, const fs::path& pretend_file,
                                                    const LoadOptions& options) {
  return load_text(yaml_text, pretend_file, options);
}

}  // namespace r2m::scene
