#pragma once
// An unbiased path tracer over the same scene and acceleration structure as the renderer: the
// reference that instant radiosity, lightcuts and the irradiance cache are judged against
// (ALGORITHMS.md §3.2 "Judge against an unbiased path tracer, not against the VPL sum").
//
// Light transport. Paths start at a visible point (the G-buffer's: the same point, normals
// and texture-filtered albedo the renderer shades) and continue by cosine-weighted sampling
// of the diffuse reflectance about the shading normal. At every vertex, next-event estimation
// adds every point, spot and directional light with a shadow ray, and one point on the
// emissive triangles (chosen by power, uniform in the triangle) combined by multiple importance
// sampling (power heuristic) with the emission that the next bounce's ray finds; the last
// vertex a path may have still traces that ray, for the emission alone (one ray more, and the
// light sample near edges and corners keeps its weight low). Russian
// roulette by the vertex's largest albedo channel ends paths after `roulette_after` bounces,
// the survivors' throughput divided by the survival probability, so the estimate stays
// unbiased. Emission is one-sided as everywhere in the project (the winding's front face);
// nothing is clamped: point lights keep their 1/d².
//
// Bounce count. `max_bounces` counts the indirect bounces, the vertices between the light and
// the visible point; with it the reference sums exactly the paths instant radiosity does with
// photon_trace's `bounces` of the same value (a photon's k-th hit is a VPL that lights the
// visible point over k indirect bounces).
//
// Samples. Each (pixel, sample index) has its own random stream (PCG32 seeded by a hash of
// both and the seed), so a pixel's estimate depends on nothing but its own samples: the same
// bits whatever the thread count, tile order or the number of frames it was accumulated over.
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "nodes/accel/accel.h"
#include "nodes/camera/gbuffer.h"

namespace r2m::shade {

struct PathTraceOptions {
  int max_bounces = 4;     // indirect bounces after the visible point (0: direct light only)
  int roulette_after = 2;  // bounces before Russian roulette starts
  float ray_offset = 0.0f; // scene units: origin offset along the geometric normal
  std::uint64_t seed = 0;
  // Off: emitters are found by the bounce rays alone (weight 1), point, spot and directional
  // lights still by shadow rays, which is the only way to find them. Noisier, but every path of
  // a uniformly emitting furnace then carries exactly the series' value, which makes the
  // furnace test exact; and the two estimators must agree, which checks the MIS weights.
  bool light_sampling = true;
};

// A path's random numbers: PCG32 (O'Neill 2014), one stream per pixel and sample.
class SampleStream {
 public:
  SampleStream(std::uint64_t pixel, std::uint64_t sample, std::uint64_t seed);
  float next();  // uniform in [0, 1)

 private:
  std::uint64_t state_;
  std::uint64_t increment_;
};

// Where a path starts: a visible point as the G-buffer holds it.
struct PathStart {
  glm::vec3 position{0.0f};
  glm::vec3 shading_normal{0.0f};    // unit, facing the viewer
  glm::vec3 geometric_normal{0.0f};  // unit, facing the viewer
  glm::vec3 albedo{0.0f};
};

struct PathCounts {
  std::uint64_t rays = 0;  // closest-hit and shadow rays
};

// The lights of one scene state, prepared for sampling; immutable, shared by all threads.
class PathTracer {
 public:
  PathTracer(const accel::AccelState& accel, const PathTraceOptions& options);

  // One estimate of the radiance reflected at `start` toward the viewer (its own emission not
  // included: that is exact and the caller's).
  glm::vec3 reflected(const PathStart& start, SampleStream& random, PathCounts& counts) const;

  const PathTraceOptions& options() const { return options_; }

 private:
  struct AreaLight {
    glm::vec3 corner0, edge1, edge2;  // world space
    glm::vec3 normal;                 // unit, the emitting side
    glm::vec3 radiance;
    float area = 0.0f;
    float probability = 0.0f;  // of being chosen (by luminance power)
  };

  // Σ over the lights of their incident contribution at a vertex (times cos θ), the area light
  // sampled once and weighted against the bounce's cosine pdf.
  glm::vec3 next_event(const glm::vec3& position, const glm::vec3& normal, const glm::vec3& geometric_normal,
                       SampleStream& random, PathCounts& counts) const;
  // The solid-angle pdf with which next_event would have picked direction `direction` toward
  // the point at distance `distance` on area light `light` whose cosine there is `cos_light`.
  float light_pdf(int light, float distance, float cos_light) const;
  int area_light_of(std::uint32_t object, std::uint32_t triangle) const;

  const accel::AccelState& accel_;
  PathTraceOptions options_;
  std::vector<AreaLight> area_lights_;
  std::vector<float> area_cdf_;  // inclusive, last = 1
  // Per object, per triangle: its index in area_lights_, or -1 (empty for objects that do not emit).
  std::vector<std::vector<std::int32_t>> light_of_triangle_;
};

// Per pixel, the running sums of its paths: Σ radiance and Σ luminance², over `samples` paths
// (the same count for every pixel).
struct PathEstimates {
  std::vector<glm::dvec3> sum;
  std::vector<double> luminance_squares;
  std::uint64_t samples = 0;

  void reset(std::size_t pixels);
  glm::vec3 mean(std::size_t pixel) const;
  // The variance of the pixel's mean luminance, (Σy² − (Σy)²/n) / (n (n − 1)); +inf below two
  // samples.
  double variance_of_mean(std::size_t pixel) const;
};

// Adds paths [estimates.samples, estimates.samples + count) to every visible pixel of the
// G-buffer (one path each for sample index s, from SampleStream(pixel, s, seed)), plus the
// pixel's emission toward the camera, which is exact. One task per 16x16 macroblock; each
// pixel sums its own paths in sample order, so the result does not depend on the threads.
// Returns the counts of all the paths.
PathCounts add_paths(const PathTracer& tracer, const camera::GBuffer& gbuffer, std::uint64_t count,
                     PathEstimates& estimates);

}  // namespace r2m::shade
