#include "nodes/camera/specular_chain.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "nodes/scene/specular.h"

namespace r2m::camera {

SpecularChainEnd follow_specular_chain(const accel::AccelState& accel, const accel::SurfaceHit& first,
                                       const glm::vec3& direction, float first_distance, float cone_spread,
                                       const SpecularChainOptions& options) {
  const scene::Scene& scene = accel.scene();
  SpecularChainEnd end;
  end.surface = first;
  end.length = first_distance;
  glm::vec3 throughput(1.0f), dir = direction;
  for (;;) {
    const accel::SurfaceHit& s = end.surface;
    const scene::Material& material = scene.materials[s.material];
    end.emission += throughput * s.emission;
    if (!material.specular()) {
      end.albedo = throughput * s.albedo;
      return end;
    }
    // Smooth shading normals give smooth reflections off tessellated curves; the geometric
    // normal decides which side a continuing ray must leave on.
    const glm::vec3 n = s.shading_normal, g = s.geometric_normal;
    const scene::LobeWeights w = scene::lobe_weights(material, std::clamp(-glm::dot(dir, n), 0.0f, 1.0f), s.front_face);
    const float diffuse = scene::lobe_luminance(w.diffuse * s.albedo);
    const float reflection = scene::lobe_luminance(w.reflection), transmission = scene::lobe_luminance(w.transmission);
    if (end.bounces >= options.max_bounces || (diffuse >= reflection && diffuse >= transmission)) {
      end.albedo = throughput * w.diffuse * s.albedo;
      return end;
    }
    glm::vec3 next;
    bool leaves_front;  // continues on the side the ray came from
    if (reflection >= transmission) {
      next = scene::reflect_direction(dir, n);
      throughput *= w.reflection;
      leaves_front = true;
    } else if (const auto t = scene::transmit_direction(material, dir, n, s.front_face)) {
      next = *t;
      throughput *= w.transmission;
      leaves_front = false;
    } else {
      // Total internal reflection of a material without Fresnel: what would pass is reflected.
      next = scene::reflect_direction(dir, n);
      throughput *= w.transmission;
      leaves_front = true;
    }
    // A shading normal far from the geometric one can send the ray through its own surface.
    if ((glm::dot(next, g) > 0.0f) != leaves_front)
      next = leaves_front ? scene::reflect_direction(dir, g) : dir;
    next = glm::normalize(next);
    if (std::max(throughput.x, std::max(throughput.y, throughput.z)) < 1e-6f) {
      end.albedo = glm::vec3(0.0f);
      return end;
    }
    const glm::vec3 origin = s.position + (leaves_front ? options.ray_offset : -options.ray_offset) * g;
    RTCHit hit;
    float t = 0.0f;
    if (!accel.intersect(origin, next, 0.0f, std::numeric_limits<float>::infinity(), &hit, &t)) {
      // Nothing out there: the background is black. The shading keeps the last surface with no
      // albedo, so the pixel is its emission alone.
      end.albedo = glm::vec3(0.0f);
      end.escaped = true;
      ++end.bounces;
      return end;
    }
    end.length += t;
    ++end.bounces;
    dir = next;
    end.surface = accel.surface(hit, dir, end.length, cone_spread);
  }
}

}  // namespace r2m::camera
