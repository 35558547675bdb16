#pragma once
// Checks of material values, the same for the scene YAML, MTL and glTF: which values are errors,
// and what a user is told when the renderer shows a material otherwise than the file asks.
#include <string>
#include <vector>

#include "nodes/scene/scene.h"

namespace r2m::scene::loading {

std::string format_colour(const glm::vec3& value);

// The problem with a reflectance (an albedo, a mirror's or a filter's colour), or "" when it has
// none: every component finite and in [0, 1], since a surface cannot reflect more light than it
// receives. Values that all look like 0-255 ones get a hint with the intended colour.
std::string reflectance_problem(const std::string& what, const glm::vec3& value);
// The problem with a radiance or an intensity, or "": finite and non-negative.
std::string radiance_problem(const std::string& what, const glm::vec3& value);

// The material's diffuse albedo averaged over its pattern or texture.
glm::vec3 mean_albedo(const Material& material, const std::vector<Texture>& textures);

// The eye rays follow one lobe per pixel, the strongest; when that hides a lobe the file asks
// for (a weak mirror on a bright diffuse base is seen as the diffuse base), what the user sees
// instead. "" when the material shows as asked.
std::string lobe_choice_note(const Material& material, const std::vector<Texture>& textures);

}  // namespace r2m::scene::loading
