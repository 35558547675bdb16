// Checks of a whole scene once every file of it is read: that some light reaches it, so that a
// scene which would render black says why instead.
#include <algorithm>
#include <limits>
#include <map>
#include <utility>

#include <fmt/format.h>

#include "nodes/scene/loader_internal.h"

namespace r2m::scene::loading {

namespace {

// World bounds of one object at `state`.
Bounds object_bounds(const Scene& scene, const SceneState& state, std::size_t object) {
  const Object& o = scene.objects[object];
  Bounds local;
  if (const DeformedVertices* pose = state.pose(static_cast<std::uint32_t>(object)))
    for (const glm::vec3& p : pose->positions) local.extend(p);
  else
    local = o.mesh.bounds();
  return o.dynamic ? local.transformed(state.object_transforms[object]) : local;
}

// An emissive triangle faces away from a box when the whole box lies behind its plane (within
// `slack`): it lights none of it.
bool faces_away(const Scene& scene, const SceneState& state, const EmissiveTriangle& e, const Bounds& others,
                float slack) {
  const Object& object = scene.objects[e.object];
  const glm::uvec3 t = object.mesh.triangles[e.triangle];
  glm::vec3 p[3] = {object.mesh.positions[t.x], object.mesh.positions[t.y], object.mesh.positions[t.z]};
  if (object.dynamic)
    for (glm::vec3& q : p) q = glm::vec3(state.object_transforms[e.object] * glm::vec4(q, 1.0f));
  const glm::vec3 cross = glm::cross(p[1] - p[0], p[2] - p[0]);
  const float length = glm::length(cross);
  if (!(length > 0.0f)) return false;
  const glm::vec3 normal = cross / length, centre = (p[0] + p[1] + p[2]) / 3.0f;
  float reach = -std::numeric_limits<float>::infinity();
  for (int corner = 0; corner < 8; ++corner) {
    const glm::vec3 c((corner & 1) ? others.max.x : others.min.x, (corner & 2) ? others.max.y : others.min.y,
                      (corner & 4) ? others.max.z : others.min.z);
    reach = std::max(reach, glm::dot(c - centre, normal));
  }
  return reach <= slack;
}

}  // namespace

void check_light_sources(Context& ctx) {
  const Scene& scene = *ctx.scene;
  const SceneState state = scene.state_at(scene.start_time);
  bool reaches = false;
  std::size_t dark_lights = 0;
  for (std::size_t i = 0; i < scene.lights.size(); ++i) {
    const glm::vec3 intensity = scene.lights[i].intensity;
    if (intensity.x > 0.0f || intensity.y > 0.0f || intensity.z > 0.0f) reaches = true;
    else ++dark_lights;
  }

  // Emitters by object and material: a light is one material on one object.
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::pair<std::size_t, std::size_t>> groups;  // (away, all)
  std::vector<Bounds> bounds(scene.objects.size());
  for (std::size_t o = 0; o < scene.objects.size(); ++o) bounds[o] = object_bounds(scene, state, o);
  std::map<std::uint32_t, Bounds> others_of;
  const float slack = 1e-3f * scene.bounds(state).diagonal();
  for (const EmissiveTriangle& e : scene.emissive_triangles) {
    auto [it, inserted] = others_of.try_emplace(e.object);
    if (inserted)
      for (std::size_t o = 0; o < scene.objects.size(); ++o)
        if (o != e.object) it->second.extend(bounds[o]);
    const std::uint32_t material = scene.objects[e.object].mesh.triangle_materials[e.triangle];
    auto& [away, all] = groups[{e.object, material}];
    ++all;
    // With nothing else in the scene the emitter is all there is to see: it faces nothing away.
    if (!it->second.empty() && faces_away(scene, state, e, it->second, slack)) ++away;
  }
  std::vector<std::string> away_groups;
  for (const auto& [key, counts] : groups) {
    if (counts.first < counts.second) {
      reaches = true;
      continue;
    }
    const Material& material = scene.materials[key.second];
    away_groups.push_back(fmt::format("object '{}' with material '{}' ({}), {} triangle{}",
                                      scene.objects[key.first].name, material.name, material.source.where(),
                                      counts.second, counts.second == 1 ? "" : "s"));
  }
  const std::string why = "its faces point away from all the rest of the scene (the side a face emits from is the one "
                          "its counter-clockwise winding faces: reverse the winding)";
  if (!reaches) {
    if (!ctx.options.require_light_source) return;
    if (away_groups.empty()) {
      defer_error(ctx, {ctx.file.string(), 0, 0},
                  fmt::format("the scene has no light source: no material emits (emission, MTL Ke, glTF "
                              "emissiveFactor) and {}",
                              scene.lights.empty() ? "it has no lights"
                                                   : fmt::format("its {} light{} zero intensity", dark_lights,
                                                                 dark_lights == 1 ? " has" : "s have")));
    } else {
      for (const std::string& group : away_groups)
        defer_error(ctx, {ctx.file.string(), 0, 0},
                    fmt::format("the scene has no light source that reaches it: the emitter {}: {}", group, why));
    }
    return;
  }
  for (const std::string& group : away_groups)
    warn(ctx, fmt::format("{}: the emitter {} lights nothing: {}", ctx.file.string(), group, why));
}

}  // namespace r2m::scene::loading
