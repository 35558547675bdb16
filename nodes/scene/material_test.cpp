// The material model beyond diffuse colour: the optics of the specular lobes (Fresnel, Snell),
// MTL illum models, Ke, dissolve and glossy parameters, glTF transmission, ior, volume and
// smooth metals, and the warnings that say what is shown otherwise than the file asks.
#include <cmath>
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "nodes/scene/scene.h"
#include "nodes/scene/specular.h"
#include "tests/gltf_builder.h"

namespace r2m::scene {
namespace {

namespace fs = std::filesystem;

class TempDir {
 public:
  TempDir() {
    std::random_device seed;
    path_ = fs::temp_directory_path() / ("r2m_material_test_" + std::to_string(seed()));
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  fs::path write(const std::string& name, const std::string& text) const {
    std::ofstream(path_ / name, std::ios::binary) << text;
    return path_ / name;
  }

 private:
  fs::path path_;
};

const char* kLitCamera = R"(
camera:
  keys: [{time: 0, position: [0, 0, 5], target: [0, 0, 0]}]
lights:
  - {type: directional, direction: [0, 0, -1], intensity: 1}
)";

const Material& material_named(const Scene& scene, const std::string& name) {
  for (const Material& m : scene.materials)
    if (m.name == name) return m;
  throw std::runtime_error("no material " + name);
}

std::string warnings(const Scene& scene) {
  std::string all;
  for (const std::string& w : scene.statistics.warnings) all += w + "\n";
  return all;
}

TEST(SpecularOptics, FresnelOfGlassAtNormalIncidenceAndTotalInternalReflection) {
  EXPECT_NEAR(fresnel_dielectric(1.0f, 1.0f / 1.5f), 0.04f, 1e-6f);
  EXPECT_NEAR(fresnel_dielectric(1.0f, 1.5f), 0.04f, 1e-6f);  // the same from inside
  // Inside glass, past the critical angle asin(1 / 1.5) = 41.8 degrees, everything reflects.
  EXPECT_FLOAT_EQ(fresnel_dielectric(std::cos(glm::radians(45.0f)), 1.5f), 1.0f);
  EXPECT_LT(fresnel_dielectric(std::cos(glm::radians(40.0f)), 1.5f), 1.0f);
  // Grazing incidence reflects everything; Schlick from f0 agrees at the ends.
  EXPECT_NEAR(fresnel_dielectric(0.0f, 1.0f / 1.5f), 1.0f, 1e-6f);
  EXPECT_NEAR(fresnel_schlick(glm::vec3(0.04f), 1.0f).x, 0.04f, 1e-6f);
  EXPECT_NEAR(fresnel_schlick(glm::vec3(0.04f), 0.0f).x, 1.0f, 1e-6f);
}

TEST(SpecularOptics, GlassConservesEnergyAndSnellBendsTowardsTheNormal) {
  Material glass;
  glass.albedo = glm::vec3(0.0f);
  glass.mirror = glm::vec3(1.0f);
  glass.transmission = glm::vec3(1.0f);
  glass.fresnel = Fresnel::dielectric;
  glass.ior = 1.5f;
  for (float cosine = 0.05f; cosine <= 1.0f; cosine += 0.05f)
    for (bool entering : {true, false}) {
      const LobeWeights w = lobe_weights(glass, cosine, entering);
      EXPECT_NEAR(w.reflection.x + w.transmission.x, 1.0f, 1e-5f);
    }
  const glm::vec3 normal(0.0f, 0.0f, 1.0f);
  const glm::vec3 in = glm::normalize(glm::vec3(std::sin(glm::radians(30.0f)), 0.0f, -std::cos(glm::radians(30.0f))));
  const auto out = transmit_direction(glass, in, normal, true);
  ASSERT_TRUE(out.has_value());
  // sin(theta_t) = sin(30 degrees) / 1.5.
  EXPECT_NEAR(out->x, 0.5f / 1.5f, 1e-5f);
  EXPECT_LT(out->z, 0.0f);
  glass.thin = true;
  EXPECT_EQ(*transmit_direction(glass, in, normal, true), in);
  const glm::vec3 r = reflect_direction(in, normal);
  EXPECT_NEAR(r.x, in.x, 1e-6f);
  EXPECT_NEAR(r.z, -in.z, 1e-6f);
}

TEST(MtlMaterials, IllumModelsKeDissolveAndGlossyLobes) {
  TempDir dir;
  dir.write("m.mtl",
            "newmtl lamp\nKd 0.5 0.5 0.5\nKe 17 12 4\n"
            "newmtl mirror\nillum 3\nKd 0.1 0.1 0.1\nKs 0.8 0.8 0.8\n"
            "newmtl metal\nillum 5\nKd 0 0 0\nKs 0.9 0.6 0.3\n"
            "newmtl glass\nillum 7\nKd 0 0 0\nKs 1 1 1\nTf 1 1 1\nNi 1.33\n"
            "newmtl refractor\nillum 6\nKd 0 0 0\nKs 0.1 0.1 0.1\nTf 0.9 0.9 0.9\nNi 1.5\n"
            "newmtl veil\nillum 2\nKd 0.6 0.6 0.6\nd 0.25\n"
            "newmtl plastic\nillum 2\nKd 0.5 0.1 0.1\nKs 0.3 0.3 0.3\nNs 64\n");
  std::string obj = "mtllib m.mtl\n";
  const char* names[] = {"lamp", "mirror", "metal", "glass", "refractor", "veil", "plastic"};
  for (int k = 0; k < 7; ++k) {
    obj += "v " + std::to_string(3 * k) + " 0 0\nv " + std::to_string(3 * k + 1) + " 0 0\nv " + std::to_string(3 * k) +
           " 1 0\n";
    obj += std::string("usemtl ") + names[k] + "\nf " + std::to_string(3 * k + 1) + " " + std::to_string(3 * k + 2) +
           " " + std::to_string(3 * k + 3) + "\n";
  }
  dir.write("m.obj", obj);
  const auto scene = load_scene(dir.write("scene.yaml", std::string("objects:\n  - {mesh: m.obj}\n") + kLitCamera));
  const Material& lamp = material_named(*scene, "m/lamp");
  EXPECT_EQ(lamp.emission, glm::vec3(17, 12, 4));  // Ke
  EXPECT_FALSE(lamp.specular());
  const Material& mirror = material_named(*scene, "m/mirror");
  EXPECT_EQ(mirror.mirror, glm::vec3(0.8f));
  EXPECT_EQ(mirror.fresnel, Fresnel::none);
  const Material& metal = material_named(*scene, "m/metal");
  EXPECT_EQ(metal.mirror, glm::vec3(0.9f, 0.6f, 0.3f));
  EXPECT_EQ(metal.fresnel, Fresnel::schlick);
  const Material& glass = material_named(*scene, "m/glass");
  EXPECT_EQ(glass.fresnel, Fresnel::dielectric);
  EXPECT_FLOAT_EQ(glass.ior, 1.33f);
  EXPECT_FALSE(glass.thin);
  EXPECT_EQ(glass.transmission, glm::vec3(0.0f));  // (1 - Ks) Tf: Ks 1 leaves nothing to pass
  const Material& refractor = material_named(*scene, "m/refractor");
  EXPECT_NEAR(refractor.transmission.x, 0.9f * 0.9f, 1e-6f);
  EXPECT_EQ(refractor.fresnel, Fresnel::none);
  const Material& veil = material_named(*scene, "m/veil");
  EXPECT_TRUE(veil.thin);
  EXPECT_NEAR(veil.transmission.x, 0.75f, 1e-6f);
  EXPECT_NEAR(veil.albedo.x, 0.6f * 0.25f, 1e-6f);
  const Material& plastic = material_named(*scene, "m/plastic");
  EXPECT_EQ(plastic.glossy, glm::vec3(0.3f));
  EXPECT_FLOAT_EQ(plastic.shininess, 64.0f);
  EXPECT_FALSE(plastic.specular());
  // Warned once, with the MTL's file and the newmtl line.
  const std::string all = warnings(*scene);
  const std::string glossy = (fs::path(scene->source_file).parent_path() / "m.mtl").string() +
                             ":28: material 'plastic': its glossy lobe (Ks 0.3, Ns 64) is shaded in direct light only";
  EXPECT_NE(all.find(glossy), std::string::npos) << all;
  std::size_t count = 0;
  for (std::size_t at = all.find("'plastic'"); at != std::string::npos; at = all.find("'plastic'", at + 1)) ++count;
  EXPECT_EQ(count, 1u) << all;
}

TEST(MtlMaterials, ConcaveFacesAreEarClipped) {
  // An L-shaped hexagon: a fan from its first corner would cover the notch.
  TempDir dir;
  dir.write("l.obj", "v 0 0 0\nv 2 0 0\nv 2 1 0\nv 1 1 0\nv 1 2 0\nv 0 2 0\nf 1 2 3 4 5 6\n");
  const auto scene =
      load_scene(dir.write("scene.yaml", std::string("materials: {white: {albedo: 0.7}}\nobjects:\n  - {mesh: l.obj, "
                                                     "material: white}\n") +
                                             kLitCamera));
  const TriangleMesh& mesh = scene->objects[0].mesh;
  ASSERT_EQ(mesh.triangle_count(), 4u);
  float area = 0.0f;
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
    area += mesh.triangle_area(t);
    const glm::uvec3 tri = mesh.triangles[t];
    const glm::vec3 centroid = (mesh.positions[tri.x] + mesh.positions[tri.y] + mesh.positions[tri.z]) / 3.0f;
    EXPECT_FALSE(centroid.x > 1.0f && centroid.y > 1.0f) << "a triangle covers the notch";
    EXPECT_GT(mesh.geometric_normal(t).z, 0.0f);
  }
  EXPECT_NEAR(area, 3.0f, 1e-5f);
}

TEST(YamlMaterials, MirrorGlassAndGlossyKeys) {
  TempDir dir;
  const auto scene = load_scene(dir.write(
      "scene.yaml", std::string("materials:\n"
                                "  chrome: {albedo: 0, mirror: 0.95}\n"
                                "  glass: {albedo: 0, transmission: [0.9, 0.95, 1], ior: 1.5}\n"
                                "  pane: {albedo: 0, transmission: 1, thin: true}\n"
                                "  lacquer: {albedo: 0.5, glossy: {specular: 0.2, shininess: 300}}\n"
                                "  gold: {albedo: 0.5, glossy: {metallic: 1, roughness: 0.3}}\n"
                                "objects:\n"
                                "  - {sphere: {radius: 1}, material: chrome}\n"
                                "  - {sphere: {radius: 1, centre: [3, 0, 0]}, material: glass}\n"
                                "  - {sphere: {radius: 1, centre: [6, 0, 0]}, material: pane}\n"
                                "  - {sphere: {radius: 1, centre: [9, 0, 0]}, material: lacquer}\n"
                                "  - {sphere: {radius: 1, centre: [12, 0, 0]}, material: gold}\n") +
                        kLitCamera));
  const Material& chrome = material_named(*scene, "chrome");
  EXPECT_EQ(chrome.mirror, glm::vec3(0.95f));
  EXPECT_EQ(chrome.fresnel, Fresnel::none);
  const Material& glass = material_named(*scene, "glass");
  EXPECT_EQ(glass.fresnel, Fresnel::dielectric);  // a transmission makes a dielectric
  EXPECT_EQ(glass.mirror, glm::vec3(1.0f));       // reflecting what Fresnel says
  EXPECT_EQ(glass.transmission, glm::vec3(0.9f, 0.95f, 1.0f));
  EXPECT_TRUE(material_named(*scene, "pane").thin);
  EXPECT_FLOAT_EQ(material_named(*scene, "lacquer").shininess, 300.0f);
  EXPECT_FLOAT_EQ(material_named(*scene, "gold").roughness, 0.3f);
  const std::string all = warnings(*scene);
  EXPECT_NE(all.find("material 'lacquer': its glossy lobe (specular 0.2, shininess 300) is shaded in direct light only"),
            std::string::npos)
      << all;
  EXPECT_NE(all.find("material 'gold': its glossy lobe (metallic 1, roughness 0.3) is shaded as diffuse"),
            std::string::npos)
      << all;
  EXPECT_EQ(all.find("'chrome'"), std::string::npos) << all;
  EXPECT_EQ(all.find("'glass'"), std::string::npos) << all;
}

// A one-quad glTF with `material` as its one material, loaded as a scene with a light.
std::shared_ptr<const Scene> load_gltf_material(const nlohmann::json& material, std::string* error = nullptr,
                                                const std::string& object_keys = "") {
  testing::GltfBuilder gltf;
  gltf.add("materials", material);
  nlohmann::json primitive = {
      {"attributes", {{"POSITION", gltf.accessor(std::vector<float>{-1, -1, 0, 1, -1, 0, 1, 1, 0, -1, 1, 0}, "VEC3")}}},
      {"indices", gltf.accessor(std::vector<std::uint16_t>{0, 1, 2, 0, 2, 3}, "SCALAR")},
      {"material", 0}};
  gltf.add("meshes", {{"primitives", {primitive}}});
  gltf.node({{"mesh", 0}});
  std::vector<std::string> used;
  // A named copy: items() of the temporary value() returns would outlive it.
  const nlohmann::json extensions = material.value("extensions", nlohmann::json::object());
  for (const auto& [name, value] : extensions.items()) used.push_back(name);
  if (!used.empty()) gltf.json["extensionsUsed"] = used;
  TempDir dir;
  gltf.write(dir.write("model.gltf", ""));
  try {
    return load_scene(
        dir.write("scene.yaml", "materials: {white: {albedo: 0.5}}\nobjects:\n  - {name: m, mesh: model.gltf" +
                                    object_keys + "}\n" + kLitCamera));
  } catch (const SceneError& e) {
    if (!error) throw;
    *error = e.what();
    return nullptr;
  }
}

TEST(GltfMaterialModel, TransmissionIorVolumeAndSmoothMetals) {
  const auto glass = load_gltf_material(
      {{"name", "glass"},
       {"pbrMetallicRoughness", {{"baseColorFactor", {1.0, 1.0, 1.0, 1.0}}, {"metallicFactor", 0.0}, {"roughnessFactor", 0.0}}},
       {"extensions",
        {{"KHR_materials_transmission", {{"transmissionFactor", 1.0}}},
         {"KHR_materials_ior", {{"ior", 1.33}}},
         {"KHR_materials_volume", {{"thicknessFactor", 0.5}}}}}});
  const Material& g = glass->materials[glass->objects[0].mesh.triangle_materials[0]];
  EXPECT_EQ(g.fresnel, Fresnel::dielectric);
  EXPECT_EQ(g.transmission, glm::vec3(1.0f));
  EXPECT_EQ(g.albedo, glm::vec3(0.0f));
  EXPECT_FLOAT_EQ(g.ior, 1.33f);
  EXPECT_FALSE(g.thin);  // a volume: it bends
  EXPECT_TRUE(glass->statistics.warnings.empty()) << warnings(*glass);

  const auto sheet = load_gltf_material(
      {{"pbrMetallicRoughness", {{"metallicFactor", 0.0}, {"roughnessFactor", 0.0}}},
       {"extensions", {{"KHR_materials_transmission", {{"transmissionFactor", 0.5}}}}}});
  const Material& s = sheet->materials[sheet->objects[0].mesh.triangle_materials[0]];
  EXPECT_TRUE(s.thin);  // glTF transmission without a volume is thin-walled
  EXPECT_EQ(s.transmission, glm::vec3(0.5f));
  EXPECT_FLOAT_EQ(s.ior, 1.5f);

  const auto chrome = load_gltf_material(
      {{"pbrMetallicRoughness", {{"baseColorFactor", {0.9, 0.9, 0.9, 1.0}}, {"metallicFactor", 1.0}, {"roughnessFactor", 0.0}}}});
  const Material& c = chrome->materials[chrome->objects[0].mesh.triangle_materials[0]];
  EXPECT_EQ(c.mirror, glm::vec3(0.9f));
  EXPECT_EQ(c.fresnel, Fresnel::schlick);

  const auto brushed = load_gltf_material(
      {{"name", "brushed"}, {"pbrMetallicRoughness", {{"metallicFactor", 1.0}, {"roughnessFactor", 0.4}}}});
  const Material& b = brushed->materials[brushed->objects[0].mesh.triangle_materials[0]];
  EXPECT_FALSE(b.specular());
  EXPECT_FLOAT_EQ(b.metallic, 1.0f);
  EXPECT_NE(warnings(*brushed).find("metallic-roughness lobes (shaded as diffuse surfaces of their base colour): "
                                    "material 'brushed' (metallic 1, roughness 0.4)"),
            std::string::npos)
      << warnings(*brushed);
}

TEST(GltfMaterialModel, BadValuesAndUnmatchedAssignmentsAreErrors) {
  std::string error;
  load_gltf_material({{"name", "lamp"},
                      {"emissiveFactor", {1.0, 1.0, 1.0}},
                      {"extensions", {{"KHR_materials_emissive_strength", {{"emissiveStrength", -5.0}}}}}},
                     &error);
  EXPECT_NE(error.find("material 'lamp': emission (emissiveFactor times emissiveStrength) -5 is negative"),
            std::string::npos)
      << error;
  error.clear();
  load_gltf_material({{"name", "paint"}}, &error, ", materials: {pant: white}");
  EXPECT_NE(error.find("materials: 'pant' matches no material of"), std::string::npos) << error;
  EXPECT_NE(error.find("(it has 'paint')"), std::string::npos) << error;
}

}  // namespace
}  // namespace r2m::scene
