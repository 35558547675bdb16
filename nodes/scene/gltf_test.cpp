// glTF as users export it, on small files the tests write (tests/gltf_builder.h): skins, morph
// targets, sparse and quantised accessors, vertex colours, texture transforms, punctual lights,
// sampler modes, required extensions, and the walking figure of scenes/walker.yaml.
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>
#include <stb_image_write.h>

#include "nodes/scene/scene.h"
#include "tests/gltf_builder.h"
#include "tests/walker_figure.h"

namespace r2m::scene {
namespace {

namespace fs = std::filesystem;
using testing::GltfBuilder;

fs::path source_dir() {
  const char* dir = std::getenv("R2M_SOURCE_DIR");
  return dir ? fs::path(dir) : fs::path(__FILE__).parent_path().parent_path().parent_path();
}

class TempDir {
 public:
  TempDir() {
    std::random_device seed;
    path_ = fs::temp_directory_path() / ("r2m_gltf_test_" + std::to_string(seed()));
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  fs::path write(const std::string& name, const std::string& text) const {
    std::ofstream(path_ / name, std::ios::binary) << text;
    return path_ / name;
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

const char* kLight = "lights: [{type: point, position: [0, 0, 4], intensity: 1}]\n";

// Loads `gltf` as the one object of a scene; `object_keys` adds keys to the object's YAML.
std::shared_ptr<const Scene> load(const GltfBuilder& gltf, const std::string& object_keys = "") {
  TempDir dir;
  dir.write("model.gltf", gltf.text());
  // A scene camera would replace the file's.
  const bool file_camera = object_keys.find("use_camera") != std::string::npos;
  // A scene needs a light source; one the file does not bring is added to the YAML.
  const bool file_lights = gltf.json.contains("extensions") && gltf.json["extensions"].contains("KHR_lights_punctual");
  return load_scene(dir.write("scene.yaml", "objects:\n  - {name: m, mesh: model.gltf" + object_keys + "}\n" +
                                                (file_camera ? "" : "camera: {keys: [{position: [0, 0, 5], target: [0, 0, 0]}]}\n") +
                                                (file_lights ? "" : std::string(kLight))));
}

std::string load_error(const GltfBuilder& gltf) {
  try {
    load(gltf);
  } catch (const SceneError& error) {
    return error.what();
  }
  return "(loaded)";
}

bool has_warning(const Scene& scene, const std::string& text) {
  for (const std::string& w : scene.statistics.warnings)
    if (w.find(text) != std::string::npos) return true;
  return false;
}

std::string warnings(const Scene& scene) {
  std::string all;
  for (const std::string& w : scene.statistics.warnings) all += w + "\n";
  return all;
}

// A quad in the z = 0 plane from (-1, -1) to (1, 1): four vertices, two triangles.
int quad_mesh(GltfBuilder& gltf, nlohmann::json extra_attributes = nlohmann::json::object(), int material = -1) {
  nlohmann::json attributes = extra_attributes;
  attributes["POSITION"] = gltf.accessor(std::vector<float>{-1, -1, 0, 1, -1, 0, 1, 1, 0, -1, 1, 0}, "VEC3");
  nlohmann::json primitive = {{"attributes", attributes},
                              {"indices", gltf.accessor(std::vector<std::uint16_t>{0, 1, 2, 0, 2, 3}, "SCALAR")}};
  if (material >= 0) primitive["material"] = material;
  return gltf.add("meshes", {{"primitives", {primitive}}});
}

// A 2x2 PNG of one colour, as a data URI.
std::string png_uri(unsigned char r, unsigned char g, unsigned char b) {
  const unsigned char pixels[12] = {r, g, b, r, g, b, r, g, b, r, g, b};
  std::vector<unsigned char> png;
  stbi_write_png_to_func(
      [](void* context, void* data, int size) {
        auto* out = static_cast<std::vector<unsigned char>*>(context);
        out->insert(out->end(), static_cast<unsigned char*>(data), static_cast<unsigned char*>(data) + size);
      },
      &png, 2, 2, 3, pixels, 6);
  return "data:image/png;base64," + GltfBuilder::base64(png);
}

int scalar_keys(GltfBuilder& gltf, const std::vector<float>& times) { return gltf.accessor(times, "SCALAR"); }

// Adds a channel (and its sampler) to the file's first animation.
void animate(GltfBuilder& gltf, int node, const std::string& path, int input, int output,
             const std::string& interpolation = "LINEAR") {
  if (!gltf.json.contains("animations"))
    gltf.add("animations", {{"channels", nlohmann::json::array()}, {"samplers", nlohmann::json::array()}});
  nlohmann::json& animation = gltf.json["animations"][0];
  nlohmann::json sampler = {{"input", input}, {"output", output}, {"interpolation", interpolation}};
  animation["samplers"].push_back(sampler);
  nlohmann::json target = {{"node", node}, {"path", path}};
  nlohmann::json channel = {{"sampler", animation["samplers"].size() - 1}, {"target", target}};
  animation["channels"].push_back(channel);
}

// Two bones up the y axis, each one unit long; the second turns about z from 0 to 90 degrees
// between t = 0 and t = 1. Vertices below y = 1 follow the first bone, above it the second.
TEST(GltfSkin, TwoBoneSkinBendsByTheStatedAngleAtTheStatedTime) {
  GltfBuilder gltf;
  std::vector<float> positions;
  std::vector<std::uint8_t> joints;
  std::vector<float> weights;
  std::vector<std::uint16_t> indices;
  for (int row = 0; row <= 4; ++row) {
    const float y = 0.5f * static_cast<float>(row);
    for (float x : {-0.1f, 0.1f}) {
      positions.insert(positions.end(), {x, y, 0.0f});
      joints.insert(joints.end(), {static_cast<std::uint8_t>(y > 1.0f ? 1 : 0), 0, 0, 0});
      weights.insert(weights.end(), {1.0f, 0.0f, 0.0f, 0.0f});
    }
    if (row < 4) {
      const auto a = static_cast<std::uint16_t>(2 * row);
      indices.insert(indices.end(), {a, static_cast<std::uint16_t>(a + 1), static_cast<std::uint16_t>(a + 3), a,
                                     static_cast<std::uint16_t>(a + 3), static_cast<std::uint16_t>(a + 2)});
    }
  }
  gltf.add("meshes", {{"primitives", {{{"attributes",
                                         {{"POSITION", gltf.accessor(positions, "VEC3")},
                                          {"JOINTS_0", gltf.accessor(joints, "VEC4")},
                                          {"WEIGHTS_0", gltf.accessor(weights, "VEC4")}}},
                                        {"indices", gltf.accessor(indices, "SCALAR")}}}}});
  gltf.node({{"name", "strip"}, {"mesh", 0}, {"skin", 0}, {"translation", {5, 5, 5}}});  // ignored: skinned
  const int root = gltf.node({{"name", "root"}, {"children", {2}}});
  gltf.node({{"name", "tip"}, {"translation", {0, 1, 0}}}, false);
  gltf.add("skins", {{"joints", {root, 2}},
                     {"inverseBindMatrices",
                      gltf.accessor(std::vector<float>{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1,
                                                       1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, -1, 0, 1},
                                    "MAT4")}});
  const float s = std::sin(glm::radians(45.0f)), c = std::cos(glm::radians(45.0f));
  animate(gltf, 2, "rotation", scalar_keys(gltf, {0, 1}),
          gltf.accessor(std::vector<float>{0, 0, 0, 1, 0, 0, s, c}, "VEC4"));
  const auto scene = load(gltf);
  ASSERT_EQ(scene->objects.size(), 1u);
  const Object& strip = scene->objects[0];
  EXPECT_TRUE(strip.deforms());
  EXPECT_TRUE(strip.dynamic);
  EXPECT_TRUE(scene->geometry_changes_over_time());
  for (double time : {0.0, 0.5, 1.0}) {
    SCOPED_TRACE(::testing::Message() << "t = " << time);
    const SceneState state = scene->state_at(time);
    const DeformedVertices* pose = state.pose(0);
    ASSERT_NE(pose, nullptr);
    const float angle = glm::radians(90.0f * static_cast<float>(time));
    // The tip's centre (0, 2) turns about the joint at (0, 1); the joint row stays.
    const glm::vec3 tip = 0.5f * (pose->positions[8] + pose->positions[9]);
    EXPECT_NEAR(tip.x, -std::sin(angle), 1e-5f);
    EXPECT_NEAR(tip.y, 1.0f + std::cos(angle), 1e-5f);
    EXPECT_NEAR(pose->positions[4].y, 1.0f, 1e-6f);
    // The second bone's direction, from its vertex rows, is the stated angle from +y.
    const glm::vec3 bone = 0.5f * (pose->positions[8] + pose->positions[9]) - 0.5f * (pose->positions[6] + pose->positions[7]);
    EXPECT_NEAR(glm::degrees(std::acos(glm::dot(glm::normalize(bone), glm::vec3(0, 1, 0)))), 90.0 * time, 1e-3);
  }
  // Equal poses, equal versions; different poses, different versions.
  EXPECT_EQ(scene->state_at(1.0).geometry_version, scene->state_at(3.0).geometry_version);
  EXPECT_NE(scene->state_at(0.25).geometry_version, scene->state_at(0.5).geometry_version);
  // The mesh's bounds cover every pose, for code that knows only mesh and transform.
  const Bounds bounds = strip.mesh.bounds();
  EXPECT_LE(bounds.min.x, -1.0f);
  EXPECT_GE(bounds.max.y, 2.0f);
}

TEST(GltfMorph, WeightHalfMovesVerticesHalfway) {
  for (bool animated : {false, true}) {
    SCOPED_TRACE(animated ? "animated weights" : "mesh weights 0.5");
    GltfBuilder gltf;
    quad_mesh(gltf);
    const int deltas = gltf.accessor(std::vector<float>{0, 0, 2, 0, 0, 2, 0, 0, 2, 0, 0, 2}, "VEC3");
    gltf.json["meshes"][0]["primitives"][0]["targets"] = {{{"POSITION", deltas}}};
    gltf.json["meshes"][0]["weights"] = {0.5};
    gltf.node({{"name", "quad"}, {"mesh", 0}});
    if (animated)
      animate(gltf, 0, "weights", scalar_keys(gltf, {0, 1}), gltf.accessor(std::vector<float>{0, 1}, "SCALAR"));
    const auto scene = load(gltf);
    const Object& quad = scene->objects[0];
    EXPECT_EQ(quad.deforms(), animated);
    const SceneState state = scene->state_at(0.5);
    const std::vector<glm::vec3>& positions = state.positions(quad, 0);
    for (const glm::vec3& p : positions) EXPECT_NEAR(p.z, 1.0f, 1e-6f);  // half of the 2-unit target
    if (animated) {
      EXPECT_NEAR(scene->state_at(0.0).positions(quad, 0)[0].z, 0.0f, 1e-6f);
      EXPECT_NEAR(scene->state_at(1.0).positions(quad, 0)[0].z, 2.0f, 1e-6f);
    }
  }
}

TEST(GltfAccessors, SparseAccessorReplacesExactlyTheListedVertices) {
  GltfBuilder gltf;
  std::vector<float> grid;
  std::vector<std::uint16_t> indices;
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 3; ++x) grid.insert(grid.end(), {static_cast<float>(x), static_cast<float>(y), 0.0f});
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 2; ++x) {
      const auto a = static_cast<std::uint16_t>(3 * y + x);
      indices.insert(indices.end(), {a, static_cast<std::uint16_t>(a + 1), static_cast<std::uint16_t>(a + 4), a,
                                     static_cast<std::uint16_t>(a + 4), static_cast<std::uint16_t>(a + 3)});
    }
  const int base_view = gltf.view(grid);
  const std::vector<std::uint16_t> raised = {1, 4, 7};
  const int positions =
      gltf.sparse_accessor(9, "VEC3", raised, {1, 0, 0.5f, 1, 1, 0.5f, 1, 2, 0.5f}, base_view);
  gltf.json["accessors"][positions]["min"] = {0, 0, 0};
  gltf.json["accessors"][positions]["max"] = {2, 2, 0.5};
  gltf.add("meshes", {{"primitives", {{{"attributes", {{"POSITION", positions}}},
                                        {"indices", gltf.accessor(indices, "SCALAR")}}}}});
  gltf.node({{"name", "grid"}, {"mesh", 0}});
  const auto scene = load(gltf);
  const std::vector<glm::vec3>& p = scene->objects[0].mesh.positions;
  ASSERT_EQ(p.size(), 9u);
  for (std::size_t v = 0; v < 9; ++v) {
    const bool listed = v == 1 || v == 4 || v == 7;
    EXPECT_EQ(p[v].z, listed ? 0.5f : 0.0f) << "vertex " << v;
    EXPECT_EQ(p[v].x, static_cast<float>(v % 3)) << "vertex " << v;
    EXPECT_EQ(p[v].y, static_cast<float>(v / 3)) << "vertex " << v;
  }
}

TEST(GltfAccessors, QuantisedPositionsNormalisedColoursTexcoord1AndTextureTransform) {
  GltfBuilder gltf;
  gltf.json["extensionsUsed"] = {"KHR_mesh_quantization", "KHR_texture_transform"};
  gltf.json["extensionsRequired"] = {"KHR_mesh_quantization"};
  // Positions as 16-bit integers scaled down by the node (KHR_mesh_quantization's usual form).
  const int positions = gltf.accessor(std::vector<std::int16_t>{-100, -100, 0, 100, -100, 0, 100, 100, 0, -100, 100, 0}, "VEC3");
  const int colors = gltf.accessor(std::vector<std::uint8_t>{255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 255, 255, 255, 255}, "VEC4", true);
  const int uv0 = gltf.accessor(std::vector<float>{0, 0, 0, 0, 0, 0, 0, 0}, "VEC2");
  const int uv1 = gltf.accessor(std::vector<std::uint16_t>{0, 0, 65535, 0, 65535, 65535, 0, 65535}, "VEC2", true);
  gltf.add("images", {{"uri", png_uri(200, 100, 50)}});
  gltf.add("samplers", {{"wrapS", 33071}, {"wrapT", 10497}});
  gltf.add("textures", {{"source", 0}, {"sampler", 0}});
  nlohmann::json transform = {{"offset", {0.5, 0.25}}, {"scale", {0.5, 0.5}}};
  nlohmann::json texture = {{"index", 0}, {"texCoord", 1}};
  texture["extensions"]["KHR_texture_transform"] = transform;
  nlohmann::json material = {{"name", "painted"}};
  material["pbrMetallicRoughness"]["baseColorTexture"] = texture;
  gltf.add("materials", material);
  quad_mesh(gltf, {{"COLOR_0", colors}, {"TEXCOORD_0", uv0}, {"TEXCOORD_1", uv1}}, 0);
  gltf.json["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = positions;
  gltf.node({{"name", "quad"}, {"mesh", 0}, {"scale", {0.01, 0.01, 0.01}}});
  const auto scene = load(gltf);
  const TriangleMesh& mesh = scene->objects[0].mesh;
  ASSERT_EQ(mesh.positions.size(), 4u);
  EXPECT_NEAR(mesh.positions[2].x, 1.0f, 1e-6f);
  EXPECT_NEAR(mesh.positions[2].y, 1.0f, 1e-6f);
  ASSERT_EQ(mesh.colors.size(), 4u);
  EXPECT_EQ(mesh.colors[0], glm::vec3(1, 0, 0));
  EXPECT_EQ(mesh.colors[1], glm::vec3(0, 1, 0));
  // TEXCOORD_1 (the set the texture names), scaled by 0.5 and offset by (0.5, 0.25) in glTF's
  // UV space, then flipped to v up.
  EXPECT_NEAR(mesh.uvs[2].x, 1.0f, 1e-4f);
  EXPECT_NEAR(mesh.uvs[2].y, 1.0f - 0.75f, 1e-4f);
  EXPECT_NEAR(mesh.uvs[0].x, 0.5f, 1e-6f);
  EXPECT_NEAR(mesh.uvs[0].y, 0.75f, 1e-6f);
  // The clamping sampler is read as repeating, and says so with the material's name.
  EXPECT_TRUE(has_warning(*scene, "CLAMP_TO_EDGE")) << warnings(*scene);
  EXPECT_TRUE(has_warning(*scene, "'painted'")) << warnings(*scene);
  EXPECT_TRUE(has_warning(*scene, "vertex alpha")) << warnings(*scene);
}

TEST(GltfAccessors, TextureTransformRotationTurnsUvsCounterClockwise) {
  GltfBuilder gltf;
  gltf.add("images", {{"uri", png_uri(200, 100, 50)}});
  gltf.add("textures", {{"source", 0}});
  nlohmann::json texture = {{"index", 0}};
  texture["extensions"]["KHR_texture_transform"]["rotation"] = 1.5707963;
  nlohmann::json material;
  material["pbrMetallicRoughness"]["baseColorTexture"] = texture;
  gltf.add("materials", material);
  quad_mesh(gltf, {{"TEXCOORD_0", gltf.accessor(std::vector<float>{1, 0, 1, 0, 1, 0, 1, 0}, "VEC2")}}, 0);
  gltf.node({{"mesh", 0}});
  const auto scene = load(gltf);
  // (1, 0) turned by 90 degrees as viewers do (u' = cos u + sin v, v' = -sin u + cos v): (0, -1),
  // flipped to v up: (0, 2).
  EXPECT_NEAR(scene->objects[0].mesh.uvs[0].x, 0.0f, 1e-5f);
  EXPECT_NEAR(scene->objects[0].mesh.uvs[0].y, 2.0f, 1e-5f);
}

TEST(GltfAnimation, StepHoldsAndCubicSplineFollowsItsHermiteCurve) {
  GltfBuilder gltf;
  quad_mesh(gltf);
  gltf.node({{"name", "stepped"}, {"mesh", 0}});
  gltf.node({{"name", "curved"}, {"mesh", 0}});
  const int times = scalar_keys(gltf, {0, 1, 2});
  // CUBICSPLINE: (in-tangent, value, out-tangent) per key, here along x.
  const std::vector<float> cubic = {0, 0, 0, 0, 0, 0, 3, 0, 0,    // key 0: value 0, out-tangent 3
                                    -1, 0, 0, 1, 0, 0, 2, 0, 0,   // key 1: in -1, value 1, out 2
                                    0, 0, 0, 4, 0, 0, 0, 0, 0};   // key 2: in 0, value 4
  animate(gltf, 0, "translation", times, gltf.accessor(std::vector<float>{0, 0, 0, 1, 0, 0, 3, 0, 0}, "VEC3"), "STEP");
  animate(gltf, 1, "translation", times, gltf.accessor(cubic, "VEC3"), "CUBICSPLINE");
  const auto scene = load(gltf);
  ASSERT_EQ(scene->objects.size(), 2u);
  auto x_at = [&](std::size_t object, double time) { return scene->state_at(time).object_transforms[object][3].x; };
  EXPECT_EQ(x_at(0, 0.0), 0.0f);
  EXPECT_EQ(x_at(0, 0.999), 0.0f);
  EXPECT_EQ(x_at(0, 1.0), 1.0f);
  EXPECT_EQ(x_at(0, 1.7), 1.0f);
  EXPECT_EQ(x_at(0, 2.0), 3.0f);
  auto hermite = [](float p0, float m0, float p1, float m1, float s) {
    const float s2 = s * s, s3 = s2 * s;
    return (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1;
  };
  for (double time : {0.0, 0.25, 0.5, 0.9, 1.0, 1.3, 1.75, 2.0}) {
    const float expected = time <= 1.0 ? hermite(0, 3, 1, -1, static_cast<float>(time))
                                       : hermite(1, 2, 4, 0, static_cast<float>(time - 1.0));
    EXPECT_NEAR(x_at(1, time), expected, 1e-5f) << "t = " << time;
  }
  EXPECT_GT(x_at(1, 0.5), 0.5f + 0.2f);  // not the straight line between the keys
}

TEST(GltfAnimation, WrapLoopRepeatsTheFileAnimationAndClampHolds) {
  GltfBuilder gltf;
  quad_mesh(gltf);
  gltf.node({{"name", "slider"}, {"mesh", 0}});
  animate(gltf, 0, "translation", scalar_keys(gltf, {0, 1}), gltf.accessor(std::vector<float>{0, 0, 0, 2, 0, 0}, "VEC3"));
  const auto looped = load(gltf, ", wrap: loop");
  const auto clamped = load(gltf);
  EXPECT_NEAR(looped->state_at(1.25).object_transforms[0][3].x, 0.5f, 1e-5f);
  EXPECT_NEAR(looped->state_at(2.5).object_transforms[0][3].x, 1.0f, 1e-5f);
  EXPECT_NEAR(clamped->state_at(1.25).object_transforms[0][3].x, 2.0f, 1e-5f);
  try {
    TempDir dir;
    load_scene(dir.write("scene.yaml", "objects:\n  - {name: b, box: {size: 1}, material: m, wrap: loop}\n"
                                       "materials: {m: {albedo: 1}}\ncamera: {keys: [{position: [0, 0, 5], target: [0, 0, 0]}]}\n" +
                                       std::string(kLight)));
    ADD_FAILURE() << "wrap on a box loaded";
  } catch (const SceneError& error) {
    EXPECT_NE(std::string(error.what()).find("glTF file's own animations"), std::string::npos) << error.what();
  }
}

TEST(GltfLights, PunctualLightsWithNodeTransformsAndUnits) {
  GltfBuilder gltf;
  gltf.json["extensionsUsed"] = {"KHR_lights_punctual"};
  gltf.json["extensions"]["KHR_lights_punctual"]["lights"] = {
      {{"name", "bulb"}, {"type", "point"}, {"color", {1.0, 0.5, 0.25}}, {"intensity", 683.0}},
      {{"name", "cone"}, {"type", "spot"}, {"intensity", 1366.0}, {"spot", {{"innerConeAngle", 0.2}, {"outerConeAngle", 0.4}}}},
      {{"name", "sun"}, {"type", "directional"}, {"intensity", 6830.0}, {"range", 5.0}}};
  quad_mesh(gltf);
  gltf.node({{"mesh", 0}});
  const int parent = gltf.node({{"name", "rig"}, {"translation", {0, 2, 0}}, {"children", {2, 3, 4}}});
  (void)parent;
  gltf.node({{"name", "bulb_node"}, {"translation", {1, 0, 0}}, {"extensions", {{"KHR_lights_punctual", {{"light", 0}}}}}}, false);
  // A quarter turn about x points the spot's -z straight down.
  const float h = std::sqrt(0.5f);
  gltf.node({{"name", "spot_node"}, {"rotation", {-h, 0, 0, h}}, {"extensions", {{"KHR_lights_punctual", {{"light", 1}}}}}}, false);
  gltf.node({{"name", "sun_node"}, {"extensions", {{"KHR_lights_punctual", {{"light", 2}}}}}}, false);
  const auto scene = load(gltf);
  ASSERT_EQ(scene->lights.size(), 3u);
  const SceneState state = scene->state_at(0.0);
  EXPECT_EQ(scene->lights[0].name, "m/bulb_node");
  EXPECT_EQ(scene->lights[0].type, LightType::point);
  EXPECT_NEAR(state.lights[0].position.x, 1.0f, 1e-6f);
  EXPECT_NEAR(state.lights[0].position.y, 2.0f, 1e-6f);
  // 683 cd is 1 W/sr: candela and lux are divided by 683 lm/W.
  EXPECT_NEAR(state.lights[0].intensity.r, 1.0f, 1e-6f);
  EXPECT_NEAR(state.lights[0].intensity.g, 0.5f, 1e-6f);
  EXPECT_EQ(scene->lights[1].type, LightType::spot);
  EXPECT_NEAR(state.lights[1].direction.y, -1.0f, 1e-5f);
  EXPECT_NEAR(state.lights[1].intensity.r, 2.0f, 1e-6f);
  EXPECT_NEAR(state.lights[1].cos_inner, std::cos(0.2f), 1e-6f);
  EXPECT_NEAR(state.lights[1].cos_outer, std::cos(0.4f), 1e-6f);
  EXPECT_EQ(scene->lights[2].type, LightType::directional);
  EXPECT_NEAR(state.lights[2].direction.z, -1.0f, 1e-6f);
  EXPECT_NEAR(state.lights[2].intensity.b, 10.0f, 1e-5f);
  EXPECT_FALSE(has_warning(*scene, "range")) << warnings(*scene);  // a directional light's range means nothing
}

TEST(GltfMaterials, EmissiveStrengthScalesTheEmissiveFactor) {
  GltfBuilder gltf;
  gltf.add("materials", {{"emissiveFactor", {1.0, 0.5, 0.0}},
                         {"extensions", {{"KHR_materials_emissive_strength", {{"emissiveStrength", 8.0}}}}}});
  quad_mesh(gltf, nlohmann::json::object(), 0);
  gltf.node({{"mesh", 0}});
  const auto scene = load(gltf);
  const Material& material = scene->materials[scene->objects[0].mesh.triangle_materials[0]];
  EXPECT_EQ(material.emission, glm::vec3(8.0f, 4.0f, 0.0f));
}

TEST(GltfHonesty, UnknownRequiredExtensionsAreRefusedByName) {
  GltfBuilder gltf;
  quad_mesh(gltf);
  gltf.node({{"mesh", 0}});
  gltf.json["extensionsUsed"] = {"KHR_draco_mesh_compression", "EXT_made_up"};
  gltf.json["extensionsRequired"] = {"KHR_draco_mesh_compression", "EXT_made_up"};
  const std::string error = load_error(gltf);
  EXPECT_NE(error.find("model.gltf"), std::string::npos) << error;
  EXPECT_NE(error.find("'KHR_draco_mesh_compression'"), std::string::npos) << error;
  EXPECT_NE(error.find("'EXT_made_up'"), std::string::npos) << error;
}

// A binary glTF: its JSON chunk is what the required extensions are read from.
TEST(GltfHonesty, BinaryFilesLoadAndTheirRequiredExtensionsAreChecked) {
  auto glb = [](const GltfBuilder& gltf) {
    std::string json = gltf.text();
    while (json.size() % 4) json += ' ';
    std::string out = "glTF";
    auto u32 = [&](std::uint32_t v) { out.append(reinterpret_cast<const char*>(&v), 4); };
    u32(2);
    u32(static_cast<std::uint32_t>(12 + 8 + json.size()));
    u32(static_cast<std::uint32_t>(json.size()));
    u32(0x4E4F534Au);  // "JSON"
    return out + json;
  };
  GltfBuilder gltf;
  quad_mesh(gltf);
  gltf.node({{"name", "quad"}, {"mesh", 0}});
  TempDir dir;
  dir.write("model.glb", glb(gltf));
  const auto scene = load_scene(dir.write("scene.yaml", "objects:\n  - {name: m, mesh: model.glb}\n"
                                                        "camera: {keys: [{position: [0, 0, 5], target: [0, 0, 0]}]}\n" +
                                                        std::string(kLight)));
  EXPECT_EQ(scene->triangle_count(), 2u);
  gltf.json["extensionsRequired"] = {"EXT_meshopt_compression"};
  dir.write("model.glb", glb(gltf));
  try {
    load_scene(dir.path() / "scene.yaml");
    ADD_FAILURE() << "loaded";
  } catch (const SceneError& error) {
    EXPECT_NE(std::string(error.what()).find("'EXT_meshopt_compression'"), std::string::npos) << error.what();
  }
}

TEST(GltfHonesty, IgnoredExtensionsAndFeaturesAreWarnedWithFileAndObject) {
  GltfBuilder gltf;
  quad_mesh(gltf);
  gltf.json["extensionsUsed"] = {"KHR_materials_clearcoat", "KHR_lights_punctual"};
  gltf.node({{"name", "quad"}, {"mesh", 0}});
  gltf.add("cameras", {{"name", "plan"}, {"type", "orthographic"}, {"orthographic", {{"xmag", 1}, {"ymag", 1}, {"znear", 0.1}, {"zfar", 10}}}});
  gltf.add("cameras", {{"name", "eye"}, {"type", "perspective"}, {"perspective", {{"yfov", 0.7}, {"znear", 0.1}}}});
  gltf.node({{"name", "plan_node"}, {"camera", 0}, {"translation", {0, 5, 0}}});
  gltf.node({{"name", "eye_node"}, {"camera", 1}, {"translation", {0, 0, 4}}});
  gltf.add("meshes", {{"primitives", {{{"attributes", {{"POSITION", gltf.accessor(std::vector<float>{0, 0, 0, 1, 0, 0}, "VEC3")}}},
                                        {"mode", 1}}}}});
  gltf.node({{"name", "wire"}, {"mesh", 1}});
  // Weights for a mesh without morph targets drive nothing.
  animate(gltf, 0, "weights", scalar_keys(gltf, {0, 1}), gltf.accessor(std::vector<float>{0, 1}, "SCALAR"));
  const auto scene = load(gltf, ", use_camera: true");
  const std::string all = warnings(*scene);
  EXPECT_TRUE(has_warning(*scene, "model.gltf")) << all;
  EXPECT_TRUE(has_warning(*scene, "'KHR_materials_clearcoat'")) << all;
  EXPECT_FALSE(has_warning(*scene, "'KHR_lights_punctual'")) << all;
  EXPECT_TRUE(has_warning(*scene, "orthographic")) << all;
  EXPECT_TRUE(has_warning(*scene, "'plan'")) << all;
  EXPECT_TRUE(has_warning(*scene, "node 'wire'")) << all;
  EXPECT_TRUE(has_warning(*scene, "weights animations of nodes without morph targets: node 'quad'")) << all;
  EXPECT_NEAR(scene->state_at(0.0).camera.position.z, 4.0f, 1e-6f);  // the perspective one
}

TEST(GltfHonesty, EveryProblemOfAFileIsInItsOneError) {
  GltfBuilder gltf;
  quad_mesh(gltf);
  // A skinned node whose mesh has no JOINTS_0, and a node naming a mesh that is not there.
  gltf.node({{"name", "first"}, {"mesh", 0}, {"skin", 0}});
  gltf.node({{"name", "second"}, {"mesh", 7}});
  gltf.add("skins", {{"joints", {0}}});
  const std::string error = load_error(gltf);
  EXPECT_NE(error.find("2 problems"), std::string::npos) << error;
  EXPECT_NE(error.find("node 'first'"), std::string::npos) << error;
  EXPECT_NE(error.find("node 'second'"), std::string::npos) << error;
}

TEST(GltfWalker, CommittedFigureIsWhatTheGeneratorWrites) {
  std::ifstream in(source_dir() / "scenes/walker/walker.gltf", std::ios::binary);
  std::stringstream committed;
  committed << in.rdbuf();
  EXPECT_TRUE(committed.str() == testing::walker_gltf())
      << "scenes/walker/walker.gltf is stale: build/tests/write_walker scenes/walker/walker.gltf";
}

TEST(GltfWalker, SceneHasOneDeformingFigureThatWalksAndBreathes) {
  const auto scene = load_scene(source_dir() / "scenes/walker.yaml");
  const Object* figure = nullptr;
  for (const Object& object : scene->objects)
    if (object.deforms()) {
      EXPECT_EQ(figure, nullptr) << "two deforming objects";
      figure = &object;
    }
  ASSERT_NE(figure, nullptr);
  EXPECT_TRUE(figure->deformation->skin.has_value());
  EXPECT_TRUE(figure->deformation->morph.has_value());
  EXPECT_TRUE(scene->statistics.warnings.empty()) << warnings(*scene);
  // The walk cycle loops every second: the pose at t and t + 1 is the same.
  const std::uint32_t index = static_cast<std::uint32_t>(figure - scene->objects.data());
  const SceneState a = scene->state_at(0.3), b = scene->state_at(1.3);
  const auto& pa = a.positions(*figure, index);
  const auto& pb = b.positions(*figure, index);
  for (std::size_t v = 0; v < pa.size(); v += 97) EXPECT_NEAR(glm::distance(pa[v], pb[v]), 0.0f, 1e-4f);
  // Every pose lies in the mesh's pose bounds.
  const Bounds bounds = figure->mesh.bounds();
  for (double t = 0.0; t < 1.0; t += 0.037) {
    const SceneState state = scene->state_at(t);
    for (const glm::vec3& p : state.positions(*figure, index)) {
      EXPECT_TRUE(glm::all(glm::greaterThanEqual(p, bounds.min)) && glm::all(glm::lessThanEqual(p, bounds.max)));
    }
  }
}

}  // namespace
}  // namespace r2m::scene
