#include "nodes/scene/gltf_materials.h"

#include <string>
#include <utility>

#include <fmt/format.h>

#include "nodes/scene/material_checks.h"

namespace r2m::scene::loading {

namespace {

double number_of(const tinygltf::Value& object, const char* key, double fallback) {
  return object.Has(key) && object.Get(key).IsNumber() ? object.Get(key).GetNumberAsDouble() : fallback;
}

}  // namespace

Material gltf_material(const tinygltf::Material& source, const std::string& name, const std::string& file,
                       const std::string& label, int texture, const std::vector<Texture>& textures,
                       MaterialFindings& findings) {
  const auto problem = [&](std::string message) { findings.problems.push_back(std::move(message)); };
  const auto ignored = [&](std::string feature, std::string where) {
    findings.ignored.emplace_back(std::move(feature), std::move(where));
  };
  Material material;
  material.name = name;
  material.source = {file, 0};
  const tinygltf::PbrMetallicRoughness& pbr = source.pbrMetallicRoughness;
  const auto& factor = pbr.baseColorFactor;
  if (factor.size() >= 3) material.albedo = glm::vec3(factor[0], factor[1], factor[2]);
  if (source.emissiveFactor.size() == 3)
    material.emission = glm::vec3(source.emissiveFactor[0], source.emissiveFactor[1], source.emissiveFactor[2]);
  // glTF's emissive factor is capped at 1; the extension scales it past that. Emission is
  // in the renderer's radiance units as given (the exporters write it unconverted).
  if (auto it = source.extensions.find("KHR_materials_emissive_strength"); it != source.extensions.end())
    material.emission *= static_cast<float>(number_of(it->second, "emissiveStrength", 1.0));
  if (const std::string p = reflectance_problem("baseColorFactor", material.albedo); !p.empty())
    problem(fmt::format("{}: {}", label, p));
  if (const std::string p = radiance_problem("emission (emissiveFactor times emissiveStrength)", material.emission);
      !p.empty())
    problem(fmt::format("{}: {}", label, p));
  if (texture >= 0) {
    material.pattern = AlbedoPattern::image;
    material.texture = texture;
  }

  // Metallic-roughness: a smooth metal is a mirror of its base colour (Schlick); any other lobe
  // keeps its parameters but is shaded as a diffuse surface of the base colour.
  material.metallic = static_cast<float>(pbr.metallicFactor);
  material.roughness = static_cast<float>(pbr.roughnessFactor);
  const bool smooth_metal = material.metallic >= 0.5f && material.roughness <= 0.05f;
  auto transmission_of = [&]() -> double {
    auto it = source.extensions.find("KHR_materials_transmission");
    return it == source.extensions.end() ? 0.0 : number_of(it->second, "transmissionFactor", 0.0);
  };
  const double transmission = transmission_of();
  if (smooth_metal && transmission <= 0.0) {
    material.mirror = material.albedo;
    material.fresnel = Fresnel::schlick;
    material.albedo = glm::vec3(0.0f);
    if (texture >= 0) ignored("base colour textures of mirror-smooth metals (they reflect their base colour factor)", label);
  } else if (transmission <= 0.0 && (material.metallic > 0.0f || material.roughness < 1.0f)) {
    // (A transmitting material's surface lobe is its dielectric Fresnel reflection, below.)
    ignored("metallic-roughness lobes (shaded as diffuse surfaces of their base colour)",
            fmt::format("{} (metallic {}, roughness {})", label, material.metallic, material.roughness));
  }
  if (auto it = source.extensions.find("KHR_materials_ior"); it != source.extensions.end()) {
    material.ior = static_cast<float>(number_of(it->second, "ior", 1.5));
    if (!(material.ior >= 1.0f && material.ior <= 10.0f))
      problem(fmt::format("{}: KHR_materials_ior ior {} must be in [1, 10]", label, material.ior));
  }
  if (transmission > 0.0) {
    if (!(transmission <= 1.0)) problem(fmt::format("{}: transmissionFactor {} must be in [0, 1]", label, transmission));
    // A dielectric that lets through `transmission` of what it does not reflect, tinted by the
    // base colour; thin-walled (no bending) unless KHR_materials_volume gives it a thickness.
    material.transmission = static_cast<float>(transmission) * material.albedo;
    material.albedo *= static_cast<float>(1.0 - transmission);
    material.mirror = glm::vec3(1.0f);
    material.fresnel = Fresnel::dielectric;
    auto volume = source.extensions.find("KHR_materials_volume");
    material.thin = volume == source.extensions.end() || !(number_of(volume->second, "thicknessFactor", 0.0) > 0.0);
    if (material.roughness > 0.05f)
      ignored("rough transmission (read as smooth)", fmt::format("{} (roughness {})", label, material.roughness));
    if (auto it = source.extensions.find("KHR_materials_transmission");
        it != source.extensions.end() && it->second.Has("transmissionTexture"))
      ignored("transmission textures (the transmission is the factor)", label);
  }
  if (auto volume = source.extensions.find("KHR_materials_volume"); volume != source.extensions.end())
    if (volume->second.Has("attenuationColor") || volume->second.Has("attenuationDistance"))
      ignored("volume attenuation (the inside is clear)", label);
  if (pbr.metallicRoughnessTexture.index >= 0) ignored("metallic-roughness textures", label);
  const std::string choice = lobe_choice_note(material, textures);
  if (!choice.empty()) findings.warnings.push_back(fmt::format("{}: {}", label, choice));
  return material;
}

}  // namespace r2m::scene::loading
