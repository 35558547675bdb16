#pragma once
// Triangulating a mesh file's polygons (OBJ faces of four or more corners), convex or not.
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include <glm/glm.hpp>

namespace r2m::scene {

struct PolygonTriangulation {
  std::vector<std::array<std::uint32_t, 3>> triangles;  // corner indices, in the polygon's winding
  // False when ear clipping found no ear at some step, which only a polygon that crosses itself
  // can cause: it then cut the corner that bulged most, so the cover is approximate. (Not every
  // crossing polygon is caught: a pentagram is clipped into its three overlapping ears.)
  bool simple = true;
};

// In the polygon's best-fit plane (Newell's normal): a convex polygon is fanned from its first
// corner (the triangles OBJ faces always had); any other is ear-clipped, n - 2 triangles for n
// corners that cover it exactly when it is simple, whatever its concavities. Corners on a
// straight edge give no sliver. Fans a polygon with no area (its triangles are degenerate).
PolygonTriangulation triangulate_polygon(std::span<const glm::vec3> corners);

}  // namespace r2m::scene
