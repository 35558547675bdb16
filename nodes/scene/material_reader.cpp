// Materials: the scene YAML's `materials:` entries, the material table every reader adds to,
// and the check of a mesh's `materials:` keys against the names its file has.
#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "nodes/scene/material_checks.h"
#include "nodes/scene/material_reader.h"
#include "nodes/scene/yaml_fields.h"

namespace r2m::scene::loading {

namespace {

void read_pattern_colors(Context& ctx, const YAML::Node& node, Material& material, const char* what) {
  if (!node.IsSequence() || node.size() != 2) fail_at(ctx, node, "colors must be [[r, g, b], [r, g, b]]");
  for (std::size_t i = 0; i < 2; ++i) {
    material.pattern_colors[i] = read_vec3(ctx, node[i], "colors", true);
    const std::string problem = reflectance_problem(fmt::format("{} colour", what), material.pattern_colors[i]);
    if (!problem.empty()) defer_error_at(ctx, node[i], problem);
  }
}

// A reflectance-like value (albedo, mirror, transmission): read, and checked where it stands.
glm::vec3 read_reflectance(Context& ctx, const YAML::Node& node, const char* what) {
  const glm::vec3 value = read_vec3(ctx, node, what, true);
  const std::string problem = reflectance_problem(what, value);
  if (!problem.empty()) defer_error_at(ctx, node, problem);
  return value;
}

// The glossy lobe: read into the model and the user told how far it is shaded (Blinn-Phong in
// direct light only, GGX as diffuse).
void read_glossy(Context& ctx, const YAML::Node& node, Material& material, std::vector<std::string>& notes) {
  check_keys(ctx, node, {"specular", "shininess", "metallic", "roughness"}, "glossy");
  const bool phong = node["specular"] || node["shininess"];
  const bool ggx = node["metallic"] || node["roughness"];
  if (phong == ggx) fail_at(ctx, node, "glossy takes {specular, shininess} (Blinn-Phong) or {metallic, roughness} (GGX)");
  if (phong) {
    material.glossy = node["specular"] ? read_reflectance(ctx, node["specular"], "glossy specular") : glm::vec3(0.04f);
    material.shininess = node["shininess"] ? read_float(ctx, node["shininess"], "shininess") : 32.0f;
    if (material.shininess < 0.0f) fail_at(ctx, node["shininess"], "shininess must not be negative");
    notes.push_back(fmt::format("its glossy lobe (specular {}, shininess {}) is shaded in direct light only "
                                "(indirect light sees a diffuse surface)",
                                format_colour(material.glossy), material.shininess));
  } else {
    material.metallic = node["metallic"] ? read_float(ctx, node["metallic"], "metallic") : 0.0f;
    material.roughness = node["roughness"] ? read_float(ctx, node["roughness"], "roughness") : 1.0f;
    if (!(material.metallic >= 0.0f && material.metallic <= 1.0f)) fail_at(ctx, node["metallic"], "metallic must be in [0, 1]");
    if (!(material.roughness >= 0.0f && material.roughness <= 1.0f))
      fail_at(ctx, node["roughness"], "roughness must be in [0, 1]");
    notes.push_back(fmt::format("its glossy lobe (metallic {}, roughness {}) is shaded as diffuse", material.metallic,
                                material.roughness));
  }
}

}  // namespace

Material read_material(Context& ctx, const std::string& name, const YAML::Node& key, const YAML::Node& node) {
  check_keys(ctx, node,
             {"albedo", "emission", "texture", "checker", "noise", "mirror", "transmission", "ior", "thin", "fresnel",
              "glossy"},
             "material");
  Material material;
  material.name = name;
  material.source = {ctx.file.string(), place_of(ctx, key).line};
  const std::size_t errors_before = ctx.errors.size();
  const int patterns = (node["texture"] ? 1 : 0) + (node["checker"] ? 1 : 0) + (node["noise"] ? 1 : 0);
  if (patterns > 1) fail_at(ctx, node, "a material takes at most one of texture, checker, noise");
  // A pattern carries the colour itself unless an albedo tints it.
  material.albedo = node["albedo"] ? read_reflectance(ctx, node["albedo"], "albedo") : glm::vec3(patterns ? 1.0f : 0.8f);
  if (node["emission"]) {
    material.emission = read_vec3(ctx, node["emission"], "emission", true);
    const std::string problem = radiance_problem("emission", material.emission);
    if (!problem.empty()) defer_error_at(ctx, node["emission"], problem);
  }
  if (node["texture"]) {
    material.pattern = AlbedoPattern::image;
    const YAML::Node texture = node["texture"];
    material.texture = load_texture(ctx, ctx.folder, read_string(ctx, texture, "texture"), ctx.file.string(),
                                    texture.Mark().line + 1);
  }
  if (node["checker"]) {
    const YAML::Node checker = node["checker"];
    check_keys(ctx, checker, {"scale", "colors"}, "checker");
    material.pattern = AlbedoPattern::checker;
    if (checker["scale"]) material.pattern_scale = read_vec2(ctx, checker["scale"], "scale");
    if (checker["colors"]) read_pattern_colors(ctx, checker["colors"], material, "checker");
  }
  if (node["noise"]) {
    const YAML::Node noise = node["noise"];
    check_keys(ctx, noise, {"scale", "colors", "octaves", "seed"}, "noise");
    material.pattern = AlbedoPattern::noise;
    if (noise["scale"]) material.pattern_scale = read_vec2(ctx, noise["scale"], "scale");
    if (noise["colors"]) read_pattern_colors(ctx, noise["colors"], material, "noise");
    // Clamped as doubles: a float-to-integer conversion out of range is undefined (the scene
    // fuzzer found a seed of -17).
    if (noise["octaves"])
      material.noise_octaves = static_cast<int>(std::clamp(read_number(ctx, noise["octaves"], "octaves"), 1.0, 12.0));
    if (noise["seed"]) {
      const double seed = read_number(ctx, noise["seed"], "seed");
      if (!(seed >= 0.0 && seed <= 4294967295.0))
        fail_at(ctx, noise["seed"], "noise seed must be an integer from 0 to 4294967295");
      material.noise_seed = static_cast<std::uint32_t>(seed);
    }
  }

  // Specular lobes. Glass (a transmission) is a dielectric unless told otherwise, and then
  // reflects what Fresnel says; a mirror alone reflects its reflectance at every angle.
  if (node["transmission"]) material.transmission = read_reflectance(ctx, node["transmission"], "transmission");
  if (node["fresnel"]) {
    const std::string value = read_string(ctx, node["fresnel"], "fresnel");
    if (value == "none") material.fresnel = Fresnel::none;
    else if (value == "schlick") material.fresnel = Fresnel::schlick;
    else if (value == "dielectric") material.fresnel = Fresnel::dielectric;
    else fail_at(ctx, node["fresnel"], fmt::format("unknown fresnel '{}' (none, schlick, dielectric)", value));
  } else if (node["transmission"]) {
    material.fresnel = Fresnel::dielectric;
  }
  if (node["mirror"]) material.mirror = read_reflectance(ctx, node["mirror"], "mirror");
  else if (material.fresnel == Fresnel::dielectric) material.mirror = glm::vec3(1.0f);
  if (node["ior"]) {
    material.ior = read_float(ctx, node["ior"], "ior");
    if (!(material.ior > 0.0f && material.ior <= 10.0f)) fail_at(ctx, node["ior"], "ior must be in (0, 10]");
  }
  if (node["thin"]) material.thin = read_bool(ctx, node["thin"], "thin");
  // The sum only when each part is valid: an albedo above 1 is one problem, reported once.
  if (material.fresnel == Fresnel::none && ctx.errors.size() == errors_before) {
    const glm::vec3 total = material.albedo + material.mirror + material.transmission;
    if (std::max(total.x, std::max(total.y, total.z)) > 1.0f + 1e-6f)
      defer_error_at(ctx, node, fmt::format("albedo + mirror + transmission is {}, above 1: a surface cannot reflect "
                                            "more light than it receives (or give it a fresnel)",
                                            format_colour(total)));
  }

  std::vector<std::string> notes;
  if (node["glossy"]) read_glossy(ctx, node["glossy"], material, notes);
  const std::string choice = lobe_choice_note(material, ctx.scene->textures);
  if (!choice.empty()) notes.push_back(choice);
  if (!notes.empty()) {
    std::string text;
    for (const std::string& n : notes) text += (text.empty() ? "" : "; ") + n;
    warn(ctx, fmt::format("{}: material '{}': {}", material.source.where(), name, text));
  }
  return material;
}

std::uint32_t add_material(Context& ctx, Material material) {
  const std::uint32_t index = static_cast<std::uint32_t>(ctx.scene->materials.size());
  ctx.material_by_name[material.name] = index;
  ctx.scene->materials.push_back(std::move(material));
  return index;
}

std::uint32_t default_material(Context& ctx) {
  if (auto it = ctx.material_by_name.find("default"); it != ctx.material_by_name.end()) return it->second;
  Material material;
  material.name = "default";
  return add_material(ctx, material);
}

void check_assignment_names(Context& ctx, const MeshAssignment& assignment, const std::vector<std::string>& names,
                            const std::string& file) {
  for (const auto& [name, place] : assignment.by_name_where) {
    if (std::find(names.begin(), names.end(), name) != names.end()) continue;
    std::string list;
    for (const std::string& n : names) list += (list.empty() ? "'" : ", '") + n + "'";
    defer_error(ctx, place,
                names.empty() ? fmt::format("materials: '{}' matches no material of {} (it has none)", name, file)
                              : fmt::format("materials: '{}' matches no material of {} (it has {})", name, file, list));
  }
}

}  // namespace r2m::scene::loading
