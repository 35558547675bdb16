#include "nodes/shade/direct_lighting.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "nodes/light/halton.h"

namespace r2m::shade {

float blinn_phong(const glm::vec3& normal, const glm::vec3& to_light, const glm::vec3& to_viewer, float shininess) {
  const glm::vec3 half = to_light + to_viewer;
  const float length = glm::length(half);
  if (!(length > 0.0f)) return 0.0f;
  const float cos_half = std::max(0.0f, glm::dot(normal, half) / length);
  return (shininess + 1.0f) / (8.0f * std::numbers::pi_v<float>) * std::pow(cos_half, shininess);
}

glm::vec3 glossy_within_energy(const glm::vec3& albedo, const glm::vec3& glossy) {
  return glm::clamp(glm::min(glossy, glm::vec3(1.0f) - albedo), glm::vec3(0.0f), glm::vec3(1.0f));
}

std::vector<light::Vpl> sample_emitters(const scene::Scene& scene, const scene::SceneState& state, int samples) {
  std::vector<light::Vpl> vpls;
  const scene::EmitterTable table = scene.emitters(state);
  if (table.triangles.empty() || !(table.total_power > 0.0f) || samples <= 0) return vpls;
  vpls.reserve(static_cast<std::size_t>(samples));
  for (int i = 0; i < samples; ++i) {
    const float u = (static_cast<float>(i) + 0.5f) / static_cast<float>(samples);
    const scene::EmissiveTriangle& emitter = table.triangles[table.sample(u)];
    const scene::Object& object = scene.objects[emitter.object];
    const glm::uvec3 corners = object.mesh.triangles[emitter.triangle];
    const glm::mat4& transform = state.object_transforms[emitter.object];
    const glm::vec3 a = glm::vec3(transform * glm::vec4(object.mesh.positions[corners.x], 1.0f));
    const glm::vec3 b = glm::vec3(transform * glm::vec4(object.mesh.positions[corners.y], 1.0f));
    const glm::vec3 c = glm::vec3(transform * glm::vec4(object.mesh.positions[corners.z], 1.0f));
    // Uniform point on the triangle from two Halton dimensions (square-root warp).
    const float s = std::sqrt(light::radical_inverse(static_cast<std::uint32_t>(i) + 1, 2));
    const float t = light::radical_inverse(static_cast<std::uint32_t>(i) + 1, 3);
    const glm::vec3 position = (1.0f - s) * a + s * (1.0f - t) * b + s * t * c;
    const glm::vec3 normal = glm::normalize(glm::cross(b - a, c - a));
    const float radiance_luminance = light::luminance(emitter.radiance);
    if (!(radiance_luminance > 0.0f)) continue;
    light::Vpl vpl;
    vpl.position = position;
    vpl.normal = normal;
    vpl.kind = light::EmitterKind::oriented_cosine;
    vpl.intensity = emitter.radiance *
                    (table.total_power / (std::numbers::pi_v<float> * static_cast<float>(samples) * radiance_luminance));
    vpls.push_back(vpl);
  }
  return vpls;
}

std::uint32_t direct_radiance(const accel::AccelState& accel, std::span<const light::Vpl> emitter_samples,
                              const SurfacePoint& point, const DirectLightingOptions& options, float ray_offset,
                              glm::vec3& radiance) {
  std::uint32_t rays = 0;
  glm::vec3 sum(0.0f);
  // The glossy lobe's share, kept apart so a point without one gets the diffuse sum's bits.
  const bool glossy = point.glossy.x > 0.0f || point.glossy.y > 0.0f || point.glossy.z > 0.0f;
  glm::vec3 glossy_sum(0.0f);
  float lobe[16];
  const float min_distance_squared = std::max(options.min_distance * options.min_distance,
                                              std::numeric_limits<float>::min());
  const glm::vec3 origin = point.position + point.normal * ray_offset;

  // Area-light samples, 16 shadow rays per packet.
  alignas(64) int valid[16];
  alignas(64) RTCRay16 rays16;
  glm::vec3 contribution[16];
  for (std::size_t start = 0; start < emitter_samples.size(); start += 16) {
    const std::size_t count = std::min<std::size_t>(16, emitter_samples.size() - start);
    int active = 0;
    for (std::size_t lane = 0; lane < 16; ++lane) {
      valid[lane] = 0;
      if (lane >= count) continue;
      const light::Vpl& vpl = emitter_samples[start + lane];
      // Geometry from the surface point itself; only the shadow ray starts off the surface.
      const glm::vec3 to_light = vpl.position - point.position;
      const float distance_squared = glm::dot(to_light, to_light);
      if (!(distance_squared > 0.0f)) continue;
      const float inverse_distance = 1.0f / std::sqrt(distance_squared);
      const float cos_point = glm::dot(point.normal, to_light) * inverse_distance;
      const float cos_light = -glm::dot(vpl.normal, to_light) * inverse_distance;
      if (!(cos_point > 0.0f && cos_light > 0.0f)) continue;
      contribution[lane] = vpl.intensity * (cos_point * cos_light / std::max(distance_squared, min_distance_squared));
      if (glossy) lobe[lane] = blinn_phong(point.normal, to_light * inverse_distance, point.to_viewer, point.shininess);
      valid[lane] = -1;
      rays16.org_x[lane] = origin.x;
      rays16.org_y[lane] = origin.y;
      rays16.org_z[lane] = origin.z;
      const glm::vec3 ray = vpl.position - origin;
      rays16.dir_x[lane] = ray.x;
      rays16.dir_y[lane] = ray.y;
      rays16.dir_z[lane] = ray.z;
      rays16.tnear[lane] = 0.0f;
      // Stop short of the emitter, which would otherwise shadow its own sample.
      rays16.tfar[lane] = 1.0f - std::min(0.5f, 2.0f * ray_offset * inverse_distance);
      rays16.time[lane] = 0.0f;
      rays16.mask[lane] = 0xFFFFFFFFu;
      rays16.id[lane] = static_cast<unsigned>(lane);
      rays16.flags[lane] = 0;
      ++active;
    }
    if (active == 0) continue;
    rays += static_cast<std::uint32_t>(active);
    accel.occluded16(valid, rays16);
    for (std::size_t lane = 0; lane < count; ++lane)
      if (valid[lane] && rays16.tfar[lane] >= 0.0f) {
        sum += contribution[lane];
        if (glossy) glossy_sum += lobe[lane] * contribution[lane];
      }
  }

  // Point, spot and directional lights: one shadow ray each.
  for (const scene::LightState& light : accel.state().lights) {
    glm::vec3 incident(0.0f);
    glm::vec3 direction;
    float t_far;
    if (light.type == scene::LightType::directional) {
      direction = -light.direction;
      const float cos_point = glm::dot(point.normal, direction);
      if (!(cos_point > 0.0f)) continue;
      incident = light.intensity * cos_point;
      t_far = options.directional_distance;
    } else {
      const glm::vec3 to_light = light.position - point.position;
      const float distance_squared = glm::dot(to_light, to_light);
      if (!(distance_squared > 0.0f)) continue;
      const float cos_point = glm::dot(point.normal, to_light) / std::sqrt(distance_squared);
      if (!(cos_point > 0.0f)) continue;
      float falloff = 1.0f;
      if (light.type == scene::LightType::spot) falloff = light.spot_factor(-glm::normalize(to_light));
      if (!(falloff > 0.0f)) continue;
      incident = light.intensity * (falloff * cos_point / std::max(distance_squared, min_distance_squared));
      const glm::vec3 ray = light.position - origin;
      t_far = glm::length(ray);
      direction = ray / t_far;
    }
    ++rays;
    if (!accel.occluded(origin, direction, 0.0f, t_far)) {
      sum += incident;
      if (glossy) glossy_sum += blinn_phong(point.normal, direction, point.to_viewer, point.shininess) * incident;
    }
  }
  radiance = point.albedo * std::numbers::inv_pi_v<float> * sum;
  if (glossy) radiance += glossy_within_energy(point.albedo, point.glossy) * glossy_sum;
  return rays;
}

}  // namespace r2m::shade
