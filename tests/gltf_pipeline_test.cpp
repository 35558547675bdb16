// glTF files through the real program: what the file says reaches the displayed frame (vertex
// colours, the file's own lights), and a file the loader cannot read faithfully is refused with
// the name of what it lacks (exit code 2).
#include <gtest/gtest.h>

#include <optional>

#include "app/compare/image_files.h"
#include "tests/gltf_builder.h"
#include "tests/test_support.h"

namespace r2m {
namespace {

using testing::GltfBuilder;
using testing::run_r2m;
using testing::TemporaryFolder;

// Direct light only, one 64x64 frame, the frame saved as PNG.
constexpr const char* kPipeline = R"(pipeline: gltf-test
scene: scene.yaml
frames: 1
fps: 30
resolution: [64, 64]
nodes:
  scene:  {type: scene_source}
  accel:  {type: accel_update}
  eye:    {type: eye_rays}
  direct: {type: direct_light}
  frame:  {type: tonemap}
  encode: {type: mpeg_encode}
  out:    {type: mux, path: video.mpg}
edges:
  - scene -> accel
  - accel -> eye, direct
  - scene -> eye
  - eye.gbuffer -> direct
  - direct -> frame.direct
  - frame -> encode.frame
  - eye.motion -> encode.motion
  - encode.stream -> out
)";

struct Image {
  int width = 0, height = 0;
  std::vector<unsigned char> rgb;
  const unsigned char* at(int x, int y) const { return &rgb[3 * (static_cast<std::size_t>(y) * width + x)]; }
};

// Writes the glTF, a scene of it (`scene_tail` adds lights), and renders frame 0.
Image render(const TemporaryFolder& folder, const GltfBuilder& gltf, const std::string& scene_tail,
             testing::CommandResult* result_out = nullptr) {
  gltf.write(folder.path() / "model.gltf");
  std::ofstream(folder.path() / "scene.yaml") << "objects:\n  - {name: m, mesh: model.gltf}\n"
                                              << "camera: {keys: [{position: [0, 0, 3], target: [0, 0, 0], fov: 60}]}\n"
                                              << scene_tail;
  std::ofstream(folder.path() / "pipeline.yaml") << kPipeline;
  const testing::CommandResult result = run_r2m("run '" + (folder.path() / "pipeline.yaml").string() +
                                                "' --quiet --save-frames --out '" + (folder.path() / "out").string() + "'");
  if (result_out) *result_out = result;
  Image image;
  const std::optional<app::RgbImage> frame = app::read_png(folder.path() / "out/frames/0000.png");
  if (!frame) {
    ADD_FAILURE() << "no frame: " << result.output;
    return image;
  }
  image.width = frame->width;
  image.height = frame->height;
  image.rgb = frame->pixels;
  return image;
}

// A square of side 2 facing +z at z = 0, white, with `extra` attributes.
void square(GltfBuilder& gltf, nlohmann::json extra = nlohmann::json::object()) {
  extra["POSITION"] = gltf.accessor(std::vector<float>{-1, -1, 0, 1, -1, 0, 1, 1, 0, -1, 1, 0}, "VEC3");
  extra["NORMAL"] = gltf.accessor(std::vector<float>{0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1}, "VEC3");
  gltf.add("materials", {{"pbrMetallicRoughness", {{"baseColorFactor", {1, 1, 1, 1}}}}});
  nlohmann::json primitive = {{"attributes", extra}, {"material", 0}};
  primitive["indices"] = gltf.accessor(std::vector<std::uint16_t>{0, 1, 2, 0, 2, 3}, "SCALAR");
  nlohmann::json mesh;
  mesh["primitives"].push_back(primitive);
  gltf.add("meshes", mesh);
  gltf.node({{"name", "square"}, {"mesh", 0}});
}

TEST(GltfPipeline, VertexColoursReachTheImage) {
  TemporaryFolder folder;
  GltfBuilder gltf;
  // Left edge red, right edge blue (linear RGB), interpolated across.
  square(gltf, {{"COLOR_0", gltf.accessor(std::vector<float>{1, 0, 0, 0, 0, 1, 0, 0, 1, 1, 0, 0}, "VEC3")}});
  const Image image = render(folder, gltf, "lights: [{type: directional, direction: [0, 0, -1], intensity: 2}]\n");
  ASSERT_EQ(image.width, 64);
  const unsigned char* left = image.at(22, 32);
  const unsigned char* right = image.at(42, 32);
  EXPECT_GT(left[0], left[2] + 40) << "left pixel " << int(left[0]) << " " << int(left[1]) << " " << int(left[2]);
  EXPECT_GT(right[2], right[0] + 40) << "right pixel " << int(right[0]) << " " << int(right[1]) << " " << int(right[2]);
  EXPECT_LT(left[1], 30);  // no green anywhere
}

TEST(GltfPipeline, PunctualSpotLightsOnlyItsCone) {
  TemporaryFolder folder;
  GltfBuilder gltf;
  gltf.json["extensionsUsed"] = {"KHR_lights_punctual"};
  gltf.json["extensions"]["KHR_lights_punctual"]["lights"] = {
      {{"type", "spot"}, {"intensity", 2000.0}, {"spot", {{"innerConeAngle", 0.15}, {"outerConeAngle", 0.2}}}}};
  nlohmann::json light_reference;
  light_reference["KHR_lights_punctual"]["light"] = 0;
  square(gltf);
  // Two units in front of the square, shining at it down its -z: the cone's edge is a circle
  // of radius 2 tan(0.2) = 0.41 (0.3 of the fully lit core at 2 tan(0.15)).
  gltf.node({{"name", "spot"}, {"translation", {0, 0, 2}}, {"extensions", light_reference}});
  const Image image = render(folder, gltf, "");  // no light in the scene YAML: the file's own
  ASSERT_EQ(image.width, 64);
  // The square spans 2 units at distance 3 with a 60 degree view: 1 unit = 64 / (2 * 3 tan 30) px.
  const float pixels_per_unit = 64.0f / (2.0f * 3.0f * std::tan(0.5236f));
  auto luma = [&](float ux, float uy) {
    const int x = static_cast<int>(32 + ux * pixels_per_unit), y = static_cast<int>(32 - uy * pixels_per_unit);
    const unsigned char* p = image.at(x, y);
    return (p[0] + p[1] + p[2]) / 3;
  };
  EXPECT_GT(luma(0.0f, 0.0f), 60);
  EXPECT_GT(luma(0.2f, 0.0f), 60);
  for (float r : {0.55f, 0.7f, 0.9f}) {
    EXPECT_LT(luma(r, 0.0f), 3) << "at " << r;
    EXPECT_LT(luma(0.0f, -r), 3) << "at " << r;
    EXPECT_LT(luma(-r * 0.7f, r * 0.7f), 3) << "at " << r;
  }
}

TEST(GltfPipeline, UnknownRequiredExtensionIsRefusedByNameWithExitCode2) {
  TemporaryFolder folder;
  GltfBuilder gltf;
  square(gltf);
  gltf.json["extensionsUsed"] = {"KHR_draco_mesh_compression"};
  gltf.json["extensionsRequired"] = {"KHR_draco_mesh_compression"};
  testing::CommandResult result;
  gltf.write(folder.path() / "model.gltf");
  std::ofstream(folder.path() / "scene.yaml") << "objects:\n  - {name: m, mesh: model.gltf}\n"
                                              << "camera: {keys: [{position: [0, 0, 3], target: [0, 0, 0]}]}\n";
  std::ofstream(folder.path() / "pipeline.yaml") << kPipeline;
  result = run_r2m("run '" + (folder.path() / "pipeline.yaml").string() + "' --quiet --out '" +
                   (folder.path() / "out").string() + "'");
  EXPECT_EQ(result.exit_code, 2) << result.output;
  EXPECT_NE(result.output.find("KHR_draco_mesh_compression"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("model.gltf"), std::string::npos) << result.output;
}

}  // namespace
}  // namespace r2m
