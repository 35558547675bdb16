#pragma once
// Direct illumination (ALGORITHMS.md §1 step 6): area lights through a fixed set of emitter
// samples, plus point, spot and directional lights, each with a shadow ray.
//
// Area lights are sampled the way the paper's direct-light anchors are: one set of points on
// the emitters, stratified over emitted power and area, the same for every pixel and every
// frame. Each sample acts as an oriented cosine emitter of intensity
// I = L_e * (total power / (pi * N * luminance(L_e))), which makes the sum over the samples an
// unbiased estimate of the area-light integral at any point. Using the same samples
// everywhere trades per-pixel noise (which would flicker and cost bits) for smooth, fixed
// structure in soft shadows that the encoder predicts perfectly from frame to frame.
// Distances are clamped at `min_distance` as in lightcuts, so a point next to a light does
// not take an unbounded 1/d^2.
#include <cstdint>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "nodes/accel/accel.h"
#include "nodes/light/vpl.h"

namespace r2m::shade {

struct DirectLightingOptions {
  int area_samples = 64;      // emitter samples shared by all pixels
  float min_distance = 0.0f;  // d clamp, scene units (> 0)
  float shadow_bias = 1e-4f;  // ray offset as a fraction of the scene diagonal
  float directional_distance = 1e30f;  // shadow-ray length toward directional lights (beyond the scene)
};

// The emitter samples for one scene state, as VPLs (oriented cosine emitters).
std::vector<light::Vpl> sample_emitters(const scene::Scene& scene, const scene::SceneState& state, int samples);

struct SurfacePoint {
  glm::vec3 position{0.0f};
  glm::vec3 normal{0.0f};  // unit shading normal facing the viewer
  glm::vec3 albedo{0.0f};
  // A Blinn-Phong glossy lobe (scene::Material::glossy, ::shininess; zero: none) and the unit
  // direction toward the viewer it depends on.
  glm::vec3 glossy{0.0f};
  float shininess = 0.0f;
  glm::vec3 to_viewer{0.0f};
};

// The Blinn-Phong lobe's BRDF for unit directions toward the light and the viewer, per unit of
// its colour: (n + 1) / (8 pi) cos^n(normal, half vector). This normalisation bounds the
// reflected energy by 1 at every view angle: with dw_l = 4 (h.v) dw_h and cos(theta_l) <= 1 it
// integrates to at most (n + 1) / (8 pi) * 4 * 2 pi / (n + 1). (The usual (n + 8) / (8 pi)
// exceeds 1 near normal incidence for small n.)
float blinn_phong(const glm::vec3& normal, const glm::vec3& to_light, const glm::vec3& to_viewer, float shininess);
// The glossy colour a point reflects with, capped so diffuse plus glossy stay at most 1 per
// channel: files often give Kd + Ks above 1, and the surface must not create light.
glm::vec3 glossy_within_energy(const glm::vec3& albedo, const glm::vec3& glossy);

// Reflected direct radiance at a diffuse point (plus its glossy lobe, if it has one), with shadow rays against `accel`; emitter
// samples are traced 16 at a time as Embree packets. Returns the shadow rays cast.
std::uint32_t direct_radiance(const accel::AccelState& accel, std::span<const light::Vpl> emitter_samples,
                              const SurfacePoint& point, const DirectLightingOptions& options, float ray_offset,
                              glm::vec3& radiance);

}  // namespace r2m::shade
