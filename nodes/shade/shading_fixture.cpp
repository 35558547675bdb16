#include "nodes/shade/shading_fixture.h"

#include <algorithm>
#include <numbers>

#include "nodes/camera/eye_ray_tracing.h"
#include "nodes/light/halton.h"
#include "nodes/shade/direct_lighting.h"

namespace r2m::shade::fixture {
std::vector<light::Vpl> direct_lit_anchors(const accel::AccelState& accel, int count, int emitter_samples) {
  const scene::Scene& scene = accel.scene();
  struct Triangle {
    std::uint32_t object, triangle;
  };
  std::vector<Triangle> triangles;
  std::vector<double> cdf;
  double area = 0.0;
  for (std::uint32_t o = 0; o < scene.objects.size(); ++o) {
    const scene::Object& object = scene.objects[o];
    if (object.dynamic) continue;
    for (std::uint32_t t = 0; t < object.mesh.triangles.size(); ++t) {
      if (scene.materials[object.mesh.triangle_materials[t]].emits()) continue;
      area += object.mesh.triangle_area(t);
      triangles.push_back({o, t});
      cdf.push_back(area);
    }
  }
  std::vector<light::Vpl> anchors;
  if (triangles.empty() || count <= 0) return anchors;
  const std::vector<light::Vpl> samples = sample_emitters(scene, accel.state(), emitter_samples);
  const float diagonal = std::max(1e-6f, scene.bounds(accel.state()).diagonal());
  DirectLightingOptions options;
  options.area_samples = emitter_samples;
  options.min_distance = 0.01f * diagonal;
  options.directional_distance = 4.0f * diagonal;
  const float area_per_anchor = static_cast<float>(area / count);
  anchors.reserve(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) {
    const double u = (static_cast<double>(i) + 0.5) / count * area;
    const std::size_t k = std::min<std::size_t>(
        static_cast<std::size_t>(std::lower_bound(cdf.begin(), cdf.end(), u) - cdf.begin()), triangles.size() - 1);
    const float s = std::sqrt(light::radical_inverse(static_cast<std::uint32_t>(i) + 1, 2));
    const float t = light::radical_inverse(static_cast<std::uint32_t>(i) + 1, 3);
    const glm::vec3 normal = scene.objects[triangles[k].object].mesh.geometric_normal(triangles[k].triangle);
    const accel::SurfaceHit hit =
        accel.surface(triangles[k].object, triangles[k].triangle, s * (1.0f - t), s * t, -normal, 1.0f, 0.0f);
    SurfacePoint point{hit.position, hit.geometric_normal, glm::vec3(std::numbers::pi_v<float>)};
    glm::vec3 irradiance(0.0f);
    direct_radiance(accel, samples, point, options, 1e-4f * diagonal, irradiance);
    light::Vpl anchor;
    anchor.position = hit.position;
    anchor.normal = hit.geometric_normal;
    anchor.kind = light::EmitterKind::oriented_cosine;
    anchor.intensity = hit.albedo * std::numbers::inv_pi_v<float> * irradiance * area_per_anchor;
    anchors.push_back(anchor);
  }
  return anchors;
}

Frame trace_frame(const scene::Scene& scene, accel::SceneAccel& scene_accel, double time, int width, int height,
                  int frame_index) {
  Frame frame;
  const scene::SceneState state = scene.state_at(time);
  frame.accel = scene_accel.update(state);
  frame.gbuffer = std::make_shared<camera::GBuffer>();
  camera::EyeRayOptions options;
  options.width = width;
  options.height = height;
  camera::trace_eye_rays(*frame.accel, state, options, frame_index, *frame.gbuffer);
  return frame;
}

}  // namespace r2m::shade::fixture
