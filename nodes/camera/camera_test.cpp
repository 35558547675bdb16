#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <set>

#include <gtest/gtest.h>

#include "nodes/camera/eye_ray_tracing.h"
#include "nodes/camera/gbuffer_motion.h"
#include "tests/linear_png.h"

namespace r2m::camera {
namespace {

namespace fs = std::filesystem;

fs::path source_dir() {
  const char* dir = std::getenv("R2M_SOURCE_DIR");
  return dir ? fs::path(dir) : fs::path(__FILE__).parent_path().parent_path().parent_path();
}

// Where test images go when R2M_TEST_ARTEFACTS names a folder (for looking at, not checked).
void save_artefact(const std::string& name, int width, int height, const std::vector<glm::vec3>& rgb) {
  const char* folder = std::getenv("R2M_TEST_ARTEFACTS");
  if (!folder) return;
  fs::create_directories(folder);
  testing::write_linear_png(fs::path(folder) / (name + ".png"), width, height, rgb);
}

struct Rendered {
  std::shared_ptr<const GBuffer> gbuffer;
  std::vector<glm::vec3> image;  // flat shaded: albedo plus clamped emission
};

class Renderer {
 public:
  Renderer(std::shared_ptr<const scene::Scene> scene, int width, int height, FrameClock clock)
      : scene_(scene), accel_(scene), width_(width), height_(height), clock_(clock) {}

  Rendered frame(int index, TraceMode mode = TraceMode::packet, int packet_width = 0) {
    auto accel = accel_.update(scene_->state_at(clock_.time_of(index)));
    auto gbuffer = std::make_shared<GBuffer>();
    trace_eye_rays(*accel, EyeRayOptions{width_, height_, mode, packet_width}, index, *gbuffer);
    Rendered r;
    r.image.resize(gbuffer->pixel_count());
    for (std::size_t i = 0; i < r.image.size(); ++i)
      r.image[i] = glm::min(gbuffer->albedo[i] + gbuffer->emission[i], glm::vec3(1.0f));
    r.gbuffer = gbuffer;
    return r;
  }
  const FrameClock& clock() const { return clock_; }

 private:
  std::shared_ptr<const scene::Scene> scene_;
  accel::SceneAccel accel_;
  int width_, height_;
  FrameClock clock_;
};

glm::vec3 bilinear(const std::vector<glm::vec3>& image, int width, int height, float px, float py) {
  const float x = px - 0.5f, y = py - 0.5f;
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const float fx = x - static_cast<float>(x0), fy = y - static_cast<float>(y0);
  auto at = [&](int xi, int yi) {
    xi = std::clamp(xi, 0, width - 1);
    yi = std::clamp(yi, 0, height - 1);
    return image[static_cast<std::size_t>(yi) * width + xi];
  };
  return glm::mix(glm::mix(at(x0, y0), at(x0 + 1, y0), fx), glm::mix(at(x0, y0 + 1), at(x0 + 1, y0 + 1), fx), fy);
}

double psnr(double squared_error_sum, std::size_t samples) {
  const double mse = squared_error_sum / static_cast<double>(std::max<std::size_t>(samples, 1) * 3);
  return mse > 0.0 ? 10.0 * std::log10(1.0 / mse) : 99.0;
}

struct WarpScore {
  double warped_psnr = 0.0;
  double unwarped_psnr = 0.0;
  double valid_fraction = 0.0;
};

// Frame t predicted from the reference frame through t's motion field, on t's valid pixels.
// Bilinear resampling of the reference image (edges, checker texels) bounds the warped PSNR at
// about 30-36 dB at these sizes however exact the vectors are; the margins below are what
// exact vectors give over no motion compensation, the sub-pixel test checks exactness itself.
// `counted` (default: every pixel) restricts the score to some pixels of frame t.
WarpScore warp_score(const Rendered& current, const Rendered& reference, const FrameClock& clock,
                     const std::function<bool(std::size_t pixel)>& counted = {}) {
  const GBuffer& g = *current.gbuffer;
  GBufferMotion motion(current.gbuffer, clock);
  GBufferMotion reference_motion(reference.gbuffer, clock);
  const MotionField field = motion.toward(reference.gbuffer->frame, &reference_motion);
  double warped = 0.0, unwarped = 0.0;
  std::size_t valid = 0, pixels = 0;
  for (int y = 0; y < g.height; ++y) {
    for (int x = 0; x < g.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * g.width + x;
      if (counted && !counted(i)) continue;
      ++pixels;
      if (!field.valid[i]) continue;
      ++valid;
      const glm::vec3 predicted = bilinear(reference.image, g.width, g.height, static_cast<float>(x) + 0.5f + field.dx[i],
                                           static_cast<float>(y) + 0.5f + field.dy[i]);
      const glm::vec3 e = predicted - current.image[i];
      const glm::vec3 u = reference.image[i] - current.image[i];
      warped += glm::dot(e, e);
      unwarped += glm::dot(u, u);
    }
  }
  return {psnr(warped, valid), psnr(unwarped, valid), static_cast<double>(valid) / static_cast<double>(std::max<std::size_t>(pixels, 1))};
}

TEST(EyeRays, AllTraceModesGiveIdenticalGBuffers) {
  const auto scene = scene::load_scene(source_dir() / "scenes/cornell-box.yaml");
  Renderer renderer(scene, 72, 56, FrameClock{30.0, 0.0});  // not a multiple of 16: partial blocks
  const Rendered reference = renderer.frame(20, TraceMode::single);
  const GBuffer& a = *reference.gbuffer;
  std::size_t hits = 0;
  for (std::size_t i = 0; i < a.pixel_count(); ++i) hits += a.hit(i) ? 1 : 0;
  EXPECT_GT(hits, a.pixel_count() / 2);  // the wide image also sees past the box's sides
  auto same = [](const auto& x, const auto& y) {
    return x.size() == y.size() && std::memcmp(x.data(), y.data(), x.size() * sizeof(x[0])) == 0;
  };
  struct Mode {
    TraceMode mode;
    int width;
  };
  for (Mode mode : {Mode{TraceMode::packet, 16}, Mode{TraceMode::packet, 8}, Mode{TraceMode::packet, 4},
                    Mode{TraceMode::stream, 0}}) {
    SCOPED_TRACE(::testing::Message() << "mode " << static_cast<int>(mode.mode) << " width " << mode.width);
    const Rendered other = renderer.frame(20, mode.mode, mode.width);
    const GBuffer& b = *other.gbuffer;
    EXPECT_TRUE(same(a.object_id, b.object_id));
    EXPECT_TRUE(same(a.primitive_id, b.primitive_id));
    EXPECT_TRUE(same(a.position, b.position));
    EXPECT_TRUE(same(a.object_position, b.object_position));
    EXPECT_TRUE(same(a.shading_normal, b.shading_normal));
    EXPECT_TRUE(same(a.geometric_normal, b.geometric_normal));
    EXPECT_TRUE(same(a.albedo, b.albedo));
    EXPECT_TRUE(same(a.emission, b.emission));
    EXPECT_TRUE(same(a.view_depth, b.view_depth));
    EXPECT_TRUE(same(a.distance, b.distance));
  }
}

TEST(EyeRays, CameraComesFromTheFrameNotFromAReusedAccel) {
  // A walkthrough of a static scene reuses one AccelState for every frame (its version does not
  // change); each frame must still be traced from its own camera.
  std::string text;
  {
    std::ifstream in(source_dir() / "scenes/cornell-box-static.yaml");
    text.assign(std::istreambuf_iterator<char>(in), {});
  }
  text = text.substr(0, text.find("\ncamera:")) +
         "\ncamera:\n  keys:\n    - {time: 0, position: [0.5, 0.5, -1.44], target: [0.5, 0.48, 0], fov: 39.3}\n"
         "    - {time: 1, position: [0.3, 0.6, -1.0], target: [0.5, 0.4, 0.5], fov: 45}\n";
  const auto moving_camera = scene::load_scene_from_string(text, source_dir() / "scenes/walk.yaml");
  accel::SceneAccel accel(moving_camera);
  const auto accel_at_start = accel.update(moving_camera->state_at(0.0));
  const scene::SceneState later = moving_camera->state_at(1.0);
  ASSERT_EQ(later.geometry_version, accel_at_start->state().geometry_version);
  GBuffer reused, fresh;
  trace_eye_rays(*accel_at_start, later, EyeRayOptions{48, 48}, 30, reused);
  trace_eye_rays(*accel.update(later), EyeRayOptions{48, 48}, 30, fresh);
  EXPECT_EQ(reused.camera.position, later.camera.position);
  EXPECT_EQ(std::memcmp(reused.position.data(), fresh.position.data(), fresh.position.size() * sizeof(glm::vec3)), 0);
  EXPECT_EQ(reused.object_id, fresh.object_id);
}

TEST(EyeRays, GBufferIsConsistentWithTheCamera) {
  const auto scene = scene::load_scene(source_dir() / "scenes/cornell-box-static.yaml");
  Renderer renderer(scene, 64, 64, FrameClock{});
  const Rendered r = renderer.frame(0);
  const GBuffer& g = *r.gbuffer;
  save_artefact("cornell_static_albedo", g.width, g.height, r.image);
  std::set<std::string> seen;
  std::size_t hits = 0;
  for (int y = 0; y < g.height; ++y) {
    for (int x = 0; x < g.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * g.width + x;
      if (!g.hit(i)) continue;  // the bottom corners look past the floor's front edge
      ++hits;
      seen.insert(scene->objects[g.object_id[i]].name);
      float depth = 0.0f;
      const glm::vec2 p = g.camera.project(g.position[i], g.width, g.height, &depth);
      EXPECT_NEAR(p.x, x + 0.5f, 2e-3f);
      EXPECT_NEAR(p.y, y + 0.5f, 2e-3f);
      EXPECT_NEAR(depth, g.view_depth[i], 1e-4f * depth);
      EXPECT_NEAR(glm::distance(g.position[i], g.camera.position), g.distance[i], 1e-4f * g.distance[i]);
      // Normals face the camera.
      EXPECT_LT(glm::dot(g.geometric_normal[i], g.position[i] - g.camera.position), 0.0f);
      EXPECT_GT(glm::dot(g.shading_normal[i], g.geometric_normal[i]), 0.0f);
    }
  }
  EXPECT_GT(hits, g.pixel_count() * 90 / 100);
  // Red wall on the left, green on the right, the light at the top centre.
  const auto object_at = [&](int x, int y) -> std::string {
    const std::uint32_t id = g.object_id[static_cast<std::size_t>(y) * 64 + x];
    return id == kNoHit ? "background" : scene->objects[id].name;
  };
  EXPECT_EQ(object_at(1, 32), "red_wall");
  EXPECT_EQ(object_at(62, 32), "green_wall");
  EXPECT_TRUE(seen.count("ceiling_light"));
  EXPECT_TRUE(seen.count("rolling_ball"));
  bool light_emits = false;
  for (std::size_t i = 0; i < g.pixel_count(); ++i)
    if (g.hit(i) && scene->objects[g.object_id[i]].name == "ceiling_light") light_emits |= g.emission[i].x > 10.0f;
  EXPECT_TRUE(light_emits);
}

TEST(Motion, WarpingReproducesTheMovingObjectCornellBox) {
  const auto scene = scene::load_scene(source_dir() / "scenes/cornell-box.yaml");
  const FrameClock clock{30.0, 0.0};
  Renderer renderer(scene, 128, 128, clock);
  const Rendered previous = renderer.frame(29), current = renderer.frame(30), later = renderer.frame(33);
  save_artefact("cornell_29", 128, 128, previous.image);
  save_artefact("cornell_30", 128, 128, current.image);
  for (const Rendered* reference : {&previous, &later}) {
    SCOPED_TRACE(::testing::Message() << "reference frame " << reference->gbuffer->frame);
    const WarpScore score = warp_score(current, *reference, clock);
    std::printf("cornell frame 30 -> %d: warped %.1f dB, unwarped %.1f dB, %.1f%% valid\n", reference->gbuffer->frame,
                score.warped_psnr, score.unwarped_psnr, 100.0 * score.valid_fraction);
    EXPECT_GT(score.warped_psnr, score.unwarped_psnr + (reference == &previous ? 5.0 : 7.0));
    EXPECT_GT(score.warped_psnr, 30.0);
    EXPECT_GT(score.valid_fraction, 0.9);
  }
}

TEST(Motion, WarpingReproducesACameraWalkthrough) {
  // The static box with a camera that moves, turns and zooms between frames.
  const auto scene = scene::load_scene_from_string(R"(
materials:
  white: {albedo: 0.73}
  floor: {checker: {scale: 8, colors: [[0.8, 0.8, 0.8], [0.2, 0.25, 0.3]]}}
  wall: {noise: {scale: 5, octaves: 5, colors: [[0.3, 0.2, 0.1], [0.9, 0.8, 0.6]]}}
objects:
  - {quad: {corners: [[0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 0]]}, material: floor}
  - {quad: {corners: [[0, 0, 1], [0, 1, 1], [1, 1, 1], [1, 0, 1]]}, material: wall}
  - {quad: {corners: [[1, 0, 0], [1, 0, 1], [1, 1, 1], [1, 1, 0]]}, material: wall}
  - {quad: {corners: [[0, 0, 0], [0, 1, 0], [0, 1, 1], [0, 0, 1]]}, material: wall}
  - {box: {size: [0.2, 0.4, 0.2]}, material: white, transform: {translate: [0.5, 0.2, 0.6], rotate: {axis: [0, 1, 0], degrees: 30}}}
camera:
  interpolation: catmull_rom
  keys:
    - {time: 0, position: [0.2, 0.5, -0.8], target: [0.5, 0.3, 0.6], fov: 50}
    - {time: 1, position: [0.6, 0.45, -0.4], target: [0.45, 0.25, 0.6], fov: 45}
    - {time: 2, position: [0.8, 0.4, 0.0], target: [0.4, 0.2, 0.7], fov: 55}
lights: [{type: point, position: [0.5, 0.9, 0.5], intensity: 1}]
)",
                                                   source_dir() / "scenes/walkthrough-test.yaml");
  const FrameClock clock{30.0, 0.0};
  Renderer renderer(scene, 128, 128, clock);
  const Rendered previous = renderer.frame(20), current = renderer.frame(21), earlier = renderer.frame(18);
  save_artefact("walkthrough_20", 128, 128, previous.image);
  save_artefact("walkthrough_21", 128, 128, current.image);
  for (const Rendered* reference : {&previous, &earlier}) {
    SCOPED_TRACE(::testing::Message() << "reference frame " << reference->gbuffer->frame);
    const WarpScore score = warp_score(current, *reference, clock);
    std::printf("walkthrough frame 21 -> %d: warped %.1f dB, unwarped %.1f dB, %.1f%% valid\n",
                reference->gbuffer->frame, score.warped_psnr, score.unwarped_psnr, 100.0 * score.valid_fraction);
    EXPECT_GT(score.warped_psnr, score.unwarped_psnr + (reference == &previous ? 6.0 : 10.0));
    EXPECT_GT(score.valid_fraction, 0.8);
  }
}

// Exactness without resampling: where a valid vector lands, the reference frame's own eye ray
// saw the same surface point (same object, object-space positions within the pixel's
// footprint: the landing point is at most half a pixel diagonal from that pixel's centre).
TEST(Motion, VectorsLandOnTheSamePointInTheReferenceFrame) {
  const auto scene = scene::load_scene(source_dir() / "scenes/cornell-box.yaml");
  const FrameClock clock{30.0, 0.0};
  Renderer renderer(scene, 128, 128, clock);
  const Rendered current = renderer.frame(40), reference = renderer.frame(36);
  GBufferMotion motion(current.gbuffer, clock), reference_motion(reference.gbuffer, clock);
  const MotionField field = motion.toward(36, &reference_motion);
  const GBuffer& g = *current.gbuffer;
  const GBuffer& r = *reference.gbuffer;
  std::size_t checked = 0, close = 0;
  double max_moved = 0.0;
  for (std::size_t i = 0; i < g.pixel_count(); ++i) {
    if (!field.valid[i] || !g.hit(i)) continue;
    const float x = static_cast<float>(i % 128) + 0.5f + field.dx[i], y = static_cast<float>(i / 128) + 0.5f + field.dy[i];
    const std::size_t j = static_cast<std::size_t>(y) * 128 + static_cast<std::size_t>(x);
    if (r.object_id[j] != g.object_id[i]) continue;  // a silhouette pixel: another surface
    ++checked;
    const glm::vec3 view = glm::normalize(r.position[j] - r.camera.position);
    const float slant = std::max(std::abs(glm::dot(view, r.geometric_normal[j])), 0.2f);
    const float footprint = r.distance[j] * r.camera.pixel_spread(128) / slant;
    close += glm::distance(g.object_position[i], r.object_position[j]) <= 0.75f * footprint ? 1 : 0;
    max_moved = std::max(max_moved, static_cast<double>(std::hypot(field.dx[i], field.dy[i])));
  }
  EXPECT_GT(max_moved, 3.0);  // the ball and the camera moved by pixels, not by nothing
  ASSERT_GT(checked, g.pixel_count() * 9 / 10);
  EXPECT_GT(static_cast<double>(close) / checked, 0.999);
}

// A deforming mesh's motion is as exact as a rigid object's: on the walking figure (a skin and
// a morph target, refitted per frame) warping frame t-1 by the renderer's vectors predicts frame
// t at least as well as on the rigid objects' pixels, with warp_score's measure. Two things that
// are not the vectors are held equal: the texture (the rigid pixels compared are those wearing
// the figure's material, on the crate) and mixed bilinear taps (both are scored where the four
// taps around the landing point show the pixel's own object at its depth; silhouettes and limbs
// crossing limbs would mix surfaces whatever the vectors).
TEST(Motion, DeformingFigureWarpsAtLeastAsWellAsRigidObjects) {
  const auto scene = scene::load_scene(source_dir() / "scenes/walker.yaml");
  const FrameClock clock{30.0, 0.0};
  constexpr int kSize = 160;
  Renderer renderer(scene, kSize, kSize, clock);
  for (int frame : {12, 31, 50}) {
    SCOPED_TRACE(::testing::Message() << "frame " << frame);
    const Rendered previous = renderer.frame(frame - 1), current = renderer.frame(frame);
    save_artefact("walker_" + std::to_string(frame), kSize, kSize, current.image);
    const GBuffer& g = *current.gbuffer;
    const GBuffer& r = *previous.gbuffer;
    GBufferMotion motion(current.gbuffer, clock), previous_motion(previous.gbuffer, clock);
    const MotionField field = motion.toward(frame - 1, &previous_motion);
    const scene::SceneState previous_state = scene->state_at(clock.time_of(frame - 1));
    auto interior = [&](std::size_t i) {
      if (!field.valid[i]) return false;
      const float fx = static_cast<float>(i % kSize) + field.dx[i], fy = static_cast<float>(i / kSize) + field.dy[i];
      const int x0 = static_cast<int>(std::floor(fx)), y0 = static_cast<int>(std::floor(fy));
      const float depth = r.camera.view_depth(surface_point_at(g, i, previous_state));
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
          const int x = std::clamp(x0 + dx, 0, kSize - 1), y = std::clamp(y0 + dy, 0, kSize - 1);
          const std::size_t j = static_cast<std::size_t>(y) * kSize + x;
          if (r.object_id[j] != g.object_id[i] || std::abs(r.view_depth[j] - depth) > 0.01f * depth) return false;
        }
      return true;
    };
    std::uint32_t figure_material = 0;
    for (const scene::Object& object : scene->objects)
      if (object.deforms()) figure_material = object.mesh.triangle_materials.front();
    auto wears_figure_material = [&](std::size_t i) {
      return scene->objects[g.object_id[i]].mesh.triangle_materials[g.primitive_id[i]] == figure_material;
    };
    auto on_figure = [&](std::size_t i) { return g.hit(i) && scene->objects[g.object_id[i]].deforms(); };
    auto on_rigid = [&](std::size_t i) { return g.hit(i) && !scene->objects[g.object_id[i]].deforms(); };
    std::size_t figure_pixels = 0, rigid_pixels = 0;
    for (std::size_t i = 0; i < g.pixel_count(); ++i) {
      figure_pixels += on_figure(i) && interior(i) ? 1 : 0;
      rigid_pixels += on_rigid(i) && wears_figure_material(i) && interior(i) ? 1 : 0;
    }
    ASSERT_GT(figure_pixels, 500u);
    ASSERT_GT(rigid_pixels, 200u);
    const WarpScore figure = warp_score(current, previous, clock, [&](std::size_t i) { return on_figure(i) && interior(i); });
    const WarpScore rigid = warp_score(current, previous, clock,
                                       [&](std::size_t i) { return on_rigid(i) && wears_figure_material(i) && interior(i); });
    const WarpScore figure_all = warp_score(current, previous, clock, on_figure);
    const WarpScore rigid_all = warp_score(current, previous, clock, on_rigid);
    std::printf("walker frame %d -> %d: figure warped %.1f dB (unwarped %.1f), rigid in its material %.1f dB (unwarped "
                "%.1f); over all pixels: figure %.1f dB (%.1f%% valid), rigid %.1f dB (%.1f%% valid)\n",
                frame, frame - 1, figure.warped_psnr, figure.unwarped_psnr, rigid.warped_psnr, rigid.unwarped_psnr,
                figure_all.warped_psnr, 100.0 * figure_all.valid_fraction, rigid_all.warped_psnr,
                100.0 * rigid_all.valid_fraction);
    EXPECT_GE(figure.warped_psnr, rigid.warped_psnr);
    EXPECT_GT(figure.warped_psnr, figure.unwarped_psnr + 10.0);
    EXPECT_GT(figure_all.warped_psnr, figure_all.unwarped_psnr + 10.0);
    EXPECT_GT(figure_all.valid_fraction, 0.8);
  }
}

// Exactness on the deforming figure without resampling: where a valid vector lands on the same
// body part, the surface point taken to the reference frame's pose is the point that frame's
// own eye ray saw, within the pixel's footprint.
TEST(Motion, DeformingFigureVectorsLandOnTheSameSurfacePoint) {
  const auto scene = scene::load_scene(source_dir() / "scenes/walker.yaml");
  const FrameClock clock{30.0, 0.0};
  Renderer renderer(scene, 160, 160, clock);
  const Rendered current = renderer.frame(20), reference = renderer.frame(17);
  GBufferMotion motion(current.gbuffer, clock), reference_motion(reference.gbuffer, clock);
  const MotionField field = motion.toward(17, &reference_motion);
  const GBuffer& g = *current.gbuffer;
  const GBuffer& r = *reference.gbuffer;
  const scene::SceneState reference_state = scene->state_at(clock.time_of(17));
  // The figure's body parts: the connected pieces of its mesh (union-find over shared vertices).
  const scene::Object* figure = nullptr;
  for (const scene::Object& object : scene->objects)
    if (object.deforms()) figure = &object;
  ASSERT_NE(figure, nullptr);
  std::vector<std::uint32_t> root(figure->mesh.positions.size());
  for (std::uint32_t v = 0; v < root.size(); ++v) root[v] = v;
  const std::function<std::uint32_t(std::uint32_t)> find = [&](std::uint32_t v) {
    return root[v] == v ? v : root[v] = find(root[v]);
  };
  for (const glm::uvec3& t : figure->mesh.triangles) {
    root[find(t.y)] = find(t.x);
    root[find(t.z)] = find(t.x);
  }
  std::vector<std::uint32_t> part(figure->mesh.triangles.size());
  for (std::size_t t = 0; t < part.size(); ++t) part[t] = find(figure->mesh.triangles[t].x);
  std::size_t checked = 0, close = 0;
  double max_moved = 0.0;
  for (std::size_t i = 0; i < g.pixel_count(); ++i) {
    if (!field.valid[i] || !g.hit(i) || !scene->objects[g.object_id[i]].deforms()) continue;
    const float x = static_cast<float>(i % 160) + 0.5f + field.dx[i], y = static_cast<float>(i / 160) + 0.5f + field.dy[i];
    const std::size_t j = static_cast<std::size_t>(y) * 160 + static_cast<std::size_t>(x);
    if (r.object_id[j] != g.object_id[i]) continue;
    const glm::vec3 view = glm::normalize(r.position[j] - r.camera.position);
    const float slant = std::max(std::abs(glm::dot(view, r.geometric_normal[j])), 0.2f);
    const float footprint = r.distance[j] * r.camera.pixel_spread(160) / slant;
    const glm::vec3 point = surface_point_at(g, i, reference_state);
    // A limb that passes through another within the occlusion test's depth tolerance shows the
    // other body part there: not the same surface.
    if (part[g.primitive_id[i]] != part[r.primitive_id[j]]) continue;
    ++checked;
    close += glm::distance(point, r.position[j]) <= footprint ? 1 : 0;
    max_moved = std::max(max_moved, static_cast<double>(std::hypot(field.dx[i], field.dy[i])));
  }
  EXPECT_GT(max_moved, 5.0);  // the figure walked and swung its limbs by pixels
  ASSERT_GT(checked, 1000u);
  EXPECT_GT(static_cast<double>(close) / checked, 0.995);
}

// Numerical stability: the same box at millimetre and at kilometre scale gives finite
// G-buffers and equally exact motion.
TEST(Motion, ExtremeSceneScalesStayExact) {
  const auto original = scene::load_scene(source_dir() / "scenes/cornell-box.yaml");
  for (float scale : {1e-3f, 1e4f}) {
    SCOPED_TRACE(::testing::Message() << "scale " << scale);
    auto scaled = std::make_shared<scene::Scene>(*original);
    for (scene::Object& object : scaled->objects) {
      for (glm::vec3& p : object.mesh.positions) p *= scale;
      for (scene::TransformTrack& track : object.motion.tracks) {
        track.translation *= scale;
        for (auto& key : track.translation_keys) key.value *= scale;
      }
    }
    for (scene::CameraKey& key : scaled->camera.keys) {
      key.position *= scale;
      key.target *= scale;
    }
    scaled->index_emitters();
    const FrameClock clock{30.0, 0.0};
    Renderer renderer(scaled, 96, 96, clock);
    const Rendered previous = renderer.frame(29), current = renderer.frame(30);
    const GBuffer& g = *current.gbuffer;
    for (std::size_t i = 0; i < g.pixel_count(); ++i) {
      if (!g.hit(i)) continue;
      ASSERT_TRUE(std::isfinite(g.view_depth[i]) && std::isfinite(g.position[i].x) && std::isfinite(g.albedo[i].x) &&
                  std::isfinite(g.shading_normal[i].x))
          << "pixel " << i;
    }
    const WarpScore score = warp_score(current, previous, clock);
    EXPECT_GT(score.warped_psnr, score.unwarped_psnr + 5.0);
    EXPECT_GT(score.valid_fraction, 0.95);
  }
}

TEST(Motion, OcclusionFlagMarksTheDisoccludedStrip) {
  // Static camera: only the ball moves, so a pixel keeps its background point unless the ball
  // covered it in the reference frame.
  std::string text;
  {
    std::ifstream in(source_dir() / "scenes/cornell-box.yaml");
    text.assign(std::istreambuf_iterator<char>(in), {});
  }
  text = text.substr(0, text.find("\ncamera:")) +
         "\ncamera:\n  keys: [{time: 0, position: [0.5, 0.5, -1.44], target: [0.5, 0.48, 0], fov: 39.3}]\n";
  const auto scene = scene::load_scene_from_string(text, source_dir() / "scenes/cornell-box-fixed-camera.yaml");
  const FrameClock clock{30.0, 0.0};
  Renderer renderer(scene, 128, 128, clock);
  const Rendered previous = renderer.frame(26), current = renderer.frame(30);
  std::uint32_t ball = 0;
  for (std::uint32_t o = 0; o < scene->objects.size(); ++o)
    if (scene->objects[o].name == "rolling_ball") ball = o;
  GBufferMotion motion(current.gbuffer, clock), reference_motion(previous.gbuffer, clock);
  const MotionField field = motion.toward(26, &reference_motion);
  const MotionField unchecked = motion.toward(26);
  std::size_t strip = 0, strip_flagged = 0, stable = 0, stable_valid = 0, unchecked_strip_valid = 0;
  std::vector<glm::vec3> picture(current.image);
  for (std::size_t i = 0; i < field.valid.size(); ++i) {
    const bool ball_now = current.gbuffer->object_id[i] == ball;
    const bool ball_before = previous.gbuffer->object_id[i] == ball;
    if (!ball_now && ball_before) {
      ++strip;
      strip_flagged += field.valid[i] ? 0 : 1;
      unchecked_strip_valid += unchecked.valid[i];
    } else if (!ball_now && !ball_before) {
      ++stable;
      stable_valid += field.valid[i];
    }
    if (!field.valid[i]) picture[i] = glm::vec3(1.0f, 0.0f, 1.0f);
  }
  save_artefact("disocclusion_30_from_26", 128, 128, picture);
  ASSERT_GT(strip, 50u);  // the ball moves about 5 pixels over its 30-pixel width
  EXPECT_GT(static_cast<double>(strip_flagged) / strip, 0.97);
  EXPECT_GT(static_cast<double>(stable_valid) / stable, 0.995);
  // Without the reference frame's depths only off-screen points are flagged.
  EXPECT_EQ(unchecked_strip_valid, strip);
}

// The encoder reads only the rows toward_rows computes; they must be the whole field's, bit for
// bit, with and without the occlusion test, on a wide image that also sees past the box (sky
// pixels, moved by the camera's rotation only), with the moving ball, and for a height that the
// row step does not divide.
TEST(Motion, SampledRowsAreTheWholeFieldsRows) {
  const auto scene = scene::load_scene(source_dir() / "scenes/cornell-box.yaml");
  const FrameClock clock{30.0, 0.0};
  Renderer renderer(scene, 88, 70, clock);
  const Rendered current = renderer.frame(33), reference = renderer.frame(30);
  GBufferMotion motion(current.gbuffer, clock), reference_motion(reference.gbuffer, clock);
  std::size_t background = 0;
  for (std::size_t i = 0; i < current.gbuffer->pixel_count(); ++i) background += current.gbuffer->hit(i) ? 0 : 1;
  ASSERT_GT(background, 0u);
  SampledMotionField rows;  // one field for every request: its storage is resized and reused
  for (const MotionSource* occlusion : {static_cast<const MotionSource*>(&reference_motion),
                                        static_cast<const MotionSource*>(nullptr)}) {
    const MotionField whole = motion.toward(30, occlusion);
    for (int step : {8, 3, 1}) {
      SCOPED_TRACE(::testing::Message() << "row step " << step << (occlusion ? ", occlusion tested" : ""));
      motion.toward_rows(30, step, occlusion, rows);
      ASSERT_EQ(rows.row_step, step);
      ASSERT_EQ(rows.rows(), (70 + step - 1) / step);
      ASSERT_EQ(rows.dx.size(), static_cast<std::size_t>(88) * rows.rows());
      EXPECT_EQ(rows.frame, 33);
      EXPECT_EQ(rows.reference_frame, 30);
      std::size_t invalid = 0;
      for (int y = 0; y < 70; y += step) {
        const std::size_t from = static_cast<std::size_t>(y) * 88, to = rows.at(y, 0);
        EXPECT_EQ(std::memcmp(whole.dx.data() + from, rows.dx.data() + to, 88 * sizeof(float)), 0) << "row " << y;
        EXPECT_EQ(std::memcmp(whole.dy.data() + from, rows.dy.data() + to, 88 * sizeof(float)), 0) << "row " << y;
        EXPECT_EQ(std::memcmp(whole.valid.data() + from, rows.valid.data() + to, 88), 0) << "row " << y;
        for (int x = 0; x < 88; ++x) invalid += rows.valid[to + x] ? 0 : 1;
      }
      if (occlusion && step == 1) {
        EXPECT_GT(invalid, 0u);  // the ball uncovers the wall behind it
      }
    }
  }
  // A source that holds only whole fields answers the same rows through the fallback.
  struct WholeFieldsOnly : MotionSource {
    const GBufferMotion& inner;
    explicit WholeFieldsOnly(const GBufferMotion& m) : inner(m) {}
    int frame() const override { return inner.frame(); }
    const std::vector<float>& view_depth() const override { return inner.view_depth(); }
    MotionField toward(int reference_frame, const MotionSource* other) const override {
      return inner.toward(reference_frame, other);
    }
  };
  SampledMotionField fallback;
  WholeFieldsOnly(motion).toward_rows(30, 8, &reference_motion, fallback);
  motion.toward_rows(30, 8, &reference_motion, rows);
  EXPECT_EQ(fallback.dx, rows.dx);
  EXPECT_EQ(fallback.dy, rows.dy);
  EXPECT_EQ(fallback.valid, rows.valid);
}

// GBufferMotion computes eight pixels at a time where the CPU has the vector lanes; each must
// have the bits of the rule applied to that pixel alone with CameraState::project (here on a
// width with a remainder past the last full group of eight, and with the moving ball).
TEST(Motion, VectorLanesGiveThePerPixelBits) {
  const auto scene = scene::load_scene(source_dir() / "scenes/cornell-box.yaml");
  const FrameClock clock{30.0, 0.0};
  const int width = 90, height = 70;
  Renderer renderer(scene, width, height, clock);
  const Rendered current = renderer.frame(33), reference = renderer.frame(30);
  GBufferMotion motion(current.gbuffer, clock, 0.02f), reference_motion(reference.gbuffer, clock, 0.02f);
  const MotionField field = motion.toward(30, &reference_motion);
  const GBuffer& g = *current.gbuffer;
  const scene::SceneState state = scene->state_at(clock.time_of(30));
  const std::vector<float>& seen = reference.gbuffer->view_depth;
  std::size_t checked_moving = 0, checked_background = 0, hidden = 0;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * width + x;
      const glm::vec2 here(static_cast<float>(x) + 0.5f, static_cast<float>(y) + 0.5f);
      glm::vec3 world;
      if (!g.hit(i)) {
        world = state.camera.position + g.camera.ray_direction(here.x, here.y, width, height);
        ++checked_background;
      } else if (scene->objects[g.object_id[i]].dynamic) {
        world = glm::vec3(state.object_transforms[g.object_id[i]] * glm::vec4(g.object_position[i], 1.0f));
        ++checked_moving;
      } else {
        world = g.object_position[i];
      }
      float depth = 0.0f;
      const glm::vec2 there = state.camera.project(world, width, height, &depth);
      bool valid = depth > 0.0f;
      if (!g.hit(i)) depth = std::numeric_limits<float>::infinity();
      valid = valid && there.x >= 0.0f && there.x < width && there.y >= 0.0f && there.y < height;
      if (valid) {
        const float there_depth = seen[static_cast<std::size_t>(there.y) * width + static_cast<std::size_t>(there.x)];
        valid = std::isinf(depth) ? std::isinf(there_depth) : std::abs(there_depth - depth) <= 0.02f * depth;
        hidden += valid ? 0 : 1;
      }
      const bool finite = depth > 0.0f && std::isfinite(there.x) && std::isfinite(there.y);
      const float dx = valid || finite ? there.x - here.x : 0.0f, dy = valid || finite ? there.y - here.y : 0.0f;
      ASSERT_EQ(field.valid[i], valid ? 1 : 0) << "pixel " << x << ", " << y;
      ASSERT_EQ(std::memcmp(&field.dx[i], &dx, sizeof dx), 0) << "pixel " << x << ", " << y << ": " << field.dx[i] << " " << dx;
      ASSERT_EQ(std::memcmp(&field.dy[i], &dy, sizeof dy), 0) << "pixel " << x << ", " << y << ": " << field.dy[i] << " " << dy;
    }
  EXPECT_GT(checked_moving, 50u);
  EXPECT_GT(checked_background, 50u);
  EXPECT_GT(hidden, 0u);
}

// The vector lanes hand the pixels of moving objects to surface_point_at one by one; on a
// deforming figure (a skin and a morph target) those lanes, and the sampled rows the encoder
// reads, must still have the bits of the rule applied to each pixel alone.
TEST(Motion, DeformingFigureLanesAndRowsGiveThePerPixelBits) {
  const auto scene = scene::load_scene(source_dir() / "scenes/walker.yaml");
  const FrameClock clock{30.0, 0.0};
  const int width = 90, height = 70;
  Renderer renderer(scene, width, height, clock);
  const Rendered current = renderer.frame(31), reference = renderer.frame(28);
  GBufferMotion motion(current.gbuffer, clock, 0.02f), reference_motion(reference.gbuffer, clock, 0.02f);
  const MotionField field = motion.toward(28, &reference_motion);
  const GBuffer& g = *current.gbuffer;
  const scene::SceneState state = scene->state_at(clock.time_of(28));
  const std::vector<float>& seen = reference.gbuffer->view_depth;
  std::size_t deforming = 0;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * width + x;
      const glm::vec2 here(static_cast<float>(x) + 0.5f, static_cast<float>(y) + 0.5f);
      const glm::vec3 world = g.hit(i) ? surface_point_at(g, i, state)
                                       : state.camera.position + g.camera.ray_direction(here.x, here.y, width, height);
      if (g.hit(i) && scene->objects[g.object_id[i]].deforms()) ++deforming;
      float depth = 0.0f;
      const glm::vec2 there = state.camera.project(world, width, height, &depth);
      bool valid = depth > 0.0f;
      if (!g.hit(i)) depth = std::numeric_limits<float>::infinity();
      valid = valid && there.x >= 0.0f && there.x < width && there.y >= 0.0f && there.y < height;
      if (valid) {
        const float there_depth = seen[static_cast<std::size_t>(there.y) * width + static_cast<std::size_t>(there.x)];
        valid = std::isinf(depth) ? std::isinf(there_depth) : std::abs(there_depth - depth) <= 0.02f * depth;
      }
      const bool finite = depth > 0.0f && std::isfinite(there.x) && std::isfinite(there.y);
      const float dx = valid || finite ? there.x - here.x : 0.0f, dy = valid || finite ? there.y - here.y : 0.0f;
      ASSERT_EQ(field.valid[i], valid ? 1 : 0) << "pixel " << x << ", " << y;
      ASSERT_EQ(std::memcmp(&field.dx[i], &dx, sizeof dx), 0) << "pixel " << x << ", " << y;
      ASSERT_EQ(std::memcmp(&field.dy[i], &dy, sizeof dy), 0) << "pixel " << x << ", " << y;
    }
  EXPECT_GT(deforming, 100u);
  SampledMotionField rows;
  motion.toward_rows(28, 8, &reference_motion, rows);
  for (int y = 0; y < height; y += 8) {
    const std::size_t from = static_cast<std::size_t>(y) * width, to = rows.at(y, 0);
    EXPECT_EQ(std::memcmp(field.dx.data() + from, rows.dx.data() + to, width * sizeof(float)), 0) << "row " << y;
    EXPECT_EQ(std::memcmp(field.dy.data() + from, rows.dy.data() + to, width * sizeof(float)), 0) << "row " << y;
    EXPECT_EQ(std::memcmp(field.valid.data() + from, rows.valid.data() + to, width), 0) << "row " << y;
  }
}

TEST(Motion, OffScreenPointsAreFlagged) {
  const auto scene = scene::load_scene(source_dir() / "scenes/cornell-box.yaml");
  const FrameClock clock{30.0, 0.0};
  Renderer renderer(scene, 64, 64, clock);
  const Rendered current = renderer.frame(0);
  GBufferMotion motion(current.gbuffer, clock);
  // Toward the end of the camera move the view has shifted right and up: the left and
  // bottom edges of frame 0 leave the image.
  const MotionField field = motion.toward(59);
  std::size_t invalid = 0;
  for (std::size_t i = 0; i < field.valid.size(); ++i) {
    const float x = static_cast<float>(i % 64) + 0.5f + field.dx[i];
    const float y = static_cast<float>(i / 64) + 0.5f + field.dy[i];
    const bool inside = x >= 0.0f && x < 64.0f && y >= 0.0f && y < 64.0f;
    EXPECT_EQ(field.valid[i] != 0, inside) << "pixel " << i;
    invalid += field.valid[i] ? 0 : 1;
  }
  EXPECT_GT(invalid, 0u);
}

// The R2M_ASSETS scenes render recognisably: the camera is inside the model (nearly every ray
// hits), many materials are in view, and the albedo image has texture detail.
struct AssetRender {
  const char* scene;
  const char* probe;
  std::size_t min_materials;
  double min_hit_fraction;  // the square Cornell box leaves the sides of a 4:3 image empty
};

class AssetRenders : public ::testing::TestWithParam<AssetRender> {};

TEST_P(AssetRenders, CameraSeesTheModel) {
  const AssetRender& param = GetParam();
  bool found = false;
  for (const auto& root : scene::asset_search_path()) found |= fs::exists(root / param.probe);
  if (!found) GTEST_SKIP() << "R2M_ASSETS does not hold " << param.probe << " (set R2M_ASSETS=/work/shared/scenes)";
  const auto scene = scene::load_scene(source_dir() / "scenes" / param.scene);
  Renderer renderer(scene, 160, 120, FrameClock{30.0, 0.0});
  const bool animated = scene->camera_changes_over_time() || scene->geometry_changes_over_time();
  for (int frame : {0, 59}) {
    if (frame > 0 && !animated) break;
    const Rendered r = renderer.frame(frame);
    const GBuffer& g = *r.gbuffer;
    save_artefact(std::string(param.scene).substr(0, std::string(param.scene).find('.')) + "_" + std::to_string(frame),
                  g.width, g.height, r.image);
    std::size_t hits = 0;
    std::set<std::uint32_t> materials;
    double sum = 0.0, sum_squares = 0.0;
    for (std::size_t i = 0; i < g.pixel_count(); ++i) {
      if (!g.hit(i)) continue;
      ++hits;
      materials.insert(scene->objects[g.object_id[i]].mesh.triangle_materials[g.primitive_id[i]]);
      const double y = 0.2126 * g.albedo[i].r + 0.7152 * g.albedo[i].g + 0.0722 * g.albedo[i].b;
      sum += y;
      sum_squares += y * y;
    }
    const double mean = sum / static_cast<double>(std::max<std::size_t>(hits, 1));
    const double deviation = std::sqrt(std::max(0.0, sum_squares / static_cast<double>(std::max<std::size_t>(hits, 1)) - mean * mean));
    std::printf("%s frame %d: %.1f%% hits, %zu materials in view, albedo luminance %.3f +- %.3f\n", param.scene, frame,
                100.0 * static_cast<double>(hits) / static_cast<double>(g.pixel_count()), materials.size(), mean,
                deviation);
    EXPECT_GT(static_cast<double>(hits), param.min_hit_fraction * static_cast<double>(g.pixel_count()));
    EXPECT_GE(materials.size(), param.min_materials);
    EXPECT_GT(deviation, 0.02);
  }
}

INSTANTIATE_TEST_SUITE_P(Shared, AssetRenders,
                         ::testing::Values(AssetRender{"sponza.yaml", "sponza/sponza.obj", 6, 0.9},
                                           AssetRender{"sibenik.yaml", "sibenik/sibenik.obj", 5, 0.9},
                                           AssetRender{"conference.yaml", "conference/conference.obj", 5, 0.9},
                                           AssetRender{"cornell-original.yaml", "cornell-box/CornellBox-Original.obj", 5, 0.6}),
                         [](const auto& info) {
                           std::string name = info.param.scene;
                           name = name.substr(0, name.find('.'));
                           for (char& c : name)
                             if (c == '-') c = '_';
                           return name;
                         });

TEST(Motion, AssetWalkthroughWarpsWhenAvailable) {
  bool found = false;
  for (const auto& root : scene::asset_search_path()) found |= fs::exists(root / "sponza/sponza.obj");
  if (!found) GTEST_SKIP() << "R2M_ASSETS does not hold sponza/sponza.obj (set R2M_ASSETS=/work/shared/scenes)";
  const auto scene = scene::load_scene(source_dir() / "scenes/sponza.yaml");
  const FrameClock clock{30.0, 0.0};
  Renderer renderer(scene, 160, 120, clock);
  const Rendered previous = renderer.frame(12), current = renderer.frame(15);
  save_artefact("sponza_15", 160, 120, current.image);
  const WarpScore score = warp_score(current, previous, clock);
  std::printf("sponza frame 15 -> 12: warped %.1f dB, unwarped %.1f dB, %.1f%% valid\n", score.warped_psnr,
              score.unwarped_psnr, 100.0 * score.valid_fraction);
  EXPECT_GT(score.warped_psnr, score.unwarped_psnr + 5.0);
}

}  // namespace
}  // namespace r2m::camera
