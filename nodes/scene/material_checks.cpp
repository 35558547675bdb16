#include "nodes/scene/material_checks.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "nodes/scene/specular.h"

namespace r2m::scene::loading {

std::string format_colour(const glm::vec3& value) {
  if (value.x == value.y && value.y == value.z) return fmt::format("{:.4g}", value.x);
  return fmt::format("[{:.4g}, {:.4g}, {:.4g}]", value.x, value.y, value.z);
}

std::string reflectance_problem(const std::string& what, const glm::vec3& value) {
  if (!std::isfinite(value.x) || !std::isfinite(value.y) || !std::isfinite(value.z))
    return fmt::format("{} {} is not finite", what, format_colour(value));
  if (value.x < 0.0f || value.y < 0.0f || value.z < 0.0f)
    return fmt::format("{} {} is negative", what, format_colour(value));
  const float largest = std::max(value.x, std::max(value.y, value.z));
  if (largest <= 1.0f) return "";
  std::string message =
      fmt::format("{} {} is above 1: a surface cannot reflect more light than it receives", what, format_colour(value));
  // 0-255 colours: every component that is not zero is at least 1 and at most 255.
  const bool bytes = largest <= 255.0f && std::all_of(&value.x, &value.x + 3, [](float c) { return c == 0.0f || c >= 1.0f; });
  if (bytes)
    message += fmt::format(" (these look like 0-255 values; divided by 255 they are {})", format_colour(value / 255.0f));
  return message;
}

std::string radiance_problem(const std::string& what, const glm::vec3& value) {
  if (!std::isfinite(value.x) || !std::isfinite(value.y) || !std::isfinite(value.z))
    return fmt::format("{} {} is not finite", what, format_colour(value));
  if (value.x < 0.0f || value.y < 0.0f || value.z < 0.0f)
    return fmt::format("{} {} is negative", what, format_colour(value));
  return "";
}

glm::vec3 mean_albedo(const Material& material, const std::vector<Texture>& textures) {
  switch (material.pattern) {
    case AlbedoPattern::constant: return material.albedo;
    case AlbedoPattern::image:
      if (material.texture >= 0 && static_cast<std::size_t>(material.texture) < textures.size())
        return material.albedo * textures[static_cast<std::size_t>(material.texture)].average();
      return material.albedo;
    case AlbedoPattern::checker:
    case AlbedoPattern::noise: return material.albedo * 0.5f * (material.pattern_colors[0] + material.pattern_colors[1]);
  }
  return material.albedo;
}

std::string lobe_choice_note(const Material& material, const std::vector<Texture>& textures) {
  if (!material.specular()) return "";
  const LobeWeights w = lobe_weights(material, 1.0f, true);
  const glm::vec3 diffuse_colour = w.diffuse * mean_albedo(material, textures);
  const float diffuse = lobe_luminance(diffuse_colour);
  const float reflection = lobe_luminance(w.reflection), transmission = lobe_luminance(w.transmission);
  const float strongest = std::max(diffuse, std::max(reflection, transmission));
  const bool diffuse_followed = diffuse == strongest;
  // A lobe under a quarter of the one followed changes the pixel little (glass's 4 % reflection),
  // but a specular lobe behind the diffuse one is what the user asked for and does not get.
  auto lost = [&](float lobe, bool specular_lobe) {
    return lobe > 0.0f && lobe < strongest && (lobe >= 0.25f * strongest || (specular_lobe && diffuse_followed));
  };
  std::vector<std::string> lobes;
  if (lost(diffuse, false)) lobes.push_back(fmt::format("diffuse base ({})", format_colour(diffuse_colour)));
  if (lost(reflection, true)) lobes.push_back(fmt::format("mirror reflection ({})", format_colour(w.reflection)));
  if (lost(transmission, true)) lobes.push_back(fmt::format("transmission ({})", format_colour(w.transmission)));
  if (lobes.empty()) return "";
  const char* followed = diffuse_followed ? "the diffuse one" : reflection == strongest ? "the mirror reflection"
                                                                                       : "the transmission";
  std::string list;
  for (const std::string& l : lobes) list += (list.empty() ? "" : " and ") + l;
  return fmt::format("the eye rays follow one lobe of a surface, the strongest, here {}: its {} is not seen (at "
                     "normal incidence)",
                     followed, list);
}

}  // namespace r2m::scene::loading
