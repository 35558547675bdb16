#pragma once
// Wavefront MTL materials into the scene model (format coverage: nodes/scene/README.md "OBJ
// and MTL"). tinyobjloader parses the values; this reads where each material and keyword is, so
// that every message names the MTL file and line.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <tiny_obj_loader.h>

#include "nodes/scene/loader_internal.h"

namespace r2m::scene::loading {

// One `newmtl` block: where it starts and the line of each keyword in it (the first, when a
// keyword repeats).
struct MtlRecord {
  std::string name;
  Place place;
  std::map<std::string, int> keyword_lines;
  Place at(const std::string& keyword) const;  // the keyword's line, else the newmtl line
};

// The blocks of an MTL file in order. Non-finite numbers (which tinyobjloader reads as 0) are
// errors at their lines.
std::vector<MtlRecord> scan_mtl(Context& ctx, const std::filesystem::path& path);

// The scene material for one of the file's materials: Kd, Ke, map_Kd, the ideal specular lobes
// of illum 3-7 (Ks, Tf, Ni) and the dissolve (d, Tr); Ks/Ns and Pm/Pr as a glossy lobe shaded as
// diffuse. Everything it cannot honour is one warning naming the material's file and line; bad
// values are errors at their lines. `prefix` names the material ("<obj stem>/").
Material material_from_mtl(Context& ctx, const tinyobj::material_t& source, const MtlRecord& record,
                           const std::string& prefix);

}  // namespace r2m::scene::loading
