#include "nodes/scene/scene.h"

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <random>

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

namespace r2m::scene {
namespace {

namespace fs = std::filesystem;

fs::path source_dir() {
  const char* dir = std::getenv("R2M_SOURCE_DIR");
  return dir ? fs::path(dir) : fs::path(__FILE__).parent_path().parent_path().parent_path();
}

// A fresh folder per test for the small files the error table writes.
class TempDir {
 public:
  TempDir() {
    std::random_device seed;
    path_ = fs::temp_directory_path() / ("r2m_scene_test_" + std::to_string(seed()));
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  fs::path write(const std::string& name, const std::string& text) const {
    std::ofstream(path_ / name) << text;
    return path_ / name;
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

TEST(SceneLoad, DefaultCornellBoxIsDynamicAndTextured) {
  const auto scene = load_scene(source_dir() / "scenes/cornell-box.yaml");
  EXPECT_EQ(scene->name, "cornell-box");
  EXPECT_TRUE(scene->geometry_changes_over_time());
  EXPECT_TRUE(scene->camera_changes_over_time());
  EXPECT_FALSE(scene->lights_change_over_time());  // the light is static geometry
  ASSERT_EQ(scene->emissive_triangles.size(), 2u);
  // The ceiling light: 130 x 105 of 555 units.
  float area = 0.0f;
  for (const auto& e : scene->emissive_triangles) area += e.area;
  EXPECT_NEAR(area, (0.6180f - 0.3838f) * (0.5982f - 0.4090f), 1e-5f);
  const auto table = scene->emitters(scene->state_at(0.0));
  EXPECT_NEAR(table.total_area, area, 1e-6f);
  EXPECT_GT(table.total_power, 0.0f);
  bool has_checker = false, has_noise = false;
  for (const auto& m : scene->materials) {
    has_checker |= m.pattern == AlbedoPattern::checker;
    has_noise |= m.pattern == AlbedoPattern::noise;
  }
  EXPECT_TRUE(has_checker);
  EXPECT_TRUE(has_noise);
  int dynamic = 0;
  for (const auto& o : scene->objects) dynamic += o.dynamic ? 1 : 0;
  EXPECT_EQ(dynamic, 1);
}

TEST(SceneLoad, StaticCornellBoxChangesNothing) {
  const auto scene = load_scene(source_dir() / "scenes/cornell-box-static.yaml");
  EXPECT_FALSE(scene->geometry_changes_over_time());
  EXPECT_FALSE(scene->lights_change_over_time());
  EXPECT_FALSE(scene->camera_changes_over_time());
  EXPECT_EQ(scene->content_hash(0.0), scene->content_hash(1.3));
}

TEST(SceneState, VersionsTrackWhatChanges) {
  const auto scene = load_scene(source_dir() / "scenes/cornell-box.yaml");
  const SceneState a = scene->state_at(0.5), b = scene->state_at(0.6);
  EXPECT_NE(a.geometry_version, b.geometry_version);
  EXPECT_NE(a.camera_version, b.camera_version);
  EXPECT_EQ(a.lights_version, b.lights_version);
  EXPECT_EQ(a.version, scene->state_at(0.5).version);
  // Clamped after the last key: nothing changes any more.
  EXPECT_EQ(scene->content_hash(2.0), scene->content_hash(3.0));
}

TEST(Motion, InterpolatesKeysLinearlyAndSlerpsRotation) {
  TransformTrack track;
  track.translation_keys = {{0.0, glm::vec3(0.0f)}, {2.0, glm::vec3(2.0f, 4.0f, 0.0f)}};
  track.rotation_keys = {{0.0, glm::quat(1, 0, 0, 0)}, {2.0, glm::angleAxis(glm::radians(90.0f), glm::vec3(0, 1, 0))}};
  track.scale_keys = {{0.0, glm::vec3(1.0f)}, {2.0, glm::vec3(3.0f)}};
  const glm::mat4 m = track.at(1.0);
  // Halfway: translate (1, 2, 0), rotate 45 degrees about y, scale 2.
  const glm::vec3 p(m * glm::vec4(1.0f, 0.0f, 0.0f, 1.0f));
  const float c = 2.0f * std::cos(glm::radians(45.0f));
  EXPECT_NEAR(p.x, 1.0f + c, 1e-5f);
  EXPECT_NEAR(p.y, 2.0f, 1e-5f);
  EXPECT_NEAR(p.z, -c, 1e-5f);
  // Clamp, loop and ping-pong outside the range.
  EXPECT_NEAR(track.at(5.0)[3].x, 2.0f, 1e-6f);
  track.wrap = TimeWrap::loop;
  EXPECT_NEAR(track.at(2.5)[3].x, 0.5f, 1e-5f);
  track.wrap = TimeWrap::ping_pong;
  EXPECT_NEAR(track.at(2.5)[3].x, 1.5f, 1e-5f);
}

TEST(CameraPathTest, LinearAndCatmullRomPassThroughKeys) {
  CameraPath path;
  for (int i = 0; i < 4; ++i) {
    CameraKey key;
    key.time = i;
    key.position = glm::vec3(static_cast<float>(i * i), 0.0f, 5.0f);
    key.target = key.position + glm::vec3(0.0f, 0.0f, -1.0f);
    key.fov_degrees = 40.0f + 10.0f * static_cast<float>(i);
    path.keys.push_back(key);
  }
  for (Interpolation interpolation : {Interpolation::linear, Interpolation::catmull_rom}) {
    path.interpolation = interpolation;
    for (int i = 0; i < 4; ++i) {
      const CameraState state = path.at(static_cast<double>(i));
      EXPECT_NEAR(state.position.x, static_cast<float>(i * i), 1e-5f);
      EXPECT_NEAR(glm::degrees(state.fov_y), 40.0f + 10.0f * static_cast<float>(i), 1e-4f);
    }
  }
  path.interpolation = Interpolation::linear;
  EXPECT_NEAR(path.at(1.5).position.x, 2.5f, 1e-5f);
  // Catmull-Rom reproduces the quadratic x = t^2 between inner keys: 1.5^2 = 2.25.
  path.interpolation = Interpolation::catmull_rom;
  EXPECT_NEAR(path.at(1.5).position.x, 2.25f, 1e-4f);
}

TEST(CameraStateTest, ProjectInvertsRayDirection) {
  const CameraState camera =
      CameraState::look_at(glm::vec3(1, 2, 3), glm::vec3(0, 1, -4), glm::vec3(0, 1, 0), glm::radians(50.0f));
  const int width = 320, height = 200;
  for (glm::vec2 pixel : {glm::vec2(0.5f, 0.5f), glm::vec2(100.25f, 150.75f), glm::vec2(319.5f, 10.0f)}) {
    const glm::vec3 direction = camera.ray_direction(pixel.x, pixel.y, width, height);
    const glm::vec3 world = camera.position + 7.0f * direction;
    float depth = 0.0f;
    const glm::vec2 back = camera.project(world, width, height, &depth);
    EXPECT_NEAR(back.x, pixel.x, 1e-3f);
    EXPECT_NEAR(back.y, pixel.y, 1e-3f);
    EXPECT_NEAR(depth, 7.0f, 1e-4f);
  }
  // +y is down the image: a point above the axis lands in the upper half.
  const glm::vec2 above = camera.project(camera.position + camera.forward + 0.1f * camera.up, width, height, nullptr);
  EXPECT_LT(above.y, height / 2.0f);
}

TEST(TextureTest, BilinearWrapsAndMipLevelsAverage) {
  // 2x2: row 0 (top) black, white; row 1 white, black.
  Texture texture("t", 2, 2, {glm::vec3(0.0f), glm::vec3(1.0f), glm::vec3(1.0f), glm::vec3(0.0f)});
  EXPECT_EQ(texture.level_count(), 2);
  // Texel centres: (0.25, 0.75) is the top-left texel.
  EXPECT_NEAR(texture.sample({0.25f, 0.75f}).x, 0.0f, 1e-6f);
  EXPECT_NEAR(texture.sample({0.75f, 0.75f}).x, 1.0f, 1e-6f);
  // Wrap: u = 0 sits between the last and the first texel column.
  EXPECT_NEAR(texture.sample({0.0f, 0.75f}).x, 0.5f, 1e-6f);
  EXPECT_NEAR(texture.sample({1.25f, -0.25f}).x, 0.0f, 1e-6f);
  // A footprint as wide as the texture reads the averaged level.
  EXPECT_NEAR(texture.sample({0.25f, 0.75f}, 1.0f).x, 0.5f, 1e-6f);
}

TEST(MaterialTest, CheckerIsFilteredByFootprint) {
  Material material;
  material.pattern = AlbedoPattern::checker;
  material.albedo = glm::vec3(1.0f);
  material.pattern_scale = glm::vec2(4.0f);
  material.pattern_colors[0] = glm::vec3(0.0f);
  material.pattern_colors[1] = glm::vec3(1.0f);
  const std::vector<Texture> none;
  EXPECT_NEAR(material.albedo_at({0.1f, 0.1f}, 0.0f, none).x, 0.0f, 1e-6f);
  EXPECT_NEAR(material.albedo_at({0.3f, 0.1f}, 0.0f, none).x, 1.0f, 1e-6f);
  // A footprint covering many cells converges to the mean.
  EXPECT_NEAR(material.albedo_at({0.37f, 0.61f}, 2.0f, none).x, 0.5f, 0.02f);
  Material noise = material;
  noise.pattern = AlbedoPattern::noise;
  float lo = 1.0f, hi = 0.0f;
  for (int i = 0; i < 100; ++i) {
    const float v = noise.albedo_at({0.013f * i, 0.007f * i}, 0.0f, none).x;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  EXPECT_GT(hi - lo, 0.2f);  // it varies
  EXPECT_GE(lo, 0.0f);
  EXPECT_LE(hi, 1.0f);
}

const char* kGoodMaterials = R"(
materials:
  white: {albedo: 0.7}
camera:
  keys: [{time: 0, position: [0, 0, 5], target: [0, 0, 0]}]
)";
// Appended to a scene that must load: a scene needs a light source.
const char* kLight = "lights: [{type: point, position: [0, 0, 4], intensity: 1}]\n";

struct BadInput {
  const char* label;
  std::string scene;                                  // YAML, after the common header
  std::vector<std::pair<std::string, std::string>> files;  // extra files in the temp folder
  std::string expected_message;  // a substring of SceneError::what()
  std::string expected_file;     // the file the error names (relative to the temp folder)
  int expected_line;             // 0 = not checked
};

TEST(SceneErrors, TableOfBadInputs) {
  const std::string quad = "quad: {corners: [[0,0,0],[1,0,0],[1,1,0],[0,1,0]]}";
  const std::vector<BadInput> table = {
      {"missing mesh file", std::string(kGoodMaterials) + "objects:\n  - {mesh: nowhere.obj}\n", {},
       "mesh file 'nowhere.obj' not found", "scene.yaml", 7},
      {"missing texture", "materials:\n  tex: {texture: nowhere.png}\n" + std::string(kGoodMaterials).substr(12),
       {}, "texture file 'nowhere.png' not found", "scene.yaml", 2},
      {"missing texture in MTL",
       std::string(kGoodMaterials) + "objects:\n  - {mesh: m.obj}\n",
       {{"m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n"},
        {"m.mtl", "newmtl a\nKd 1 1 1\nmap_Kd gone.png\n"}},
       "texture file 'gone.png' not found", "", 0},
      // Longer than a file name may be: the filesystem refuses it, which is "not found", not a crash.
      {"mesh name too long for the filesystem",
       std::string(kGoodMaterials) + "objects:\n  - {mesh: " + std::string(300, 'm') + ".obj}\n", {},
       "mesh file '" + std::string(300, 'm') + ".obj' not found", "scene.yaml", 7},
      {"MTL name too long for the filesystem", std::string(kGoodMaterials) + "objects:\n  - {mesh: m.obj}\n",
       {{"m.obj", "mtllib " + std::string(300, 'l') + ".mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n"}},
       "mtllib '" + std::string(300, 'l') + ".mtl' not found", "m.obj", 1},
      {"NaN vertex", std::string(kGoodMaterials) + "objects:\n  - {mesh: m.obj}\n",
       {{"m.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n"}}, "non-finite coordinate", "m.obj", 3},
      {"infinite vertex", std::string(kGoodMaterials) + "objects:\n  - {mesh: m.obj}\n",
       {{"m.obj", "# comment\nv 0 0 0\nv 1e999 0 0\nv 0 1 0\nf 1 2 3\n"}}, "non-finite coordinate", "m.obj", 3},
      {"index out of range", std::string(kGoodMaterials) + "objects:\n  - {mesh: m.obj}\n",
       {{"m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n"}}, "index 9 out of range", "m.obj", 5},
      {"unknown material", std::string(kGoodMaterials) + "objects:\n  - {" + quad + ", material: gold}\n", {},
       "unknown material 'gold'", "scene.yaml", 7},
      {"unknown material in assignment table",
       std::string(kGoodMaterials) + "objects:\n  - {mesh: m.obj, materials: {a: silver}}\n",
       {{"m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"}}, "unknown material 'silver'", "scene.yaml", 7},
      {"camera without keyframes",
       "materials:\n  white: {albedo: 0.7}\ncamera:\n  keys: []\nobjects:\n  - {" + quad + ", material: white}\n", {},
       "camera path has no keyframes", "scene.yaml", 0},
      {"no camera at all", "materials:\n  white: {albedo: 0.7}\nobjects:\n  - {" + quad + ", material: white}\n", {},
       "camera path has no keyframes", "scene.yaml", 0},
      {"unknown top-level key", std::string(kGoodMaterials) + "objets: []\n", {}, "unknown key 'objets'",
       "scene.yaml", 6},
      {"unknown object key", std::string(kGoodMaterials) + "objects:\n  - {" + quad + ", material: white, colour: 1}\n",
       {}, "unknown key 'colour'", "scene.yaml", 7},
      {"unknown material key", "materials:\n  white: {albdo: 0.7}\n", {}, "unknown key 'albdo'", "scene.yaml", 2},
      {"malformed YAML", "materials: {white: [\n", {}, "", "scene.yaml", 0},
  };
  for (const BadInput& row : table) {
    SCOPED_TRACE(row.label);
    TempDir dir;
    for (const auto& [name, text] : row.files) dir.write(name, text);
    const fs::path scene_file = dir.write("scene.yaml", row.scene);
    try {
      load_scene(scene_file, LoadOptions{MissingTexturePolicy::error, {dir.path() / "no-assets"}});
      ADD_FAILURE() << "loaded without error";
    } catch (const SceneError& e) {
      EXPECT_NE(std::string(e.what()).find(row.expected_message), std::string::npos) << e.what();
      if (!row.expected_file.empty()) {
        EXPECT_EQ(fs::path(e.file()).filename(), row.expected_file) << e.what();
      }
      if (row.expected_line > 0) {
        EXPECT_EQ(e.line(), row.expected_line) << e.what();
      }
    }
  }
}

TEST(SceneErrors, MissingTextureCanFallBackToFlaggedMagenta) {
  TempDir dir;
  const fs::path file = dir.write(
      "scene.yaml", "materials:\n  tex: {texture: nowhere.png}\n" + std::string(kGoodMaterials).substr(12) +
                        "objects:\n  - {quad: {corners: [[0,0,0],[1,0,0],[1,1,0],[0,1,0]]}, material: tex}\n" + kLight);
  const auto scene = load_scene(file, LoadOptions{MissingTexturePolicy::magenta, {}});
  ASSERT_EQ(scene->textures.size(), 1u);
  EXPECT_TRUE(scene->textures[0].is_missing());
  EXPECT_EQ(scene->statistics.warnings.size(), 1u);
}

TEST(SceneLoad, DegenerateTrianglesAreDroppedAndCounted) {
  TempDir dir;
  dir.write("m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\nf 1 1 3\n");
  const fs::path file = dir.write("scene.yaml", std::string(kGoodMaterials) + "objects:\n  - {mesh: m.obj, material: white}\n" + kLight);
  const auto scene = load_scene(file);
  EXPECT_EQ(scene->statistics.triangles_read, 3u);
  EXPECT_EQ(scene->statistics.degenerate_dropped, 2u);
  EXPECT_EQ(scene->triangle_count(), 1u);
}

TEST(SceneLoad, ObjQuadsMaterialsRulesAndTransform) {
  TempDir dir;
  dir.write("m.mtl", "newmtl lamp\nKd 0.5 0.5 0.5\nKe 2 2 2\nnewmtl plain\nKd 0.1 0.2 0.3\n");
  dir.write("m.obj",
            "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 5 0 0\nv 6 0 0\nv 6 1 0\n"
            "usemtl lamp\nf 1 2 3 4\nusemtl plain\nf 5 6 7\n");
  const std::string text = "materials:\n  white: {albedo: 0.7}\n  red: {albedo: [1, 0, 0]}\n"
                           "camera:\n  keys: [{time: 0, position: [0, 0, 5], target: [0, 0, 0]}]\n"
                           "objects:\n  - {mesh: m.obj, transform: {translate: [0, 0, -2]},\n"
                           "     material_rules: [{box: {min: [4, -1, -1], max: [7, 2, 1]}, material: red}]}\n";
  const auto scene = load_scene(dir.write("scene2.yaml", text));
  ASSERT_EQ(scene->objects.size(), 1u);
  const Object& object = scene->objects[0];
  ASSERT_EQ(object.mesh.triangle_count(), 3u);  // the quad became two triangles
  EXPECT_FLOAT_EQ(object.mesh.positions[0].z, -2.0f);  // static placement baked in
  EXPECT_EQ(scene->materials[object.mesh.triangle_materials[0]].name, "m/lamp");
  EXPECT_EQ(scene->materials[object.mesh.triangle_materials[2]].name, "red");
  EXPECT_EQ(scene->emissive_triangles.size(), 2u);
  EXPECT_NEAR(object.mesh.normals[0].z, 1.0f, 1e-6f);  // flat normal from the winding
}

std::string base64(const std::vector<unsigned char>& bytes) {
  static const char* alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const unsigned a = bytes[i], b = i + 1 < bytes.size() ? bytes[i + 1] : 0u, c = i + 2 < bytes.size() ? bytes[i + 2] : 0u;
    const unsigned triple = (a << 16) | (b << 8) | c;
    out += alphabet[(triple >> 18) & 63];
    out += alphabet[(triple >> 12) & 63];
    out += i + 1 < bytes.size() ? alphabet[(triple >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? alphabet[triple & 63] : '=';
  }
  return out;
}

template <class T>
void append(std::vector<unsigned char>& bytes, std::initializer_list<T> values) {
  for (T v : values) {
    const auto* p = reinterpret_cast<const unsigned char*>(&v);
    bytes.insert(bytes.end(), p, p + sizeof(T));
  }
}

TEST(SceneLoad, GltfMeshNodeAnimationAndCamera) {
  // One triangle under a parent node translated by (0, 0, -5); the child node is animated from
  // x = 0 at t = 0 to x = 2 at t = 1. A camera node at (0, 1, 5) looks down its -z.
  std::vector<unsigned char> buffer;
  append<float>(buffer, {0, 0, 0, 1, 0, 0, 0, 1, 0});  // positions, 36 bytes
  append<std::uint16_t>(buffer, {0, 1, 2, 0});         // indices + padding, 8 bytes
  append<float>(buffer, {0, 1});                        // key times, 8 bytes
  append<float>(buffer, {0, 0, 0, 2, 0, 0});            // translations, 24 bytes
  const std::string gltf = R"({
  "asset": {"version": "2.0"},
  "scene": 0,
  "scenes": [{"nodes": [0, 2]}],
  "nodes": [
    {"name": "parent", "translation": [0, 0, -5], "children": [1]},
    {"name": "tri", "mesh": 0},
    {"name": "eye", "camera": 0, "translation": [0, 1, 5]}
  ],
  "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1, "aspectRatio": 1.0}}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}]}],
  "materials": [{"name": "glow", "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.4, 0.6, 1]}, "emissiveFactor": [1, 1, 1]}],
  "animations": [{"channels": [{"sampler": 0, "target": {"node": 1, "path": "translation"}}],
                  "samplers": [{"input": 2, "output": 3, "interpolation": "LINEAR"}]}],
  "buffers": [{"byteLength": 76, "uri": "data:application/octet-stream;base64,)" +
                           base64(buffer) + R"("}],
  "bufferViews": [
    {"buffer": 0, "byteOffset": 0, "byteLength": 36},
    {"buffer": 0, "byteOffset": 36, "byteLength": 6},
    {"buffer": 0, "byteOffset": 44, "byteLength": 8},
    {"buffer": 0, "byteOffset": 52, "byteLength": 24}
  ],
  "accessors": [
    {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
    {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"},
    {"bufferView": 2, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [1]},
    {"bufferView": 3, "componentType": 5126, "count": 2, "type": "VEC3"}
  ]
})";
  TempDir dir;
  dir.write("model.gltf", gltf);
  const auto scene = load_scene(dir.write("scene.yaml", "objects:\n  - {name: m, mesh: model.gltf, use_camera: true}\n"));
  ASSERT_EQ(scene->objects.size(), 1u);
  const Object& object = scene->objects[0];
  EXPECT_EQ(object.name, "m/tri");
  EXPECT_TRUE(object.dynamic);
  EXPECT_TRUE(scene->geometry_changes_over_time());
  EXPECT_TRUE(scene->lights_change_over_time());  // an emissive object moves
  const glm::vec3 corner(scene->state_at(0.5).object_transforms[0] * glm::vec4(object.mesh.positions[1], 1.0f));
  EXPECT_NEAR(corner.x, 2.0f, 1e-5f);  // 1 + 0.5 * 2
  EXPECT_NEAR(corner.z, -5.0f, 1e-5f);
  const Material& material = scene->materials[object.mesh.triangle_materials[0]];
  EXPECT_NEAR(material.albedo.y, 0.4f, 1e-6f);
  EXPECT_TRUE(material.emits());
  ASSERT_EQ(scene->emissive_triangles.size(), 1u);
  EXPECT_NEAR(scene->emissive_triangles[0].area, 0.5f, 1e-6f);
  const CameraState camera = scene->state_at(0.0).camera;
  EXPECT_NEAR(camera.position.y, 1.0f, 1e-6f);
  EXPECT_NEAR(camera.position.z, 5.0f, 1e-6f);
  EXPECT_NEAR(camera.forward.z, -1.0f, 1e-6f);
  EXPECT_NEAR(camera.fov_y, 0.8f, 1e-6f);
}

// The R2M_ASSETS scenes: counts as the SOURCE.md files state them (before dropping degenerate
// triangles) plus what the loader dropped.
struct AssetScene {
  const char* file;
  std::size_t triangles_in_file;
  const char* probe;  // a file that must exist under R2M_ASSETS
};

class AssetScenes : public ::testing::TestWithParam<AssetScene> {};

TEST_P(AssetScenes, LoadWithTheirTriangleCounts) {
  const AssetScene& param = GetParam();
  const auto search = asset_search_path();
  bool found = false;
  for (const auto& root : search) found |= fs::exists(root / param.probe);
  if (!found) GTEST_SKIP() << "R2M_ASSETS does not hold " << param.probe << " (set R2M_ASSETS=/work/shared/scenes)";
  const auto scene = load_scene(source_dir() / "scenes" / param.file);
  ASSERT_EQ(scene->statistics.mesh_files.size(), 1u);
  const MeshFileStatistics& file = scene->statistics.mesh_files[0];
  EXPECT_EQ(file.triangles_read, param.triangles_in_file);
  EXPECT_EQ(scene->triangle_count(), scene->statistics.triangles_loaded);
  EXPECT_EQ(scene->statistics.triangles_read - scene->statistics.degenerate_dropped, scene->statistics.triangles_loaded);
  std::printf("%s: %s has %zu triangles, %zu degenerate dropped, %zu loaded; scene total %zu\n", param.file,
              file.file.c_str(), file.triangles_read, file.degenerate_dropped,
              file.triangles_read - file.degenerate_dropped, scene->triangle_count());
  for (const auto& texture : scene->textures) EXPECT_FALSE(texture.is_missing()) << texture.name();
}

INSTANTIATE_TEST_SUITE_P(Shared, AssetScenes,
                         ::testing::Values(AssetScene{"sponza.yaml", 66454, "sponza/sponza.obj"},
                                           AssetScene{"sibenik.yaml", 75033, "sibenik/sibenik.obj"},
                                           AssetScene{"conference.yaml", 331179, "conference/conference.obj"},
                                           AssetScene{"cornell-original.yaml", 36, "cornell-box/CornellBox-Original.obj"}),
                         [](const auto& info) {
                           std::string name = info.param.file;
                           name = name.substr(0, name.find('.'));
                           for (char& c : name)
                             if (c == '-') c = '_';
                           return name;
                         });

}  // namespace
}  // namespace r2m::scene
