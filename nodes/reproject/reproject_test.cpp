#include "nodes/reproject/reproject.h"

#include <gtest/gtest.h>

#include "graph/harness.h"
#include "nodes/accel/accel.h"
#include "nodes/camera/camera_payloads.h"
#include "nodes/camera/eye_ray_tracing.h"
#include "tests/test_support.h"

namespace r2m::reproject {
namespace {

struct TwoFrames {
  std::shared_ptr<camera::GBuffer> previous = std::make_shared<camera::GBuffer>();
  std::shared_ptr<camera::GBuffer> current = std::make_shared<camera::GBuffer>();
};

// Frames 20 and 21 of the default Cornell box (the camera drifts, the ball rolls).
TwoFrames render_cornell_box(int size) {
  auto scene = scene::load_scene(testing::source_dir() / "scenes" / "cornell-box.yaml");
  accel::SceneAccel scene_accel(scene);
  camera::EyeRayOptions options;
  options.width = options.height = size;
  TwoFrames frames;
  for (int f : {20, 21}) {
    auto state = scene_accel.update(scene->state_at(f / 30.0));
    camera::trace_eye_rays(*state, options, f, f == 20 ? *frames.previous : *frames.current);
  }
  return frames;
}

// A map whose value at each pixel is the object-space x of what the pixel sees: carried
// correctly, the value must match the same surface point's coordinate in the next frame.
perceptual::ThresholdMap coordinate_map(const camera::GBuffer& gbuffer) {
  perceptual::ThresholdMap map;
  map.frame = gbuffer.frame;
  map.width = gbuffer.width;
  map.height = gbuffer.height;
  map.threshold.resize(gbuffer.pixel_count());
  for (std::size_t i = 0; i < gbuffer.pixel_count(); ++i) map.threshold[i] = gbuffer.object_position[i].x + 10.0f;
  return map;
}

TEST(Reproject, CarriesValuesAlongTheExactMotion) {
  const TwoFrames frames = render_cornell_box(96);
  perceptual::ThresholdMap result;
  reproject_map(*frames.current, *frames.previous, coordinate_map(*frames.previous), {}, result);
  std::size_t valid = 0, hits = 0, close = 0;
  for (std::size_t i = 0; i < frames.current->pixel_count(); ++i) {
    if (!frames.current->hit(i)) {
      EXPECT_FALSE(result.holds(i));
      continue;
    }
    ++hits;
    if (!result.holds(i)) continue;
    ++valid;
    // Within about a pixel's footprint of the unit box at this resolution.
    if (std::abs(result.threshold[i] - (frames.current->object_position[i].x + 10.0f)) < 0.02f) ++close;
  }
  EXPECT_GT(static_cast<double>(valid) / hits, 0.9);
  EXPECT_GT(static_cast<double>(close) / valid, 0.97);
}

// On a deforming mesh the point is the same barycentric point of the same triangle in the
// previous pose: a map of each pixel's rest-pose coordinate on the walking figure is carried to
// where that point of its skin is now (moving it rigidly with the object would not).
TEST(Reproject, CarriesValuesAlongADeformingFiguresMotion) {
  auto scene = scene::load_scene(testing::source_dir() / "scenes" / "walker.yaml");
  accel::SceneAccel scene_accel(scene);
  camera::EyeRayOptions options;
  options.width = options.height = 128;
  // A fifth of a second apart, so the limbs swing well past a pixel's footprint.
  TwoFrames frames;
  for (int f : {15, 21}) {
    auto state = scene_accel.update(scene->state_at(f / 30.0));
    camera::trace_eye_rays(*state, options, f, f == 15 ? *frames.previous : *frames.current);
  }
  auto rest_x = [&](const camera::GBuffer& g, std::size_t i) {
    const scene::TriangleMesh& mesh = scene->objects[g.object_id[i]].mesh;
    const glm::uvec3 c = mesh.triangles[g.primitive_id[i]];
    const glm::vec2 b = g.barycentric[i];
    return (1.0f - b.x - b.y) * mesh.positions[c.x].x + b.x * mesh.positions[c.y].x + b.y * mesh.positions[c.z].x;
  };
  perceptual::ThresholdMap map = coordinate_map(*frames.previous);
  for (std::size_t i = 0; i < frames.previous->pixel_count(); ++i)
    if (frames.previous->hit(i) && scene->objects[frames.previous->object_id[i]].deforms())
      map.threshold[i] = rest_x(*frames.previous, i) + 10.0f;
  perceptual::ThresholdMap result;
  reproject_map(*frames.current, *frames.previous, map, {}, result);
  std::size_t figure = 0, valid = 0, close = 0;
  for (std::size_t i = 0; i < frames.current->pixel_count(); ++i) {
    if (!frames.current->hit(i) || !scene->objects[frames.current->object_id[i]].deforms()) continue;
    ++figure;
    if (!result.holds(i)) continue;
    ++valid;
    // Within about a pixel's footprint on the figure (2 cm at this resolution).
    if (std::abs(result.threshold[i] - (rest_x(*frames.current, i) + 10.0f)) < 0.03f) ++close;
  }
  ASSERT_GT(figure, 300u);
  EXPECT_GT(static_cast<double>(valid) / figure, 0.8);
  EXPECT_GT(static_cast<double>(close) / valid, 0.95);
}

TEST(Reproject, DisoccludedPixelsBesideTheMovingBallAreInvalid) {
  const TwoFrames frames = render_cornell_box(96);
  perceptual::ThresholdMap result;
  reproject_map(*frames.current, *frames.previous, coordinate_map(*frames.previous), {}, result);
  // The ball (the only dynamic object) rolls toward -x; floor pixels it uncovered this frame
  // were hidden behind it in the previous frame and must have no correspondence.
  std::uint32_t ball = camera::kNoHit;
  for (std::uint32_t o = 0; o < frames.current->scene->objects.size(); ++o)
    if (frames.current->scene->objects[o].dynamic) ball = o;
  ASSERT_NE(ball, camera::kNoHit);
  std::size_t uncovered = 0, uncovered_invalid = 0;
  for (std::size_t i = 0; i < frames.current->pixel_count(); ++i)
    if (frames.previous->object_id[i] == ball && frames.current->object_id[i] != ball && frames.current->hit(i)) {
      ++uncovered;
      uncovered_invalid += result.holds(i) ? 0 : 1;
    }
  ASSERT_GT(uncovered, 0u);
  EXPECT_GT(static_cast<double>(uncovered_invalid) / uncovered, 0.5);
}

TEST(Reproject, FrameZeroHasNoValidPixels) {
  const TwoFrames frames = render_cornell_box(32);
  graph::NodeHarness harness(reproject_descriptor());
  harness.set_input<camera::GBuffer>("gbuffer", frames.current);
  harness.set_empty_input("previous_gbuffer");
  harness.set_empty_input("previous_map");
  harness.run(0);
  auto map = harness.output<perceptual::ThresholdMap>("map");
  ASSERT_TRUE(map);
  for (std::size_t i = 0; i < map->threshold.size(); ++i) EXPECT_FALSE(map->holds(i));
  EXPECT_EQ(harness.counter("valid_fraction"), 0.0);
}

}  // namespace
}  // namespace r2m::reproject
