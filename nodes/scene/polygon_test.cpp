#include "nodes/scene/polygon.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace r2m::scene {
namespace {

double area2(const glm::dvec2& a, const glm::dvec2& b, const glm::dvec2& c) {
  return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
}

double polygon_area(const std::vector<glm::vec3>& p) {
  double twice = 0.0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const glm::vec3 a = p[k], b = p[(k + 1) % p.size()];
    twice += static_cast<double>(a.x) * b.y - static_cast<double>(b.x) * a.y;
  }
  return 0.5 * twice;
}

bool inside(const std::vector<glm::vec3>& polygon, glm::dvec2 q) {
  bool in = false;
  for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    const glm::dvec2 a(polygon[i].x, polygon[i].y), b(polygon[j].x, polygon[j].y);
    if ((a.y > q.y) != (b.y > q.y) && q.x < (b.x - a.x) * (q.y - a.y) / (b.y - a.y) + a.x) in = !in;
  }
  return in;
}

// A triangulation of a simple polygon in the z = 0 plane is exact when its triangles keep the
// winding, add up to the polygon's area, and each lies inside the polygon.
void expect_exact_cover(const std::vector<glm::vec3>& polygon) {
  const PolygonTriangulation t = triangulate_polygon(polygon);
  EXPECT_TRUE(t.simple);
  double sum = 0.0;
  for (const auto& tri : t.triangles) {
    const glm::dvec2 a(polygon[tri[0]].x, polygon[tri[0]].y), b(polygon[tri[1]].x, polygon[tri[1]].y),
        c(polygon[tri[2]].x, polygon[tri[2]].y);
    const double twice = area2(a, b, c);
    EXPECT_GT(twice, 0.0) << "a triangle is reversed or degenerate";
    sum += 0.5 * twice;
    EXPECT_TRUE(inside(polygon, (a + b + c) / 3.0)) << "a triangle lies outside the polygon";
  }
  EXPECT_NEAR(sum, polygon_area(polygon), 1e-9 * std::abs(polygon_area(polygon)) + 1e-12);
}

TEST(PolygonTriangulation, ConvexQuadAndPentagon) {
  expect_exact_cover({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}});
  expect_exact_cover({{0, 0, 0}, {2, 0, 0}, {3, 1, 0}, {1, 2, 0}, {-1, 1, 0}});
}

TEST(PolygonTriangulation, ConcaveSixSidedLShapeIsCoveredExactly) {
  // A fan from corner 0 would cover the notch (and leave part of the L): the bug this replaces.
  const std::vector<glm::vec3> l_shape = {{0, 0, 0}, {2, 0, 0}, {2, 1, 0}, {1, 1, 0}, {1, 2, 0}, {0, 2, 0}};
  expect_exact_cover(l_shape);
  // The notch at corner 3 first: a fan from the reflex corner's neighbour goes outside.
  const std::vector<glm::vec3> rotated = {{1, 1, 0}, {1, 2, 0}, {0, 2, 0}, {0, 0, 0}, {2, 0, 0}, {2, 1, 0}};
  expect_exact_cover(rotated);
}

TEST(PolygonTriangulation, CombsStarsAndCollinearCorners) {
  std::vector<glm::vec3> comb = {{0, 0, 0}, {5, 0, 0}, {5, 3, 0}};
  for (int tooth = 4; tooth >= 0; --tooth) {
    comb.push_back({tooth + 0.75f, 3, 0});
    comb.push_back({tooth + 0.5f, 1, 0});
    comb.push_back({tooth + 0.25f, 3, 0});
  }
  comb.push_back({0, 3, 0});
  expect_exact_cover(comb);
  std::vector<glm::vec3> star;
  for (int k = 0; k < 10; ++k) {
    const float angle = static_cast<float>(k) * 0.6283185f, radius = k % 2 ? 0.4f : 1.0f;
    star.push_back({radius * std::cos(angle), radius * std::sin(angle), 0});
  }
  expect_exact_cover(star);
  // A corner halfway along an edge adds no sliver.
  const std::vector<glm::vec3> square = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {2, 2, 0}, {0, 2, 0}};
  expect_exact_cover(square);
  EXPECT_EQ(triangulate_polygon(square).triangles.size(), 2u);
}

TEST(PolygonTriangulation, ClockwiseAndTiltedPolygonsKeepTheirWinding) {
  // Clockwise seen from +z: the triangles' normals must point down as the polygon's does.
  const std::vector<glm::vec3> clockwise = {{0, 2, 0}, {1, 2, 0}, {1, 1, 0}, {2, 1, 0}, {2, 0, 0}, {0, 0, 0}};
  const PolygonTriangulation t = triangulate_polygon(clockwise);
  ASSERT_EQ(t.triangles.size(), 4u);
  for (const auto& tri : t.triangles) {
    const glm::vec3 n = glm::cross(clockwise[tri[1]] - clockwise[tri[0]], clockwise[tri[2]] - clockwise[tri[0]]);
    EXPECT_LT(n.z, 0.0f);
  }
  // The L in a tilted plane: the projection must not matter.
  const glm::mat3 tilt = glm::mat3(glm::vec3(0.8f, 0.0f, 0.6f), glm::vec3(0.0f, 1.0f, 0.0f), glm::vec3(-0.6f, 0.0f, 0.8f));
  std::vector<glm::vec3> tilted;
  for (const glm::vec3& p : std::vector<glm::vec3>{{0, 0, 0}, {2, 0, 0}, {2, 1, 0}, {1, 1, 0}, {1, 2, 0}, {0, 2, 0}})
    tilted.push_back(tilt * p);
  const PolygonTriangulation u = triangulate_polygon(tilted);
  ASSERT_EQ(u.triangles.size(), 4u);
  float area = 0.0f;
  for (const auto& tri : u.triangles)
    area += 0.5f * glm::length(glm::cross(tilted[tri[1]] - tilted[tri[0]], tilted[tri[2]] - tilted[tri[0]]));
  EXPECT_NEAR(area, 3.0f, 1e-5f);
}

TEST(PolygonTriangulation, RandomStarShapedPolygonsAreCoveredExactly) {
  std::mt19937 random(17);
  std::uniform_real_distribution<float> radius(0.2f, 1.0f);
  for (int trial = 0; trial < 200; ++trial) {
    const int n = 4 + trial % 20;
    std::vector<glm::vec3> polygon;
    for (int k = 0; k < n; ++k) {
      const float angle = 6.2831853f * static_cast<float>(k) / static_cast<float>(n);
      const float r = radius(random);
      polygon.push_back({r * std::cos(angle), r * std::sin(angle), 0});
    }
    SCOPED_TRACE(trial);
    expect_exact_cover(polygon);
  }
}

TEST(PolygonTriangulation, SelfCrossingPolygonsStillEnd) {
  const std::vector<glm::vec3> bowtie = {{0, 0, 0}, {2, 2, 0}, {2, 0, 0}, {0, 2, 0}};
  EXPECT_LE(triangulate_polygon(bowtie).triangles.size(), 2u);
  std::vector<glm::vec3> pentagram;
  for (int k = 0; k < 5; ++k) {
    const float angle = 6.2831853f * static_cast<float>((2 * k) % 5) / 5.0f;
    pentagram.push_back({std::cos(angle), std::sin(angle), 0});
  }
  EXPECT_LE(triangulate_polygon(pentagram).triangles.size(), 3u);
}

TEST(PolygonTriangulation, ConvexFacesAreFannedFromTheirFirstCorner) {
  // The diagonals OBJ quads always had (0-2), so that the models' triangles, and so their
  // images, do not change; ear clipping would cut the ear at corner 0 and take diagonal 1-3.
  const std::vector<glm::vec3> quad = {{0, 0, 0}, {2, 0, 0}, {2.5f, 1, 0}, {0, 1, 0}};
  const PolygonTriangulation t = triangulate_polygon(quad);
  ASSERT_EQ(t.triangles.size(), 2u);
  EXPECT_EQ(t.triangles[0], (std::array<std::uint32_t, 3>{0, 1, 2}));
  EXPECT_EQ(t.triangles[1], (std::array<std::uint32_t, 3>{0, 2, 3}));
}

}  // namespace
}  // namespace r2m::scene
