#include "nodes/scene/specular.h"

#include <algorithm>
#include <cmath>

namespace r2m::scene {

namespace {

// n(incident side) / n(other side): the outside is air (1).
float relative_index(const Material& material, bool entering) {
  const float ior = std::max(material.ior, 1e-3f);
  return material.thin || entering ? 1.0f / ior : ior;
}

}  // namespace

float fresnel_dielectric(float cos_incident, float eta) {
  const float cos_i = std::clamp(cos_incident, 0.0f, 1.0f);
  const float sin2_t = eta * eta * (1.0f - cos_i * cos_i);
  if (sin2_t >= 1.0f) return 1.0f;
  const float cos_t = std::sqrt(1.0f - sin2_t);
  const float perpendicular = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
  const float parallel = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
  return 0.5f * (perpendicular * perpendicular + parallel * parallel);
}

glm::vec3 fresnel_schlick(const glm::vec3& f0, float cos_incident) {
  const float m = 1.0f - std::clamp(cos_incident, 0.0f, 1.0f);
  const float m2 = m * m;
  return f0 + (glm::vec3(1.0f) - f0) * (m2 * m2 * m);
}

LobeWeights lobe_weights(const Material& material, float cos_incident, bool entering) {
  LobeWeights w;
  switch (material.fresnel) {
    case Fresnel::none:
      w.reflection = material.mirror;
      w.transmission = material.transmission;
      break;
    case Fresnel::schlick: {
      const glm::vec3 f = fresnel_schlick(material.mirror, cos_incident);
      w.reflection = f;
      w.transmission = material.transmission * (glm::vec3(1.0f) - f);
      w.diffuse = glm::vec3(1.0f) - f;
      break;
    }
    case Fresnel::dielectric: {
      const float f = fresnel_dielectric(cos_incident, relative_index(material, entering));
      w.reflection = f * material.mirror;
      w.transmission = (1.0f - f) * material.transmission;
      w.diffuse = glm::vec3(1.0f - f);
      break;
    }
  }
  return w;
}

glm::vec3 reflect_direction(const glm::vec3& direction, const glm::vec3& normal) {
  return direction - 2.0f * glm::dot(direction, normal) * normal;
}

std::optional<glm::vec3> transmit_direction(const Material& material, const glm::vec3& direction,
                                            const glm::vec3& normal, bool entering) {
  if (material.thin) return direction;
  const float eta = relative_index(material, entering);
  const float cos_i = std::clamp(-glm::dot(direction, normal), 0.0f, 1.0f);
  const float sin2_t = eta * eta * (1.0f - cos_i * cos_i);
  if (sin2_t >= 1.0f) return std::nullopt;
  const float cos_t = std::sqrt(1.0f - sin2_t);
  return glm::normalize(eta * direction + (eta * cos_i - cos_t) * normal);
}

}  // namespace r2m::scene
