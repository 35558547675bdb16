#include "nodes/scene/polygon.h"

#include <cmath>
#include <limits>
#include <numbers>

namespace r2m::scene {

namespace {

double cross2(const glm::dvec2& a, const glm::dvec2& b, const glm::dvec2& c) {
  return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
}

// Inside or on the boundary of the counter-clockwise triangle (a, b, c).
bool in_triangle(const glm::dvec2& p, const glm::dvec2& a, const glm::dvec2& b, const glm::dvec2& c) {
  return cross2(a, b, p) >= 0.0 && cross2(b, c, p) >= 0.0 && cross2(c, a, p) >= 0.0;
}

}  // namespace

PolygonTriangulation triangulate_polygon(std::span<const glm::vec3> corners) {
  PolygonTriangulation result;
  const std::size_t n = corners.size();
  if (n < 3) return result;
  auto fan = [&] {
    for (std::uint32_t k = 1; k + 1 < n; ++k) result.triangles.push_back({0, k, k + 1});
  };
  if (n == 3) {
    fan();
    return result;
  }
  // Newell's normal: robust to collinear and slightly non-planar corners.
  glm::dvec3 normal(0.0);
  for (std::size_t k = 0; k < n; ++k) {
    const glm::dvec3 a(corners[k]), b(corners[(k + 1) % n]);
    normal += glm::dvec3((a.y - b.y) * (a.z + b.z), (a.z - b.z) * (a.x + b.x), (a.x - b.x) * (a.y + b.y));
  }
  const glm::dvec3 magnitude = glm::abs(normal);
  if (!(magnitude.x + magnitude.y + magnitude.z > 0.0) || !std::isfinite(magnitude.x + magnitude.y + magnitude.z)) {
    fan();
    return result;
  }
  // Project along the normal's largest axis, ordered so the polygon is counter-clockwise.
  const int axis = magnitude.x >= magnitude.y && magnitude.x >= magnitude.z ? 0 : magnitude.y >= magnitude.z ? 1 : 2;
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  const bool flip = normal[axis] < 0.0;
  std::vector<glm::dvec2> points(n);
  for (std::size_t k = 0; k < n; ++k) {
    const glm::dvec3 p(corners[k]);
    points[k] = flip ? glm::dvec2(p[v], p[u]) : glm::dvec2(p[u], p[v]);
  }

  // A convex polygon is fanned from its first corner, as OBJ faces always were: the models'
  // quads keep their diagonals (and their images) bit for bit. Corners on a straight edge would
  // give the fan zero-area triangles, which are left out. Convex: no right turn, and the turns
  // add up to one revolution (a pentagram turns left throughout, twice round).
  bool convex = true;
  double turning = 0.0;
  for (std::size_t j = 0; j < n && convex; ++j) {
    const glm::dvec2 a = points[(j + n - 1) % n], b = points[j], c = points[(j + 1) % n];
    const double turn = cross2(a, b, c);
    if (turn < 0.0) convex = false;
    turning += std::atan2(turn, glm::dot(b - a, c - b));
  }
  if (convex && std::abs(turning - 2.0 * std::numbers::pi) < 1e-3) {
    for (std::uint32_t k = 1; k + 1 < n; ++k)
      if (cross2(points[0], points[k], points[k + 1]) != 0.0) result.triangles.push_back({0, k, k + 1});
    return result;
  }

  std::vector<std::uint32_t> ring(n);
  for (std::uint32_t k = 0; k < n; ++k) ring[k] = k;
  // Corner k of the ring is an ear when it is convex and no other corner lies in its triangle;
  // corners at the same place as the ear's own are no obstacle (a polygon touching itself).
  auto is_ear = [&](std::size_t k) {
    const std::size_t m = ring.size();
    const std::uint32_t a = ring[(k + m - 1) % m], b = ring[k], c = ring[(k + 1) % m];
    if (!(cross2(points[a], points[b], points[c]) > 0.0)) return false;
    for (std::size_t j = 0; j < m; ++j) {
      const std::uint32_t p = ring[j];
      if (p == a || p == b || p == c) continue;
      if (points[p] == points[a] || points[p] == points[b] || points[p] == points[c]) continue;
      if (in_triangle(points[p], points[a], points[b], points[c])) return false;
    }
    return true;
  };
  // Corners on a straight edge (or spikes back along it) cover no area. Dropped before any ear
  // is cut, so that no ear takes one as its tip's neighbour and adds a triangle the straight
  // edge did not need.
  for (bool dropped = true; dropped && ring.size() > 3;) {
    dropped = false;
    const std::size_t m = ring.size();
    for (std::size_t j = 0; j < m; ++j)
      if (cross2(points[ring[(j + m - 1) % m]], points[ring[j]], points[ring[(j + 1) % m]]) == 0.0) {
        ring.erase(ring.begin() + static_cast<std::ptrdiff_t>(j));
        dropped = true;
        break;
      }
  }
  std::size_t k = 0, misses = 0;
  while (ring.size() > 3) {
    const std::size_t m = ring.size();
    k %= m;
    const std::uint32_t a = ring[(k + m - 1) % m], b = ring[k], c = ring[(k + 1) % m];
    // A corner on a straight edge (or a spike back along it) covers no area: drop it.
    if (cross2(points[a], points[b], points[c]) == 0.0) {
      ring.erase(ring.begin() + static_cast<std::ptrdiff_t>(k));
      misses = 0;
      continue;
    }
    if (is_ear(k)) {
      result.triangles.push_back({a, b, c});
      ring.erase(ring.begin() + static_cast<std::ptrdiff_t>(k));
      misses = 0;
      continue;
    }
    if (++misses < m) {
      ++k;
      continue;
    }
    // No ear anywhere: the polygon is not simple. Cut the convex corner of largest area (or,
    // with none convex, any) so the loop ends.
    result.simple = false;
    std::size_t best = 0;
    double best_area = -std::numeric_limits<double>::infinity();
    for (std::size_t j = 0; j < m; ++j) {
      const double area = cross2(points[ring[(j + m - 1) % m]], points[ring[j]], points[ring[(j + 1) % m]]);
      if (area > best_area) {
        best_area = area;
        best = j;
      }
    }
    result.triangles.push_back({ring[(best + m - 1) % m], ring[best], ring[(best + 1) % m]});
    ring.erase(ring.begin() + static_cast<std::ptrdiff_t>(best));
    k = best;
    misses = 0;
  }
  if (cross2(points[ring[0]], points[ring[1]], points[ring[2]]) != 0.0) result.triangles.push_back({ring[0], ring[1], ring[2]});
  return result;
}

}  // namespace r2m::scene
