#include "nodes/accel/accel.h"

#include <cmath>
#include <limits>
#include <memory>

#include <gtest/gtest.h>

namespace r2m::accel {
namespace {

// A static floor quad at y = 0 and a unit box (dynamic) sliding along +x from x = 0 to x = 4
// over 2 s, its top at y = 1.
const char* kScene = R"(
materials:
  grey: {albedo: 0.5}
  lamp: {albedo: 0.5, emission: [3, 2, 1]}
objects:
  - name: floor
    quad: {corners: [[-10, 0, -10], [-10, 0, 10], [10, 0, 10], [10, 0, -10]]}
    material: grey
  - name: slider
    box: {min: [-0.5, 0, -0.5], max: [0.5, 1, 0.5]}
    material: lamp
    animation:
      keys:
        - {time: 0, translate: [0, 0, 0]}
        - {time: 2, translate: [4, 0, 0]}
camera:
  keys: [{time: 0, position: [0, 5, -5], target: [0, 0, 0]}]
)";

std::shared_ptr<const scene::Scene> test_scene() { return scene::load_scene_from_string(kScene, "accel_test.yaml"); }

// Casts a ray straight down at (x, z) and returns the object index hit and the hit height.
std::pair<std::uint32_t, float> probe(const AccelState& accel, float x, float z) {
  RTCHit hit;
  float t = 0.0f;
  if (!accel.intersect(glm::vec3(x, 10.0f, z), glm::vec3(0.0f, -1.0f, 0.0f), 0.0f, 100.0f, &hit, &t))
    return {std::numeric_limits<std::uint32_t>::max(), 0.0f};
  return {accel.object_of(hit), 10.0f - t};
}

class AccelModes : public ::testing::TestWithParam<UpdateMode> {};

TEST_P(AccelModes, MovedInstanceIsHitWhereExpected) {
  const auto scene = test_scene();
  SceneAccel accel(scene, AccelOptions{GetParam()});
  for (double time : {0.0, 0.5, 1.0, 2.0, 1.0, 0.0}) {
    const auto state = accel.update(scene->state_at(time));
    const float centre = static_cast<float>(2.0 * time);
    auto [object, height] = probe(*state, centre, 0.0f);
    EXPECT_EQ(object, 1u) << "time " << time;
    EXPECT_NEAR(height, 1.0f, 1e-4f);
    // Just outside the box on either side: the floor.
    EXPECT_EQ(probe(*state, centre + 0.6f, 0.0f).first, 0u);
    EXPECT_EQ(probe(*state, centre - 0.6f, 0.0f).first, 0u);
    // The hit's attributes: box top faces up, is emissive on its front face, and its object-space
    // position is where the world hit is before the slide.
    RTCHit hit;
    float t = 0.0f;
    const glm::vec3 direction(0.0f, -1.0f, 0.0f);
    ASSERT_TRUE(state->intersect(glm::vec3(centre + 0.2f, 10.0f, 0.1f), direction, 0.0f, 100.0f, &hit, &t));
    const SurfaceHit surface = state->surface(hit, direction, t, 0.0f);
    EXPECT_NEAR(surface.shading_normal.y, 1.0f, 1e-5f);
    EXPECT_NEAR(surface.geometric_normal.y, 1.0f, 1e-5f);
    EXPECT_NEAR(surface.position.x, centre + 0.2f, 1e-4f);
    EXPECT_NEAR(surface.object_position.x, 0.2f, 1e-4f);
    EXPECT_TRUE(surface.front_face);
    EXPECT_FLOAT_EQ(surface.emission.x, 3.0f);
  }
}

INSTANTIATE_TEST_SUITE_P(Update, AccelModes, ::testing::Values(UpdateMode::refit, UpdateMode::rebuild));

TEST(Accel, StatesInFlightKeepTheirOwnTransforms) {
  const auto scene = test_scene();
  SceneAccel accel(scene);
  const auto early = accel.update(scene->state_at(0.0));
  const auto late = accel.update(scene->state_at(2.0));
  // Both alive at once: two top-level scenes, each with its own instance transform.
  EXPECT_EQ(accel.top_level_count(), 2u);
  EXPECT_EQ(probe(*early, 0.0f, 0.0f).first, 1u);
  EXPECT_EQ(probe(*early, 4.0f, 0.0f).first, 0u);
  EXPECT_EQ(probe(*late, 4.0f, 0.0f).first, 1u);
  EXPECT_EQ(probe(*late, 0.0f, 0.0f).first, 0u);
}

TEST(Accel, FreedTopLevelScenesAreReused) {
  const auto scene = test_scene();
  SceneAccel accel(scene);
  for (int frame = 0; frame < 10; ++frame) {
    const auto state = accel.update(scene->state_at(frame * 0.2));
    EXPECT_EQ(probe(*state, static_cast<float>(frame * 0.4), 0.0f).first, 1u);
  }
  EXPECT_EQ(accel.top_level_count(), 1u);
}

// A quad over the floor that a morph target lifts from y = 1 to y = 3 between t = 0 and t = 1:
// its own bottom level is refitted to each pose, per top level, while the floor stays as built.
std::shared_ptr<const scene::Scene> deforming_scene() {
  auto scene = std::make_shared<scene::Scene>();
  scene->materials.push_back(scene::Material{});
  scene::Object floor;
  floor.name = "floor";
  floor.mesh.positions = {{-10, 0, -10}, {-10, 0, 10}, {10, 0, 10}, {10, 0, -10}};
  floor.mesh.normals.assign(4, glm::vec3(0, 1, 0));
  floor.mesh.uvs.assign(4, glm::vec2(0));
  floor.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  floor.mesh.triangle_materials = {0, 0};
  scene::Object lift = floor;
  lift.name = "lift";
  lift.mesh.positions = {{-1, 1, -1}, {-1, 1, 1}, {1, 1, 1}, {1, 1, -1}};
  auto deformation = std::make_shared<scene::Deformation>();
  scene::MorphTargets morph;
  morph.position_deltas = {std::vector<glm::vec3>(4, glm::vec3(0, 2, 0))};
  morph.default_weights = {0.0f};
  scene::WeightTrack weights;
  weights.times = {0.0, 1.0};
  weights.values = {0.0f, 1.0f};
  weights.count = 1;
  morph.weights = weights;
  deformation->morph = morph;
  lift.deformation = deformation;
  lift.dynamic = true;
  scene->objects = {floor, lift};
  scene->camera.keys.push_back(scene::CameraKey{});
  scene->index_emitters();
  return scene;
}

TEST_P(AccelModes, DeformingMeshFollowsItsPosePerStateAndStaticGeometryStays) {
  const auto scene = deforming_scene();
  SceneAccel accel(scene, AccelOptions{GetParam()});
  {
    const auto early = accel.update(scene->state_at(0.0));
    const auto middle = accel.update(scene->state_at(0.5));
    const auto late = accel.update(scene->state_at(1.0));
    // Three states in flight, three poses.
    const std::shared_ptr<const AccelState> states[] = {early, middle, late};
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(probe(*states[i], 0.0f, 0.0f).first, 1u);
      EXPECT_NEAR(probe(*states[i], 0.0f, 0.0f).second, 1.0f + static_cast<float>(i), 1e-5f);
      EXPECT_EQ(probe(*states[i], 5.0f, 5.0f).first, 0u);
      EXPECT_NEAR(probe(*states[i], 5.0f, 5.0f).second, 0.0f, 1e-5f);
      // The hit's attributes come from the pose: the surface is where the ray met it.
      RTCHit hit;
      float t = 0.0f;
      ASSERT_TRUE(states[i]->intersect(glm::vec3(0.3f, 10.0f, 0.2f), glm::vec3(0, -1, 0), 0.0f, 100.0f, &hit, &t));
      const SurfaceHit surface = states[i]->surface(hit, glm::vec3(0, -1, 0), t, 0.0f);
      EXPECT_NEAR(surface.position.y, 10.0f - t, 1e-5f);
      EXPECT_NEAR(surface.object_position.y, 10.0f - t, 1e-5f);
    }
  }
  // Released states free their top levels; a later pose reuses one and refits it.
  const std::size_t pool = accel.top_level_count();
  for (int frame = 0; frame < 6; ++frame) {
    const auto state = accel.update(scene->state_at(0.2 * frame));
    EXPECT_NEAR(probe(*state, -0.5f, 0.5f).second, 1.0f + 0.4f * frame, 1e-4f) << "frame " << frame;
  }
  EXPECT_EQ(accel.top_level_count(), pool);
}

// Sessions of `r2m serve` each run their own accel_update over one Scene: they must trace the
// same bottom-level BVHs (built once), with their own top levels, and a scene loaded anew
// (another Scene object) gets its own.
TEST(Accel, SceneAccelsOverOneSceneShareTheirBottomLevels) {
  const auto scene = test_scene();
  auto first = std::make_unique<SceneAccel>(scene);
  SceneAccel second(scene);
  EXPECT_TRUE(first->shares_bottom_levels_with(second));
  EXPECT_EQ(second.static_build_ms(), 0.0);
  const auto early = first->update(scene->state_at(0.0));
  const auto late = second.update(scene->state_at(2.0));
  first.reset();  // the states and the other SceneAccel keep the shared levels alive
  EXPECT_EQ(probe(*early, 0.0f, 0.0f).first, 1u);
  EXPECT_EQ(probe(*late, 4.0f, 0.0f).first, 1u);
  EXPECT_EQ(probe(*late, 0.0f, 0.0f).first, 0u);
  const auto other_scene = test_scene();
  SceneAccel third(other_scene);
  EXPECT_FALSE(third.shares_bottom_levels_with(second));
}

TEST(Accel, OcclusionSinglePacketAndStreamAgree) {
  const auto scene = test_scene();
  SceneAccel accel(scene);
  const auto state = accel.update(scene->state_at(1.0));  // box centred at x = 2
  // Horizontal shadow rays at height 0.5 from x = -3 towards +x, spread in z: those within the
  // box's depth are blocked before t_far = 10.
  RTCRay16 packet;
  int valid[16];
  RTCRay stream[16];
  bool single[16];
  for (int i = 0; i < 16; ++i) {
    const float z = -1.55f + 0.2f * static_cast<float>(i);
    valid[i] = -1;
    packet.org_x[i] = -3.0f;
    packet.org_y[i] = 0.5f;
    packet.org_z[i] = z;
    packet.dir_x[i] = 1.0f;
    packet.dir_y[i] = 0.0f;
    packet.dir_z[i] = 0.0f;
    packet.tnear[i] = 0.0f;
    packet.tfar[i] = 10.0f;
    packet.time[i] = 0.0f;
    packet.mask[i] = 0xffffffffu;
    packet.id[i] = static_cast<unsigned>(i);
    packet.flags[i] = 0;
    stream[i] = RTCRay{-3.0f, 0.5f, z, 0.0f, 1.0f, 0.0f, 0.0f, 0.0f, 10.0f, 0xffffffffu, static_cast<unsigned>(i), 0};
    single[i] = state->occluded(glm::vec3(-3.0f, 0.5f, z), glm::vec3(1.0f, 0.0f, 0.0f), 0.0f, 10.0f);
  }
  state->occluded16(valid, packet);
  state->occluded_stream(stream, 16);
  int blocked = 0;
  for (int i = 0; i < 16; ++i) {
    const float z = -1.55f + 0.2f * static_cast<float>(i);
    EXPECT_EQ(single[i], std::abs(z) < 0.5f) << "z " << z;
    EXPECT_EQ(packet.tfar[i] < 0.0f, single[i]);
    EXPECT_EQ(stream[i].tfar < 0.0f, single[i]);
    blocked += single[i] ? 1 : 0;
  }
  EXPECT_GT(blocked, 2);
  // Too short to reach the box: nothing blocks.
  EXPECT_FALSE(state->occluded(glm::vec3(-3.0f, 0.5f, 0.0f), glm::vec3(1.0f, 0.0f, 0.0f), 0.0f, 4.0f));
}

TEST(Accel, StaticSceneTracesWithoutInstances) {
  const auto scene = scene::load_scene_from_string(R"(
materials: {grey: {albedo: 0.5}}
objects:
  - {quad: {corners: [[-1, 0, -1], [-1, 0, 1], [1, 0, 1], [1, 0, -1]]}, material: grey}
  - {box: {min: [-0.2, 0, -0.2], max: [0.2, 0.4, 0.2]}, material: grey}
camera: {keys: [{position: [0, 1, -3], target: [0, 0, 0]}]}
lights: [{type: point, position: [0, 2, 0], intensity: 1}]
)",
                                                   "static.yaml");
  SceneAccel accel(scene);
  const auto a = accel.update(scene->state_at(0.0));
  const auto b = accel.update(scene->state_at(1.0));
  EXPECT_EQ(a->handle(), b->handle());
  EXPECT_EQ(accel.top_level_count(), 0u);
  auto [object, height] = probe(*a, 0.0f, 0.0f);
  EXPECT_EQ(object, 1u);
  EXPECT_NEAR(height, 0.4f, 1e-5f);
  EXPECT_EQ(probe(*a, 0.5f, 0.0f).first, 0u);
}

}  // namespace
}  // namespace r2m::accel
