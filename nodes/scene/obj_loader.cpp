// Wavefront OBJ meshes (tinyobjloader) with their MTL materials (mtl_materials.cpp). Polygons
// are ear-clipped (polygon.h). tinyobjloader reports no lines, so a pass over the files supplies
// them: every error names the OBJ or MTL file and line, the faces' materials are checked against
// the MTLs, and a face that would silently turn grey is an error.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <unordered_map>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>
#include <tiny_obj_loader.h>

#include "nodes/scene/loader_internal.h"
#include "nodes/scene/mtl_materials.h"
#include "nodes/scene/polygon.h"

namespace r2m::scene::loading {

namespace fs = std::filesystem;

namespace {

struct NamedLine {
  std::string name;
  int line = 0;
};

// What tinyobjloader does not say: the lines of the 'v' and 'f' records, the first non-finite
// vertex (it reads "nan" as 0), the mtllib files named and each face's usemtl.
struct ObjScan {
  std::vector<std::uint32_t> vertex_lines;
  std::vector<std::uint32_t> face_lines;      // faces of three or more corners, as tinyobjloader keeps them
  std::vector<int> face_usemtl;               // per face: index into usemtl, or -1 before any
  std::vector<NamedLine> usemtl;              // every usemtl statement
  std::vector<NamedLine> mtllib;              // one per file named
};

std::string first_word(const std::string& text) {
  const std::size_t begin = text.find_first_not_of(" \t");
  if (begin == std::string::npos) return "";
  const std::size_t end = text.find_first_of(" \t\r", begin);
  return text.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
}

ObjScan scan_obj(const fs::path& path) {
  ObjScan scan;
  std::ifstream in(path, std::ios::binary);
  std::string line;
  std::uint32_t number = 0;
  int current_usemtl = -1;
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::size_t i = line.find_first_not_of(" \t");
    if (i == std::string::npos || i + 1 >= line.size()) continue;
    const bool spaced = line[i + 1] == ' ' || line[i + 1] == '\t';
    if (line[i] == 'v' && spaced) {
      scan.vertex_lines.push_back(number);
      const char* p = line.c_str() + i + 1;
      for (int component = 0; component < 3; ++component) {
        char* end = nullptr;
        const float value = std::strtof(p, &end);
        if (end == p) break;
        if (!std::isfinite(value))
          throw SceneError(path.string(), static_cast<int>(number), 0,
                           fmt::format("vertex {} has a non-finite coordinate", scan.vertex_lines.size()));
        p = end;
      }
    } else if (line[i] == 'f' && spaced) {
      std::istringstream corners(line.substr(i + 2));
      int count = 0;
      for (std::string corner; corners >> corner;) ++count;
      if (count < 3) continue;
      scan.face_lines.push_back(number);
      scan.face_usemtl.push_back(current_usemtl);
    } else if (line.compare(i, 7, "usemtl ") == 0 || line.compare(i, 7, "usemtl\t") == 0) {
      scan.usemtl.push_back({first_word(line.substr(i + 7)), static_cast<int>(number)});
      current_usemtl = static_cast<int>(scan.usemtl.size()) - 1;
    } else if (line.compare(i, 7, "mtllib ") == 0 || line.compare(i, 7, "mtllib\t") == 0) {
      std::istringstream names(line.substr(i + 7));
      for (std::string name; names >> name;) scan.mtllib.push_back({name, static_cast<int>(number)});
    }
  }
  return scan;
}

// A welded vertex: position, texture coordinate and normal indices of an OBJ corner.
struct WeldKey {
  std::uint32_t vertex;
  std::int32_t texcoord;
  std::uint64_t normal;
  bool operator==(const WeldKey&) const = default;
};

struct WeldKeyHash {
  std::size_t operator()(const WeldKey& k) const {
    std::uint64_t h = k.vertex * 0x9E3779B97F4A7C15ull;
    h ^= (static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.texcoord)) + 0x632BE59BD9B4E019ull) * 0xC2B2AE3D27D4EB4Full;
    h ^= (k.normal + 0x165667B19E3779F9ull) * 0xD6E8FEB86659FD93ull;
    return static_cast<std::size_t>(h ^ (h >> 29));
  }
};

std::string quoted(const std::vector<std::string>& names) {
  std::string list;
  for (const std::string& n : names) list += (list.empty() ? "'" : ", '") + n + "'";
  return list;
}

}  // namespace

TriangleMesh load_obj(Context& ctx, const fs::path& path, const MeshAssignment& assignment) {
  const std::string file = path.string();
  const ObjScan scan = scan_obj(path);

  // The MTL files, found as tinyobjloader finds them (beside the OBJ), and where their
  // materials are.
  std::vector<MtlRecord> records;
  std::vector<NamedLine> missing_mtl;
  std::vector<std::string> mtl_files;
  for (const NamedLine& lib : scan.mtllib) {
    const fs::path mtl = path.parent_path() / lib.name;
    std::error_code unusable_name;
    if (!fs::exists(mtl, unusable_name)) {
      missing_mtl.push_back(lib);
      continue;
    }
    mtl_files.push_back(mtl.string());
    std::vector<MtlRecord> scanned = scan_mtl(ctx, mtl);
    records.insert(records.end(), scanned.begin(), scanned.end());
  }

  tinyobj::ObjReaderConfig config;
  config.triangulate = false;
  config.vertex_color = false;
  config.mtl_search_path = path.parent_path().string();
  tinyobj::ObjReader reader;
  if (!reader.ParseFromFile(file, config)) throw SceneError(file, 0, 0, "cannot parse OBJ: " + reader.Error());
  if (!reader.Warning().empty()) {
    std::istringstream warnings(reader.Warning());
    for (std::string w; std::getline(warnings, w);) {
      // Missing MTL files and materials are reported below, with their lines.
      if (w.empty() || w.find("not found in .mtl") != std::string::npos || w.find("Material file [") != std::string::npos)
        continue;
      warn(ctx, file + ": " + w);
    }
  }
  const tinyobj::attrib_t& attrib = reader.GetAttrib();
  const auto& shapes = reader.GetShapes();
  const auto& file_materials = reader.GetMaterials();

  // File material -> scene material: the override table first, else converted from the MTL.
  // tinyobjloader appends the MTLs' blocks in order, as scan_mtl reads them.
  std::map<std::string, std::uint32_t> by_file_name;
  std::vector<std::uint32_t> material_map(file_materials.size());
  const std::string prefix = path.stem().string() + "/";
  for (std::size_t m = 0; m < file_materials.size(); ++m) {
    const tinyobj::material_t& source = file_materials[m];
    if (auto it = assignment.by_name.find(source.name); it != assignment.by_name.end()) {
      material_map[m] = it->second;
    } else if (assignment.all) {
      material_map[m] = *assignment.all;
    } else {
      MtlRecord record{source.name, {mtl_files.empty() ? file : mtl_files.front(), 0, 0}, {}};
      if (m < records.size() && records[m].name == source.name) record = records[m];
      material_map[m] = add_material(ctx, material_from_mtl(ctx, source, record, prefix));
    }
    by_file_name.try_emplace(source.name, material_map[m]);
  }

  std::vector<std::string> names;  // what `materials:` keys may name
  for (const tinyobj::material_t& m : file_materials) names.push_back(m.name);
  for (const NamedLine& use : scan.usemtl)
    if (std::find(names.begin(), names.end(), use.name) == names.end()) names.push_back(use.name);
  check_assignment_names(ctx, assignment, names, file);

  TriangleMesh mesh;
  const std::size_t vertex_count = attrib.vertices.size() / 3;
  const std::size_t normal_count = attrib.normals.size() / 3;
  const std::size_t uv_count = attrib.texcoords.size() / 2;
  // Welds (position, normal, uv) triples; faces without normals get flat ones, keyed by face.
  std::unordered_map<WeldKey, std::uint32_t, WeldKeyHash> welded;
  welded.reserve(vertex_count * 2);
  std::size_t face_number = 0;
  std::vector<std::uint32_t> corners;
  std::vector<glm::vec3> corner_positions;
  // Faces whose usemtl no MTL defines and nothing in the scene assigns: grey, which the user
  // must hear of. Per usemtl statement.
  std::map<int, std::size_t> grey_faces;
  std::size_t not_simple = 0;
  int first_not_simple_line = 0;
  for (const tinyobj::shape_t& shape : shapes) {
    std::size_t offset = 0;
    for (std::size_t f = 0; f < shape.mesh.num_face_vertices.size(); ++f, ++face_number) {
      const int face_line = face_number < scan.face_lines.size() ? static_cast<int>(scan.face_lines[face_number]) : 0;
      const std::size_t count = shape.mesh.num_face_vertices[f];
      bool has_normals = true;
      for (std::size_t k = 0; k < count; ++k) {
        const tinyobj::index_t idx = shape.mesh.indices[offset + k];
        if (idx.vertex_index < 0 || static_cast<std::size_t>(idx.vertex_index) >= vertex_count)
          throw SceneError(file, face_line, 0,
                           fmt::format("face vertex index {} out of range (the file has {} vertices)",
                                       idx.vertex_index + 1, vertex_count));
        if (idx.normal_index >= 0 && static_cast<std::size_t>(idx.normal_index) >= normal_count)
          throw SceneError(file, face_line, 0,
                           fmt::format("face normal index {} out of range (the file has {} normals)",
                                       idx.normal_index + 1, normal_count));
        if (idx.texcoord_index >= 0 && static_cast<std::size_t>(idx.texcoord_index) >= uv_count)
          throw SceneError(file, face_line, 0,
                           fmt::format("face texture coordinate index {} out of range (the file has {})",
                                       idx.texcoord_index + 1, uv_count));
        if (idx.normal_index < 0) has_normals = false;
      }
      auto position = [&](std::size_t k) {
        const int v = shape.mesh.indices[offset + k].vertex_index;
        return glm::vec3(attrib.vertices[3 * v], attrib.vertices[3 * v + 1], attrib.vertices[3 * v + 2]);
      };
      corners.clear();
      corner_positions.clear();
      for (std::size_t k = 0; k < count; ++k) corner_positions.push_back(position(k));
      glm::vec3 flat_normal(0.0f);
      if (!has_normals && count >= 3) {
        // Newell's method: a polygon normal robust to a degenerate first corner.
        for (std::size_t k = 0; k < count; ++k) {
          const glm::vec3 a = corner_positions[k], b = corner_positions[(k + 1) % count];
          flat_normal += glm::vec3((a.y - b.y) * (a.z + b.z), (a.z - b.z) * (a.x + b.x), (a.x - b.x) * (a.y + b.y));
        }
      }
      for (std::size_t k = 0; k < count; ++k) {
        const tinyobj::index_t idx = shape.mesh.indices[offset + k];
        // Flat-normal corners are keyed by their face so they never weld across faces.
        const WeldKey key{static_cast<std::uint32_t>(idx.vertex_index), static_cast<std::int32_t>(idx.texcoord_index),
                          has_normals ? static_cast<std::uint64_t>(idx.normal_index)
                                      : (std::uint64_t{1} << 40) + face_number};
        auto [it, inserted] = welded.try_emplace(key, static_cast<std::uint32_t>(mesh.positions.size()));
        if (inserted) {
          mesh.positions.push_back(corner_positions[k]);
          if (has_normals) {
            const int n = idx.normal_index;
            mesh.normals.emplace_back(attrib.normals[3 * n], attrib.normals[3 * n + 1], attrib.normals[3 * n + 2]);
          } else {
            mesh.normals.push_back(flat_normal);
          }
          if (idx.texcoord_index >= 0) {
            const int t = idx.texcoord_index;
            mesh.uvs.emplace_back(attrib.texcoords[2 * t], attrib.texcoords[2 * t + 1]);
          } else {
            mesh.uvs.emplace_back(0.0f);
          }
        }
        corners.push_back(it->second);
      }

      // The face's material: `material:`, else its file material (through `materials:`).
      const int file_material = f < shape.mesh.material_ids.size() ? shape.mesh.material_ids[f] : -1;
      const int usemtl = face_number < scan.face_usemtl.size() ? scan.face_usemtl[face_number] : -1;
      std::optional<std::uint32_t> material;
      if (assignment.all) {
        material = *assignment.all;
      } else if (file_material >= 0 && static_cast<std::size_t>(file_material) < material_map.size()) {
        material = material_map[static_cast<std::size_t>(file_material)];
      } else if (usemtl >= 0) {
        const std::string& name = scan.usemtl[static_cast<std::size_t>(usemtl)].name;
        if (auto it = assignment.by_name.find(name); it != assignment.by_name.end()) material = it->second;
        else if (auto known = by_file_name.find(name); known != by_file_name.end()) material = known->second;
      }

      const PolygonTriangulation polygon = triangulate_polygon(corner_positions);
      if (!polygon.simple && not_simple++ == 0) first_not_simple_line = face_line;
      bool grey = false;
      for (const auto& t : polygon.triangles) {
        mesh.triangles.emplace_back(corners[t[0]], corners[t[1]], corners[t[2]]);
        std::optional<std::uint32_t> chosen = material;
        if (!assignment.rules.empty()) {
          const glm::vec3 p0 = corner_positions[t[0]], p1 = corner_positions[t[1]], p2 = corner_positions[t[2]];
          const glm::vec3 centroid = (p0 + p1 + p2) / 3.0f;
          glm::vec3 normal = glm::cross(p1 - p0, p2 - p0);
          const float length = glm::length(normal);
          normal = length > 0.0f ? normal / length : glm::vec3(0.0f);
          for (const MaterialRule& rule : assignment.rules) {
            if (rule.matches(centroid, normal, shape.name)) {
              chosen = rule.material;
              break;
            }
          }
        }
        if (!chosen) grey = true;
        mesh.triangle_materials.push_back(chosen ? *chosen : default_material(ctx));
      }
      if (grey && usemtl >= 0) ++grey_faces[usemtl];
      offset += count;
    }
  }
  if (not_simple > 0)
    warn(ctx, fmt::format("{}:{}: {} polygon{} cross{} itself; triangulated approximately", file, first_not_simple_line,
                          not_simple, not_simple == 1 ? "" : "s", not_simple == 1 ? "es" : ""));

  // Materials the faces name but nothing defines. With an MTL missing, the faces it would have
  // coloured are grey: an error at its mtllib line when some are, a warning when the scene
  // assigns all of them anyway.
  std::map<std::string, std::size_t> grey_by_name;
  std::map<std::string, int> first_use;
  for (const auto& [use, faces] : grey_faces) {
    grey_by_name[scan.usemtl[static_cast<std::size_t>(use)].name] += faces;
    first_use.try_emplace(scan.usemtl[static_cast<std::size_t>(use)].name, scan.usemtl[static_cast<std::size_t>(use)].line);
  }
  std::size_t grey_total = 0;
  std::vector<std::string> grey_names;
  for (const auto& [name, faces] : grey_by_name) {
    grey_total += faces;
    grey_names.push_back(name);
  }
  for (const NamedLine& lib : missing_mtl) {
    const std::string message = fmt::format("mtllib '{}' not found (searched {})", lib.name, path.parent_path().string());
    if (grey_by_name.empty())
      warn(ctx, fmt::format("{}:{}: {}; no face needs it (the scene assigns them all, or they name no material)", file, lib.line, message));
    else
      defer_error(ctx, {file, lib.line, 0},
                  fmt::format("{}: {} face{} would be grey and could not emit light (their materials are {}; "
                              "assign them with `materials:` or `material:`)",
                              message, grey_total, grey_total == 1 ? "" : "s", quoted(grey_names)));
  }
  if (missing_mtl.empty()) {
    std::vector<std::string> defined;
    for (const tinyobj::material_t& m : file_materials) defined.push_back(m.name);
    for (const auto& [name, faces] : grey_by_name)
      defer_error(ctx, {file, first_use[name], 0},
                  fmt::format("usemtl '{}': no MTL defines it ({}); its {} face{} would be grey (assign it with "
                              "`materials:` or `material:`)",
                              name,
                              mtl_files.empty() ? std::string("the OBJ names no mtllib")
                                                : fmt::format("{} has {}", fmt::join(mtl_files, ", "),
                                                              defined.empty() ? "none" : quoted(defined)),
                              faces, faces == 1 ? "" : "s"));
  }
  return mesh;
}

}  // namespace r2m::scene::loading
