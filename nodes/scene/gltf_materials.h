#pragma once
// A glTF material (metallic-roughness and the material extensions this reader knows) as the
// renderer's Material, with what the renderer cannot honour of it collected for the reader to
// report: the material half of gltf_loader.cpp.
#include <string>
#include <utility>
#include <vector>

#include <tiny_gltf.h>

#include "nodes/scene/scene.h"

namespace r2m::scene::loading {

struct MaterialFindings {
  std::vector<std::string> problems;                         // errors of the file
  std::vector<std::pair<std::string, std::string>> ignored;  // (feature, where): read as less than it is
  std::vector<std::string> warnings;
};

// `name` the Material's name, `file` the glTF file (the material's source), `label` how
// messages name it, `texture` the scene texture of its base colour (-1: none), `textures` the
// scene's textures so far.
Material gltf_material(const tinygltf::Material& source, const std::string& name, const std::string& file,
                       const std::string& label, int texture, const std::vector<Texture>& textures,
                       MaterialFindings& findings);

}  // namespace r2m::scene::loading
