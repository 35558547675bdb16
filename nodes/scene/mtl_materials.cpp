#include "nodes/scene/mtl_materials.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <set>

#include <fmt/format.h>

#include "nodes/scene/material_checks.h"

namespace r2m::scene::loading {

namespace fs = std::filesystem;

Place MtlRecord::at(const std::string& keyword) const {
  auto it = keyword_lines.find(keyword);
  return it == keyword_lines.end() ? place : Place{place.file, it->second, 0};
}

namespace {

// Keywords whose arguments are all numbers.
const std::set<std::string>& numeric_keywords() {
  static const std::set<std::string> names = {"Ka", "Kd", "Ks", "Ke", "Kt", "Tf", "Ns", "Ni", "d", "Tr", "illum",
                                              "Pr", "Pm", "Ps", "Pc", "Pcr", "aniso", "anisor"};
  return names;
}

glm::vec3 colour(const tinyobj::real_t* c) { return glm::vec3(c[0], c[1], c[2]); }

bool differs(const glm::vec3& a, const glm::vec3& b) { return glm::any(glm::greaterThan(glm::abs(a - b), glm::vec3(1e-6f))); }

void check(Context& ctx, const MtlRecord& record, const std::string& keyword, const std::string& problem) {
  if (!problem.empty()) defer_error(ctx, record.at(keyword), fmt::format("material '{}': {}", record.name, problem));
}

}  // namespace

std::vector<MtlRecord> scan_mtl(Context& ctx, const fs::path& path) {
  std::vector<MtlRecord> records;
  std::ifstream in(path, std::ios::binary);
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::size_t begin = line.find_first_not_of(" \t");
    if (begin == std::string::npos || line[begin] == '#') continue;
    const std::size_t end = line.find_first_of(" \t", begin);
    const std::string keyword = line.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
    const std::size_t rest_begin = end == std::string::npos ? line.size() : line.find_first_not_of(" \t", end);
    std::string rest = rest_begin == std::string::npos ? "" : line.substr(rest_begin);
    if (keyword == "newmtl") {
      while (!rest.empty() && (rest.back() == ' ' || rest.back() == '\t')) rest.pop_back();
      records.push_back({rest, {path.string(), number, 0}, {}});
      continue;
    }
    if (records.empty()) continue;
    records.back().keyword_lines.try_emplace(keyword, number);
    if (!numeric_keywords().count(keyword)) continue;
    const char* p = rest.c_str();
    for (;;) {
      char* stop = nullptr;
      const double value = std::strtod(p, &stop);
      if (stop == p) break;
      if (!std::isfinite(value)) {
        defer_error(ctx, {path.string(), number, 0},
                    fmt::format("material '{}': {} has a non-finite value", records.back().name, keyword));
        break;
      }
      p = stop;
    }
  }
  return records;
}

Material material_from_mtl(Context& ctx, const tinyobj::material_t& source, const MtlRecord& record,
                           const std::string& prefix) {
  Material material;
  material.name = prefix + source.name;
  material.source = {record.place.file, record.place.line};
  const glm::vec3 kd = colour(source.diffuse), ks = colour(source.specular), tf = colour(source.transmittance);
  // No illum line: tinyobjloader says 0, but files that omit it mean the common model.
  const int illum = record.keyword_lines.count("illum") ? source.illum : 2;
  material.albedo = kd;
  material.emission = colour(source.emission);
  check(ctx, record, "Kd", reflectance_problem("Kd", kd));
  check(ctx, record, "Ke", radiance_problem("Ke", material.emission));
  check(ctx, record, "Ks", reflectance_problem("Ks", ks));

  std::vector<std::string> notes;
  const bool refracts = illum == 6 || illum == 7;
  switch (illum) {
    case 0:
      notes.push_back("illum 0 (a constant colour) is shaded as a lit diffuse surface");
      break;
    case 1:
      break;
    case 2:
      break;
    case 3:
    case 4:
    case 8:
    case 9:
      material.mirror = ks;
      if (illum >= 8)
        notes.push_back(fmt::format("illum {} (reflection from a map, without ray tracing) is read as illum {}", illum,
                                    illum - 5));
      break;
    case 5:
      material.mirror = ks;
      material.fresnel = Fresnel::schlick;
      break;
    case 6:
    case 7:
      // The MTL formulas: reflection Ks (times Fresnel for 7), transmission (1 - Ks) Tf.
      material.mirror = ks;
      material.transmission = (glm::vec3(1.0f) - ks) * tf;
      material.fresnel = illum == 7 ? Fresnel::dielectric : Fresnel::none;
      material.ior = source.ior;
      check(ctx, record, "Tf", reflectance_problem("Tf", tf));
      if (!(source.ior > 0.0f && source.ior <= 10.0f))
        defer_error(ctx, record.at("Ni"),
                    fmt::format("material '{}': Ni {} must be in (0, 10] for refraction (illum {})", source.name,
                                source.ior, illum));
      break;
    default:
      notes.push_back(fmt::format("illum {} is read as illum 2", illum));
      break;
  }
  // The Blinn-Phong highlight of illum 2 (and of the ray-traced models, on top of their mirror).
  if (illum >= 2 && (ks.x > 0.0f || ks.y > 0.0f || ks.z > 0.0f)) {
    material.glossy = ks;
    material.shininess = source.shininess;
    if (illum == 2)
      notes.push_back(fmt::format("its glossy lobe (Ks {}, Ns {}) is shaded in direct light only (indirect light "
                                  "sees a diffuse surface)",
                                  format_colour(ks), source.shininess));
  }
  if (source.roughness > 0.0f || source.metallic > 0.0f) {
    material.metallic = source.metallic;
    material.roughness = source.roughness;
    notes.push_back(fmt::format("its glossy lobe (Pm {}, Pr {}) is shaded as diffuse", source.metallic, source.roughness));
  }
  if (!refracts && differs(tf, glm::vec3(1.0f)) && record.keyword_lines.count("Tf"))
    notes.push_back(fmt::format("Tf {} is ignored (the transmission filter applies with illum 6 and 7)", format_colour(tf)));

  // Dissolve: the fraction 1 - d passes straight through; the rest meets the surface.
  const float d = source.dissolve;
  if (!(d >= 0.0f && d <= 1.0f)) {
    defer_error(ctx, record.at(record.keyword_lines.count("d") ? "d" : "Tr"),
                fmt::format("material '{}': dissolve {} must be in [0, 1] (d, or 1 - Tr)", source.name, d));
  } else if (d < 1.0f) {
    if (refracts) {
      notes.push_back(fmt::format("dissolve {} is ignored with refraction (Tf says what passes)", d));
    } else {
      material.albedo *= d;
      material.mirror *= d;
      material.transmission = glm::vec3(1.0f - d);
      material.thin = true;
    }
  }

  if (!source.diffuse_texname.empty()) {
    material.pattern = AlbedoPattern::image;
    std::string texture_name = source.diffuse_texname;
    std::replace(texture_name.begin(), texture_name.end(), '\\', '/');
    const Place at = record.at("map_Kd");
    material.texture = load_texture(ctx, fs::path(record.place.file).parent_path(), texture_name, at.file, at.line);
  }
  struct Ignored {
    const std::string* name;
    const char* keyword;
    const char* why;
  };
  for (const Ignored& map : {Ignored{&source.specular_texname, "map_Ks", "specular maps"},
                             Ignored{&source.specular_highlight_texname, "map_Ns", "shininess maps"},
                             Ignored{&source.bump_texname, "bump", "bump maps: shading uses the mesh's normals"},
                             Ignored{&source.normal_texname, "norm", "normal maps: shading uses the mesh's normals"},
                             Ignored{&source.displacement_texname, "disp", "displacement maps"},
                             Ignored{&source.alpha_texname, "map_d", "alpha maps: surfaces are opaque but for d"},
                             Ignored{&source.reflection_texname, "refl", "reflection maps"},
                             Ignored{&source.emissive_texname, "map_Ke", "emission maps: emission is Ke"},
                             Ignored{&source.roughness_texname, "map_Pr", "roughness maps"},
                             Ignored{&source.metallic_texname, "map_Pm", "metallic maps"},
                             Ignored{&source.sheen_texname, "map_Ps", "sheen maps"}})
    if (!map.name->empty()) notes.push_back(fmt::format("'{}' is ignored ({})", *map.name, map.why));
  if (source.sheen > 0.0f) notes.push_back("sheen (Ps) is ignored");
  if (source.clearcoat_thickness > 0.0f) notes.push_back("clearcoat (Pc, Pcr) is ignored");
  if (source.anisotropy > 0.0f) notes.push_back("anisotropy (aniso, anisor) is ignored");
  for (const auto& [keyword, value] : source.unknown_parameter)
    notes.push_back(fmt::format("unknown keyword '{}' is ignored", keyword));

  const std::string choice = lobe_choice_note(material, ctx.scene->textures);
  if (!choice.empty()) notes.push_back(choice);
  if (!notes.empty()) {
    std::string text;
    for (const std::string& n : notes) text += (text.empty() ? "" : "; ") + n;
    warn(ctx, fmt::format("{}: material '{}': {}", record.place.file + ":" + std::to_string(record.place.line),
                          source.name, text));
  }
  return material;
}

}  // namespace r2m::scene::loading
