// Scene YAML loader (format: nodes/scene/README.md): the scene's structure (objects, lights,
// camera) and the reading of one file end to end. Meshes come from OBJ/MTL (obj_loader.cpp),
// glTF 2.0 (gltf_loader.cpp) or procedural primitives; materials from material_reader.cpp.
// Structural errors stop the reading at once; bad values are collected (Context::errors) and
// reported together, each with its file and line, once the whole scene is read.
#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <glm/gtc/matrix_transform.hpp>
#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>

#include "nodes/scene/loader_internal.h"
#include "nodes/scene/material_checks.h"
#include "nodes/scene/material_reader.h"
#include "nodes/scene/primitives.h"
#include "nodes/scene/scene.h"
#include "nodes/scene/yaml_fields.h"

namespace r2m::scene {

namespace fs = std::filesystem;

namespace loading {

void warn(Context& ctx, const std::string& message) {
  spdlog::warn("{}", message);
  ctx.scene->statistics.warnings.push_back(message);
}

void defer_error(Context& ctx, Place place, std::string message) {
  ctx.errors.push_back({std::move(place), std::move(message)});
}

void throw_deferred_errors(const Context& ctx) {
  if (ctx.errors.empty()) return;
  const Located& first = ctx.errors.front();
  std::string message = first.message;
  if (ctx.errors.size() > 1) {
    message += fmt::format("\n  and {} more problem{}:", ctx.errors.size() - 1, ctx.errors.size() == 2 ? "" : "s");
    for (std::size_t i = 1; i < ctx.errors.size(); ++i) {
      const Located& e = ctx.errors[i];
      message += std::string("\n  ") + SceneError(e.place.file, e.place.line, e.place.column, e.message).what();
    }
  }
  throw SceneError(first.place.file, first.place.line, first.place.column, message);
}

}  // namespace loading

namespace {

using namespace loading;

std::uint32_t find_material(const Context& ctx, const YAML::Node& node) {
  const std::string name = read_string(ctx, node, "material");
  auto it = ctx.material_by_name.find(name);
  if (it == ctx.material_by_name.end()) fail_at(ctx, node, fmt::format("unknown material '{}'", name));
  return it->second;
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

// ---------------------------------------------------------------------------------------------
// Objects

MeshAssignment read_assignment(const Context& ctx, const YAML::Node& node) {
  MeshAssignment assignment;
  if (node["material"]) assignment.all = find_material(ctx, node["material"]);
  if (const YAML::Node table = node["materials"]) {
    if (!table.IsMap()) fail_at(ctx, table, "materials must map file material names to scene materials");
    for (const auto& entry : table) {
      const std::string name = entry.first.as<std::string>();
      assignment.by_name[name] = find_material(ctx, entry.second);
      assignment.by_name_where[name] = place_of(ctx, entry.first);
    }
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
    const std::size_t read = object.mesh.triangles.size();
    clean_mesh(object.mesh, scene.statistics, source, node["mesh"].IsDefined());
    // Nothing to trace or light: left out, and named (the file may hold only points or lines).
    if (object.mesh.triangles.empty()) {
      ctx.empty_objects.push_back(
          read == 0 ? fmt::format("object '{}' ({}) has no faces", object.name, source)
                    : fmt::format("object '{}' ({}) has only degenerate triangles ({})", object.name, source, read));
      continue;
    }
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
  if (const std::string problem = radiance_problem("intensity", light.intensity); !problem.empty())
    defer_error_at(ctx, node["intensity"], fmt::format("light '{}': {}", light.name, problem));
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
      add_material(ctx, read_material(ctx, name, entry.first, entry.second));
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
  if (scene->triangle_count() == 0) {
    std::string which;
    for (const std::string& e : ctx.empty_objects) which += (which.empty() ? ": " : "; ") + e;
    fail_at(ctx, root, "the scene has no (non-degenerate) triangles" + which);
  }
  for (const std::string& e : ctx.empty_objects) warn(ctx, fmt::format("{}: {}; it is left out", ctx.file.string(), e));
  check_light_sources(ctx);
  return scene;
}

void log_summary(const Context& ctx) {
  const Scene* scene = ctx.scene;
  spdlog::info("{}: {} objects, {} triangles ({} read, {} degenerate dropped), {} materials, {} textures, {} emissive triangles",
               ctx.file.string(), scene->objects.size(), scene->triangle_count(), scene->statistics.triangles_read,
               scene->statistics.degenerate_dropped, scene->materials.size(), scene->textures.size(),
               scene->emissive_triangles.size());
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
  std::shared_ptr<const Scene> scene;
  try {
    try {
      scene = load(root, ctx);
    } catch (const YAML::Exception& e) {
      throw SceneError(file.string(), e.mark.line >= 0 ? e.mark.line + 1 : 0,
                       e.mark.column >= 0 ? e.mark.column + 1 : 0, e.msg);
    }
  } catch (const SceneError& e) {
    // A problem that stopped the reading comes after the ones collected before it.
    if (ctx.errors.empty()) throw;
    ctx.errors.push_back({{e.file(), e.line(), e.column()}, e.message()});
    throw_deferred_errors(ctx);
  }
  throw_deferred_errors(ctx);
  log_summary(ctx);
  return scene;
}

}  // namespace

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
