#pragma once
// The scene YAML's materials (format: nodes/scene/README.md "Materials").
#include <string>

#include <yaml-cpp/yaml.h>

#include "nodes/scene/loader_internal.h"

namespace r2m::scene::loading {

// One `materials:` entry; `key` is its name's node (where messages about it point). Bad values
// are errors at their own lines; lobes the renderer shows otherwise than asked are a warning.
Material read_material(Context& ctx, const std::string& name, const YAML::Node& key, const YAML::Node& node);

}  // namespace r2m::scene::loading
