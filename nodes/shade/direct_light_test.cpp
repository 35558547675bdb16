#include "nodes/shade/direct_light.h"

#include <numbers>

#include <gtest/gtest.h>

#include "graph/harness.h"
#include "nodes/accel/accel_payloads.h"
#include "nodes/camera/camera_payloads.h"
#include "nodes/image/image_payloads.h"
#include "nodes/shade/direct_lighting.h"

namespace r2m::shade {
namespace {

// A large floor, a small square light of side 0.1 one unit above the origin facing down, and
// optionally an opaque quad halfway between them.
std::shared_ptr<const scene::Scene> light_over_floor(bool blocker, const std::string& extra = "") {
  std::string yaml = R"(
scene: light-over-floor
materials:
  grey: {albedo: [0.5, 0.5, 0.5]}
  lamp: {albedo: [0, 0, 0], emission: [10, 10, 10]}
objects:
  - name: floor
    quad: {corners: [[-5, 0, -5], [-5, 0, 5], [5, 0, 5], [5, 0, -5]]}
    material: grey
  - name: lamp
    quad: {corners: [[-0.05, 1, -0.05], [0.05, 1, -0.05], [0.05, 1, 0.05], [-0.05, 1, 0.05]]}
    material: lamp
)";
  if (blocker)
    yaml += R"(
  - name: blocker
    quad: {corners: [[-0.5, 0.5, -0.5], [0.5, 0.5, -0.5], [0.5, 0.5, 0.5], [-0.5, 0.5, 0.5]]}
    material: grey
)";
  yaml += extra;
  yaml += R"(
camera:
  keys:
    - {time: 0, position: [0, 2, -3], target: [0, 0, 0], fov: 40}
)";
  return scene::load_scene_from_string(yaml, "light-over-floor.yaml");
}

// A 16x16 G-buffer whose every pixel sees the origin, facing up.
std::shared_ptr<const camera::GBuffer> origin_gbuffer(const std::shared_ptr<const scene::Scene>& scene) {
  auto gbuffer = std::make_shared<camera::GBuffer>(16, 16);
  gbuffer->scene = scene;
  for (std::size_t i = 0; i < gbuffer->pixel_count(); ++i) {
    gbuffer->position[i] = glm::vec3(0.0f);
    gbuffer->shading_normal[i] = gbuffer->geometric_normal[i] = glm::vec3(0, 1, 0);
    gbuffer->albedo[i] = glm::vec3(0.5f);
    gbuffer->object_id[i] = 0;
    gbuffer->primitive_id[i] = 0;
  }
  return gbuffer;
}

glm::vec3 shade_origin(const std::shared_ptr<const scene::Scene>& scene, int samples) {
  accel::SceneAccel scene_accel(scene);
  std::shared_ptr<const accel::AccelState> state = scene_accel.update(scene->state_at(0.0));
  graph::NodeHarness harness(direct_light_descriptor(), {{"area_samples", std::to_string(samples)}});
  harness.set_input<accel::AccelState>("accel", state);
  harness.set_input<camera::GBuffer>("gbuffer", origin_gbuffer(scene));
  harness.run(0);
  auto radiance = harness.output<image::RadianceImage>("radiance");
  EXPECT_GT(harness.counter("shadow_rays"), 0);
  return radiance->pixels[17];
}

TEST(DirectLight, SmallAreaLightMatchesInverseSquareLaw) {
  // Small-source limit: L = rho/pi * Le * A * cos * cos / h^2 (the square's exact form factor
  // differs from it by under 1 % at this size and distance).
  const float expected = 0.5f / std::numbers::pi_v<float> * 10.0f * 0.01f;
  const glm::vec3 radiance = shade_origin(light_over_floor(false), 64);
  EXPECT_NEAR(radiance.x, expected, 0.02f * expected);
  EXPECT_FLOAT_EQ(radiance.x, radiance.y);
}

TEST(DirectLight, OccluderCastsShadow) {
  const glm::vec3 radiance = shade_origin(light_over_floor(true), 64);
  EXPECT_EQ(radiance, glm::vec3(0.0f));
}

TEST(DirectLight, PointLightFollowsInverseSquareLaw) {
  const auto scene = light_over_floor(false, R"(
lights:
  - {type: point, position: [1, 2, 0], intensity: [4, 4, 4]}
)");
  // Only the point light: no area samples.
  const glm::vec3 radiance = shade_origin(scene, 0);
  // d^2 = 5, cos = 2 / sqrt(5); the ray passes beside the lamp.
  const float expected = 0.5f / std::numbers::pi_v<float> * 4.0f * (2.0f / std::sqrt(5.0f)) / 5.0f;
  EXPECT_NEAR(radiance.x, expected, 1e-4f * expected + 1e-6f);
}

TEST(DirectLight, EmitterSamplesCarryTheLightsPower) {
  const auto scene = light_over_floor(false);
  const auto samples = sample_emitters(*scene, scene->state_at(0.0), 32);
  ASSERT_EQ(samples.size(), 32u);
  // Power of a cosine emitter of intensity I is pi * I; summed, it is the light's pi * Le * A.
  double power = 0;
  for (const auto& s : samples) {
    power += std::numbers::pi * s.intensity.x;
    EXPECT_NEAR(s.position.y, 1.0f, 1e-6f);
    EXPECT_NEAR(s.normal.y, -1.0f, 1e-6f);
  }
  EXPECT_NEAR(power, std::numbers::pi * 10.0 * 0.01, 1e-4);
}

// The reflected energy of the lobe (colour 1) for light arriving from every direction with unit
// radiance, seen from `view_angle` off the normal: the integral of BRDF x cos over the hemisphere.
double glossy_energy(float shininess, double view_angle) {
  const glm::vec3 normal(0, 0, 1);
  const glm::vec3 to_viewer(static_cast<float>(std::sin(view_angle)), 0.0f, static_cast<float>(std::cos(view_angle)));
  const int steps = 512;
  const double d_theta = 0.5 * std::numbers::pi / steps, d_phi = 2.0 * std::numbers::pi / (2 * steps);
  double sum = 0.0;
  for (int i = 0; i < steps; ++i) {
    const double theta = (i + 0.5) * d_theta;
    for (int j = 0; j < 2 * steps; ++j) {
      const double phi = (j + 0.5) * d_phi;
      const glm::vec3 to_light(static_cast<float>(std::sin(theta) * std::cos(phi)),
                               static_cast<float>(std::sin(theta) * std::sin(phi)), static_cast<float>(std::cos(theta)));
      sum += blinn_phong(normal, to_light, to_viewer, shininess) * std::cos(theta) * std::sin(theta) * d_theta * d_phi;
    }
  }
  return sum;
}

TEST(GlossyLobe, WhiteFurnaceReflectsAtMostWhatArrives) {
  for (const float n : {0.0f, 1.0f, 4.0f, 16.0f, 64.0f, 256.0f, 1024.0f}) {
    for (const double degrees : {0.0, 30.0, 60.0, 80.0, 89.0}) {
      const double energy = glossy_energy(n, degrees * std::numbers::pi / 180.0);
      EXPECT_LE(energy, 1.0 + 1e-3) << "shininess " << n << " at " << degrees << " degrees";
    }
    // At normal incidence the integral has a closed form: with c = cos(theta_h) over [1/sqrt 2, 1]
    // (the half vectors of light above the horizon), (n + 1) times the integral of c^(n+1) (2c^2 - 1),
    // which tends to 1 for large n: the normalisation is not merely small.
    auto primitive = [n](double c) { return 2.0 * std::pow(c, n + 4.0) / (n + 4.0) - std::pow(c, n + 2.0) / (n + 2.0); };
    const double expected = (n + 1.0) * (primitive(1.0) - primitive(std::sqrt(0.5)));
    EXPECT_NEAR(glossy_energy(n, 0.0), expected, 0.01 + 0.01 * expected) << "shininess " << n;
  }
  // With the diffuse part: albedo + capped glossy colour stays at most 1 per channel.
  const glm::vec3 albedo(0.7f, 0.2f, 0.0f);
  const glm::vec3 capped = glossy_within_energy(albedo, glm::vec3(0.9f));
  for (int c = 0; c < 3; ++c) EXPECT_LE(albedo[c] + capped[c], 1.0f + 1e-6f);
  EXPECT_FLOAT_EQ(capped.z, 0.9f);  // where there is room, the lobe keeps its colour
}

TEST(GlossyLobe, FloorHighlightIsWhereTheReflectionOfTheLightIs) {
  // A dark glossy floor under a directional light from l = (1, 2, 1.5) / |.|, the eye at
  // E = (0, 2, -3). The highlight's centre is where the direction to the eye is l mirrored in
  // the floor, (-l.x, l.y, -l.z): E - 2 / l.y times that, (1, 0, -1.5). (A directional light:
  // the diffuse term is the same everywhere and no falloff moves the peak.)
  const auto scene = scene::load_scene_from_string(R"(
materials:
  shiny: {albedo: 0.05, glossy: {specular: 0.9, shininess: 200}}
objects:
  - {name: floor, quad: {corners: [[-5, 0, -5], [-5, 0, 5], [5, 0, 5], [5, 0, -5]]}, material: shiny}
lights:
  - {type: directional, direction: [-1, -2, -1.5], intensity: [4, 4, 4]}
camera:
  keys: [{time: 0, position: [0, 2, -3], target: [0, 0, 0], fov: 40}]
)",
                                                   "glossy-floor.yaml");
  accel::SceneAccel scene_accel(scene);
  const auto state = scene_accel.update(scene->state_at(0.0));
  const int size = 64;
  auto gbuffer = std::make_shared<camera::GBuffer>(size, size);
  gbuffer->scene = scene;
  gbuffer->camera = scene->state_at(0.0).camera;
  // Pixel (x, y) holds the floor point (2 x / 63, 0, -2.5 + 2 y / 63).
  const float step = 2.0f / static_cast<float>(size - 1);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * size + x;
      gbuffer->position[i] = glm::vec3(step * x, 0.0f, -2.5f + step * y);
      gbuffer->shading_normal[i] = gbuffer->geometric_normal[i] = glm::vec3(0, 1, 0);
      gbuffer->albedo[i] = glm::vec3(0.05f);
      gbuffer->object_id[i] = 0;
      gbuffer->primitive_id[i] = 0;
    }
  graph::NodeHarness harness(direct_light_descriptor(), {{"area_samples", "0"}});
  harness.set_input<accel::AccelState>("accel", state);
  harness.set_input<camera::GBuffer>("gbuffer", gbuffer);
  harness.run(0);
  const auto radiance = harness.output<image::RadianceImage>("radiance");
  std::size_t brightest = 0;
  for (std::size_t i = 0; i < gbuffer->pixel_count(); ++i)
    if (radiance->pixels[i].x > radiance->pixels[brightest].x) brightest = i;
  const glm::vec3 peak = gbuffer->position[brightest];
  EXPECT_NEAR(peak.x, 1.0f, 1.5f * step) << peak.x << ", " << peak.z;
  EXPECT_NEAR(peak.z, -1.5f, 1.5f * step) << peak.x << ", " << peak.z;
  // The highlight outshines the diffuse floor by far: albedo / pi x E, with E = 4 cos(l, normal).
  const float diffuse_only = 0.05f / std::numbers::pi_v<float> * 4.0f * (2.0f / std::sqrt(7.25f));
  EXPECT_GT(radiance->pixels[brightest].x, 10.0f * diffuse_only);
  // The lobe only adds: the darkest pixel, farthest from the highlight in angle, is the diffuse
  // floor within the lobe's tail.
  float darkest = radiance->pixels[0].x;
  for (const glm::vec3& p : radiance->pixels) darkest = std::min(darkest, p.x);
  EXPECT_GE(darkest, 0.999f * diffuse_only);
  EXPECT_LT(darkest, 1.05f * diffuse_only);
}

}  // namespace
}  // namespace r2m::shade
