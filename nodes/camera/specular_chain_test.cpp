// Eye paths through mirrors and glass: a mirror sphere shows the box as a ray-traced reference
// of the reflection does, a glass sphere inverts what is behind it, every trace mode gives the
// same G-buffer, and a plane mirror's content moves as its mirror image does.
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>

#include <gtest/gtest.h>

#include "nodes/camera/eye_ray_tracing.h"
#include "nodes/camera/gbuffer_motion.h"

namespace r2m::camera {
namespace {

// A closed box [-1, 1]^3 with a colour per wall, lit by a small ceiling lamp, and `extra`
// objects inside; the camera near the front wall looks at the middle.
std::shared_ptr<const scene::Scene> coloured_box(const std::string& materials, const std::string& objects) {
  const std::string text = R"(
materials:
  red:    {albedo: [0.8, 0.1, 0.1]}
  green:  {albedo: [0.1, 0.8, 0.1]}
  blue:   {albedo: [0.1, 0.1, 0.8]}
  white:  {albedo: [0.6, 0.6, 0.6]}
  yellow: {albedo: [0.7, 0.7, 0.1]}
  cyan:   {albedo: [0.1, 0.7, 0.7]}
  lamp:   {albedo: 0.5, emission: 10}
)" + materials + R"(
objects:
  - {name: left,   quad: {corners: [[-1, -1, -1], [-1, -1, 1], [-1, 1, 1], [-1, 1, -1]]}, material: red}
  - {name: right,  quad: {corners: [[1, -1, -1], [1, 1, -1], [1, 1, 1], [1, -1, 1]]}, material: green}
  - {name: back,   quad: {corners: [[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]]}, material: blue}
  - {name: front,  quad: {corners: [[-1, -1, -1], [-1, 1, -1], [1, 1, -1], [1, -1, -1]]}, material: cyan}
  - {name: floor,  quad: {corners: [[-1, -1, -1], [1, -1, -1], [1, -1, 1], [-1, -1, 1]]}, material: white}
  - {name: ceiling, quad: {corners: [[-1, 1, -1], [-1, 1, 1], [1, 1, 1], [1, 1, -1]]}, material: yellow}
  - {name: lamp,   quad: {corners: [[-0.2, 0.99, -0.2], [0.2, 0.99, -0.2], [0.2, 0.99, 0.2], [-0.2, 0.99, 0.2]]}, material: lamp}
)" + objects + R"(
camera:
  keys: [{time: 0, position: [0.1, 0.15, -0.9], target: [0, 0, 0], fov: 40}]
)";
  return scene::load_scene_from_string(text, "specular_chain_test.yaml");
}

std::uint32_t object_named(const scene::Scene& scene, const std::string& name) {
  for (std::uint32_t o = 0; o < scene.objects.size(); ++o)
    if (scene.objects[o].name == name) return o;
  throw std::runtime_error("no object " + name);
}

// Ray against the exact sphere: the nearest positive hit.
std::optional<float> hit_sphere(const glm::vec3& origin, const glm::vec3& direction, const glm::vec3& centre, float radius) {
  const glm::vec3 oc = origin - centre;
  const float b = glm::dot(oc, direction), c = glm::dot(oc, oc) - radius * radius;
  const float disc = b * b - c;
  if (disc < 0.0f) return std::nullopt;
  const float t = -b - std::sqrt(disc);
  return t > 0.0f ? std::optional<float>(t) : std::nullopt;
}

TEST(SpecularChain, MirrorSphereShowsTheBoxAsARayTracedReferenceOfItsReflection) {
  const glm::vec3 centre(0.0f, -0.2f, 0.2f);
  const float radius = 0.35f, reflectance = 0.9f;
  const auto scene = coloured_box("  chrome: {albedo: 0, mirror: 0.9}\n",
                                  "  - {name: ball, sphere: {radius: 0.35, centre: [0, -0.2, 0.2], segments: 192, "
                                  "rings: 96}, material: chrome}\n");
  accel::SceneAccel accel(scene);
  const auto state = accel.update(scene->state_at(0.0));
  const int size = 160;
  GBuffer g;
  const EyeRayStatistics statistics = trace_eye_rays(*state, EyeRayOptions{size, size}, 0, g);
  const std::uint32_t ball = object_named(*scene, "ball");
  // The reference: the exact sphere's reflection, traced into the same box.
  std::size_t checked = 0, matching = 0;
  double error_sum = 0.0;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * size + x;
      if (g.object_id[i] != ball) continue;
      const glm::vec3 d = glm::normalize(g.camera.ray_direction(x + 0.5f, y + 0.5f, size, size));
      const auto t = hit_sphere(g.camera.position, d, centre, radius);
      if (!t) continue;  // a silhouette pixel of the tessellated sphere
      const glm::vec3 p = g.camera.position + *t * d, n = glm::normalize(p - centre);
      const glm::vec3 r = glm::reflect(d, n);
      RTCHit hit;
      float s = 0.0f;
      ASSERT_TRUE(state->intersect(p + 1e-4f * n, r, 0.0f, std::numeric_limits<float>::infinity(), &hit, &s));
      const accel::SurfaceHit wall = state->surface(hit, r, s, 0.0f);
      const glm::vec3 expected = reflectance * wall.albedo + reflectance * wall.emission;
      const glm::vec3 seen = g.albedo[i] + g.emission[i];
      ++checked;
      const float error = glm::length(seen - expected);
      error_sum += error;
      // Tolerance: 0.02 in albedo; pixels where the tessellation sends the ray across a wall's
      // edge see the next wall, hence the share below.
      matching += error <= 0.02f && glm::distance(g.position[i], wall.position) <= 0.02f ? 1 : 0;
      EXPECT_EQ(g.specular_bounces[i], 1);
    }
  ASSERT_GT(checked, 2000u);
  EXPECT_GT(static_cast<double>(matching) / checked, 0.98) << matching << " of " << checked;
  EXPECT_LT(error_sum / checked, 0.01);
  EXPECT_GE(statistics.specular_pixels, checked);
}

TEST(SpecularChain, GlassSphereInvertsTheImageBehindIt) {
  // Four coloured quadrants on a far wall behind a ball lens: its focal length (n R / (2 (n - 1))
  // = 0.75 R from the centre here) is far shorter than the wall's distance, so the lens shows
  // the wall upside down and left-right swapped.
  const std::string quadrants = R"(
  - {name: q1, quad: {corners: [[0, 0, 3], [3, 0, 3], [3, 3, 3], [0, 3, 3]]}, material: red}
  - {name: q2, quad: {corners: [[-3, 0, 3], [0, 0, 3], [0, 3, 3], [-3, 3, 3]]}, material: green}
  - {name: q3, quad: {corners: [[-3, -3, 3], [0, -3, 3], [0, 0, 3], [-3, 0, 3]]}, material: blue}
  - {name: q4, quad: {corners: [[0, -3, 3], [3, -3, 3], [3, 0, 3], [0, 0, 3]]}, material: white}
)";
  const std::string header = R"(
materials:
  red:    {albedo: [0.8, 0.1, 0.1]}
  green:  {albedo: [0.1, 0.8, 0.1]}
  blue:   {albedo: [0.1, 0.1, 0.8]}
  white:  {albedo: [0.6, 0.6, 0.6]}
  glass:  {albedo: 0, transmission: 1, ior: 1.5}
lights:
  - {type: directional, direction: [0, 0, 1], intensity: 1}
camera:
  keys: [{time: 0, position: [0, 0, -3], target: [0, 0, 0], fov: 30}]
objects:
)";
  const auto with_lens = scene::load_scene_from_string(
      header + quadrants + "  - {name: lens, sphere: {radius: 0.5, segments: 192, rings: 96}, material: glass}\n",
      "glass_test.yaml");
  const auto without = scene::load_scene_from_string(header + quadrants, "glass_test_bare.yaml");
  const int size = 160;
  accel::SceneAccel accel_lens(with_lens), accel_bare(without);
  GBuffer lens, bare;
  trace_eye_rays(*accel_lens.update(with_lens->state_at(0.0)), EyeRayOptions{size, size}, 0, lens);
  trace_eye_rays(*accel_bare.update(without->state_at(0.0)), EyeRayOptions{size, size}, 0, bare);
  const std::uint32_t sphere = object_named(*with_lens, "lens");
  // The lens's centre is the image centre; its radius on screen is about atan(0.5 / 3) / tan(15 deg).
  const float centre = 0.5f * size, projected = 0.5f * size * (0.5f / std::sqrt(9.0f - 0.25f)) / std::tan(glm::radians(15.0f));
  std::size_t checked = 0, inverted = 0;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const float dx = x + 0.5f - centre, dy = y + 0.5f - centre;
      if (std::hypot(dx, dy) > 0.5f * projected || std::abs(dx) < 2.0f || std::abs(dy) < 2.0f) continue;
      const std::size_t i = static_cast<std::size_t>(y) * size + x;
      ASSERT_EQ(lens.object_id[i], sphere);
      EXPECT_EQ(lens.specular_bounces[i], 2);  // in and out
      // The pixel mirrored through the centre, in the view without the lens.
      const int mx = static_cast<int>(std::floor(centre - dx)), my = static_cast<int>(std::floor(centre - dy));
      const std::size_t j = static_cast<std::size_t>(my) * size + mx;
      ++checked;
      const glm::vec3 through = lens.albedo[i], opposite = bare.albedo[j];
      // Same quadrant colour, dimmed by the two surfaces' Fresnel reflections (about 0.92).
      const float ratio = glm::length(through) / glm::length(opposite);
      const bool same_colour = glm::length(glm::normalize(through) - glm::normalize(opposite)) < 1e-3f;
      inverted += same_colour && ratio > 0.85f && ratio < 0.97f ? 1 : 0;
    }
  ASSERT_GT(checked, 300u);
  EXPECT_GT(static_cast<double>(inverted) / checked, 0.97) << inverted << " of " << checked;
}

TEST(SpecularChain, EveryTraceModeGivesTheSameGBuffer) {
  const auto scene = coloured_box("  chrome: {albedo: 0, mirror: 0.9}\n  glass: {albedo: 0, transmission: 1, ior: 1.5}\n",
                                  "  - {sphere: {radius: 0.3, centre: [-0.35, -0.2, 0.2]}, material: chrome}\n"
                                  "  - {sphere: {radius: 0.3, centre: [0.35, -0.2, 0.3]}, material: glass}\n");
  accel::SceneAccel accel(scene);
  const auto state = accel.update(scene->state_at(0.0));
  GBuffer reference;
  trace_eye_rays(*state, EyeRayOptions{64, 64, TraceMode::single}, 0, reference);
  for (const EyeRayOptions& options : {EyeRayOptions{64, 64, TraceMode::stream}, EyeRayOptions{64, 64, TraceMode::packet, 4},
                                       EyeRayOptions{64, 64, TraceMode::packet, 8}, EyeRayOptions{64, 64, TraceMode::packet, 16}}) {
    GBuffer g;
    trace_eye_rays(*state, options, 0, g);
    EXPECT_EQ(std::memcmp(g.albedo.data(), reference.albedo.data(), g.albedo.size() * sizeof(glm::vec3)), 0);
    EXPECT_EQ(std::memcmp(g.position.data(), reference.position.data(), g.position.size() * sizeof(glm::vec3)), 0);
    EXPECT_EQ(g.specular_bounces, reference.specular_bounces);
  }
  // Bounces off: every surface shaded as its diffuse part, as before mirrors existed.
  GBuffer flat;
  EyeRayOptions no_bounces{64, 64};
  no_bounces.specular_bounces = 0;
  trace_eye_rays(*state, no_bounces, 0, flat);
  for (std::uint8_t b : flat.specular_bounces) ASSERT_EQ(b, 0);
}

TEST(SpecularChain, PlaneMirrorContentMovesAsItsMirrorImage) {
  // A mirror on the wall x = -1 (facing +x); the camera moves sideways. A point P seen in the
  // mirror is, to the camera, its image P' = P mirrored in the plane; the motion must be P''s.
  const std::string text = R"(
materials:
  white:  {albedo: 0.6}
  red:    {albedo: [0.8, 0.1, 0.1]}
  mirror: {albedo: 0, mirror: 1}
lights:
  - {type: directional, direction: [0, -1, 0], intensity: 1}
objects:
  - {name: mirror, quad: {corners: [[-1, -1, -1], [-1, -1, 1], [-1, 1, 1], [-1, 1, -1]]}, material: mirror}
  - {name: floor,  quad: {corners: [[-1, -1, -1], [1, -1, -1], [1, -1, 1], [-1, -1, 1]]}, material: white}
  - {name: crate,  box: {min: [-0.3, -1, 0.2], max: [0.1, -0.4, 0.6]}, material: red}
camera:
  interpolation: linear
  keys:
    - {time: 0, position: [0.8, 0.2, -0.6], target: [-1, -0.4, 0.4], fov: 60}
    - {time: 1, position: [0.8, 0.2, -0.2], target: [-1, -0.4, 0.8], fov: 60}
)";
  const auto scene = scene::load_scene_from_string(text, "plane_mirror_test.yaml");
  // Frames a second apart, the camera sliding along the mirror: a step large enough that the
  // mirror image's motion and the mirror surface's differ by more than a pixel over most of it.
  const FrameClock clock{1.0, 0.0};
  accel::SceneAccel accel(scene);
  const int size = 96;
  auto g = std::make_shared<GBuffer>();
  trace_eye_rays(*accel.update(scene->state_at(clock.time_of(1))), EyeRayOptions{size, size}, 1, *g);
  const GBufferMotion motion(g, clock);
  const MotionField field = motion.toward(0);
  const scene::CameraState previous = scene->state_at(clock.time_of(0)).camera;
  const std::uint32_t mirror = object_named(*scene, "mirror");
  std::size_t checked = 0, exact = 0, differs_from_surface = 0;
  for (std::size_t i = 0; i < g->pixel_count(); ++i) {
    if (g->object_id[i] != mirror || g->specular_bounces[i] != 1) continue;
    // A reflected ray that left the (open) room ends on the mirror itself: nothing to follow.
    if (g->albedo[i] == glm::vec3(0.0f)) continue;
    const glm::vec3 p = g->position[i];
    const glm::vec3 image(-2.0f - p.x, p.y, p.z);  // mirrored in x = -1
    const glm::vec2 here(static_cast<float>(i % size) + 0.5f, static_cast<float>(i / size) + 0.5f);
    float depth = 0.0f;
    const glm::vec2 expected = previous.project(image, size, size, &depth) - here;
    ++checked;
    exact += std::hypot(field.dx[i] - expected.x, field.dy[i] - expected.y) < 0.02f ? 1 : 0;
    // The mirror's own surface point moves otherwise: the test tells the two apart.
    const float t = (-1.0f - g->camera.position.x) / g->camera.ray_direction(here.x, here.y, size, size).x;
    const glm::vec3 surface = g->camera.position + t * g->camera.ray_direction(here.x, here.y, size, size);
    const glm::vec2 surface_motion = previous.project(surface, size, size, &depth) - here;
    differs_from_surface += glm::distance(surface_motion, expected) > 1.0f ? 1 : 0;
  }
  ASSERT_GT(checked, 1000u);
  EXPECT_GT(static_cast<double>(exact) / checked, 0.999) << exact << " of " << checked;
  EXPECT_GT(static_cast<double>(differs_from_surface) / checked, 0.5);
}

}  // namespace
}  // namespace r2m::camera
