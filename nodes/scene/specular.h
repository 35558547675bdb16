#pragma once
// The optics of a material's ideal specular lobes (Material::mirror, ::transmission): Fresnel
// factors, the lobes' weights at one hit, and the directions they send a ray in. The eye rays
// follow these lobes (nodes/camera/specular_chain.h); the loader uses the weights to say what a
// material will look like.
#include <optional>

#include <glm/glm.hpp>

#include "nodes/scene/scene.h"

namespace r2m::scene {

// Rec. 709 luminance, the weight by which the strongest lobe is chosen.
inline float lobe_luminance(const glm::vec3& rgb) { return 0.2126f * rgb.r + 0.7152f * rgb.g + 0.0722f * rgb.b; }

// Unpolarised Fresnel reflectance of a smooth dielectric interface; `cos_incident` in [0, 1],
// `eta` = n(incident side) / n(other side). 1 under total internal reflection.
float fresnel_dielectric(float cos_incident, float eta);
// Schlick's approximation from the normal-incidence reflectance f0.
glm::vec3 fresnel_schlick(const glm::vec3& f0, float cos_incident);

// What a hit does with the light it receives, per lobe: the diffuse lobe's share multiplies the
// albedo; the reflection's and transmission's are the throughputs of rays continuing in those
// directions. They sum to at most 1 per channel for materials the loader accepts.
struct LobeWeights {
  glm::vec3 diffuse{1.0f};
  glm::vec3 reflection{0.0f};
  glm::vec3 transmission{0.0f};
};

// `cos_incident`: cosine between the surface normal on the side the ray came from and the
// direction back along the ray; `entering`: the ray met the outside (the side the winding's
// normal faces). Thin materials are entered from either side.
LobeWeights lobe_weights(const Material& material, float cos_incident, bool entering);

// Mirror reflection of `direction` (unit, towards the surface) about `normal` (unit, facing the
// ray's side).
glm::vec3 reflect_direction(const glm::vec3& direction, const glm::vec3& normal);
// Where the transmission lobe sends `direction`: straight on for thin materials, else bent by
// Snell's law; nullopt under total internal reflection.
std::optional<glm::vec3> transmit_direction(const Material& material, const glm::vec3& direction,
                                            const glm::vec3& normal, bool entering);

}  // namespace r2m::scene
