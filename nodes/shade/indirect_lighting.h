#pragma once
// Indirect light from VPLs at G-buffer points (ALGORITHMS.md §3.2, §4): what cached_indirect,
// lightcut_constant and brute_force share, so the three differ only in how they pick lights.
//
// All three evaluate the same terms as nodes/light/lightcut.h (material ρ/π, cos θ_x, the
// oriented-cosine G with the distance clamp d ≥ d_min, and Embree visibility), and they cast
// shadow rays the same way: from the point offset along its geometric normal, stopping short
// of the light, so a lightcut and the brute-force sum over the same VPLs differ only by the
// lightcut approximation.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "graph/band.h"
#include "nodes/accel/accel.h"
#include "nodes/camera/gbuffer.h"
#include "nodes/light/lightcut.h"
#include "nodes/light/vpl.h"

namespace r2m::shade {

// Visibility for the lightcut library: a shadow ray from a surface point to a light.
class SurfaceVisibility {
 public:
  SurfaceVisibility(const accel::AccelState& accel, const glm::vec3& geometric_normal, float offset)
      : accel_(&accel), normal_offset_(geometric_normal * offset), offset_(offset) {}

  bool operator()(const glm::vec3& from, const glm::vec3& to) const {
    const glm::vec3 origin = from + normal_offset_;
    const glm::vec3 ray = to - origin;
    const float length = glm::length(ray);
    // A light within the offset has nothing between it and the point that a ray could find.
    if (!(length > 2.0f * offset_)) return true;
    // The VPL sits on a surface: stop short of it, or it would shadow itself.
    return !accel_->occluded(origin, ray, 0.0f, 1.0f - offset_ / length);
  }

 private:
  const accel::AccelState* accel_;
  glm::vec3 normal_offset_;
  float offset_;
};

// Lights as flat arrays (geometry + intensity), the form the packet loop reads. Built once per
// frame from the tree's leaves or from a loose VPL list (normalised as the tree does).
struct LightArrays {
  std::vector<light::EmitterGeometry> emitters;
  std::vector<glm::vec3> intensities;
  std::size_t size() const { return emitters.size(); }
  bool empty() const { return emitters.empty(); }
};
LightArrays light_arrays_of(const light::LightTree& tree);
LightArrays light_arrays_of(std::span<const light::Vpl> lights);

// Σ I · cos θ_x · G · V over every light, in light order and in double (the exact sum
// light::evaluate_brute_force forms), shadow rays traced as 16-wide Embree packets. Adds to
// `total`; returns the shadow rays cast. `emitters[i]` shines with `intensities[i]`.
std::uint32_t sum_lights(const accel::AccelState& accel, std::span<const light::EmitterGeometry> emitters,
                         std::span<const glm::vec3> intensities, const glm::vec3& position,
                         const glm::vec3& shading_normal, const glm::vec3& geometric_normal,
                         float min_distance_squared, float offset, glm::dvec3& total);
inline std::uint32_t sum_lights(const accel::AccelState& accel, const LightArrays& lights, const glm::vec3& position,
                                const glm::vec3& shading_normal, const glm::vec3& geometric_normal,
                                float min_distance_squared, float offset, glm::dvec3& total) {
  return sum_lights(accel, lights.emitters, lights.intensities, position, shading_normal, geometric_normal,
                    min_distance_squared, offset, total);
}

// Per-thread storage of surface_lightcut: nothing is allocated once it has grown.
struct LightcutWorkspace {
  light::LightcutScratch scratch;
  std::vector<light::EmitterGeometry> cut_emitters;  // the cut's representatives ...
  std::vector<glm::vec3> cut_intensities;            // ... and their clusters' intensities
};

// One lightcut at a surface point (light::evaluate_lightcut's estimate and statistics). With
// an absolute threshold the cut does not depend on visibility: it is chosen first
// (light::select_cut) and its shadow rays are traced as 16-wide packets from the one origin,
// instead of one by one between heap steps. The relative rule needs each ray's answer before
// its next step and stays sequential.
light::LightcutResult surface_lightcut(const accel::AccelState& accel, const light::LightTree& tree,
                                       const light::ShadingPoint& point, const glm::vec3& geometric_normal,
                                       const light::LightcutOptions& options, float threshold, float ray_offset,
                                       float luminance_outside_tree, LightcutWorkspace& workspace);

// The shading point of a G-buffer pixel (only for pixels that hit something).
inline light::ShadingPoint shading_point(const camera::GBuffer& gbuffer, std::size_t pixel) {
  return {gbuffer.position[pixel], gbuffer.shading_normal[pixel], gbuffer.albedo[pixel]};
}

// The world size of one pixel at a view depth (vertical pixel pitch on a plane facing the camera).
inline float pixel_size_at(const camera::GBuffer& gbuffer, float view_depth) {
  return 2.0f * view_depth * std::tan(0.5f * gbuffer.camera.fov_y) / static_cast<float>(gbuffer.height);
}

// Bias compensation of the distance clamp (Kollig and Keller 2004): the share 1 − d²/d_min²
// of their light that the clamp takes from the VPLs closer than d_min to a point, found again
// by `rays` cosine-distributed rays per pixel no longer than d_min (beyond it nothing was
// clamped). At each surface y such a ray finds, the light y reflects toward the point: its
// direct light from `emitter_samples` (as direct_light's) and its VPL light, either every VPL
// of `lights` or a lightcut of `tree` with `lightcut` (then `lights` holds the lights outside
// the tree, e.g. the dynamic VPLs, summed at y in full). The light at y is clamped in turn
// (one level, not recursive) and carries all the VPLs' bounces, so a compensated path may have
// one bounce more than photon_trace's `bounces`. Each pixel's rays come from its own
// path_trace streams: the same bits for any thread count. Adds to `radiance`; returns the
// rays cast (compensation rays and every shadow ray at their hits).
struct ClampCompensation {
  const accel::AccelState* accel = nullptr;
  const camera::GBuffer* gbuffer = nullptr;
  const LightArrays* lights = nullptr;     // summed in full at each hit (may be null)
  const light::LightTree* tree = nullptr;  // a lightcut at each hit (may be null)
  light::LightcutOptions lightcut;         // its options, when `tree` is given
  std::span<const light::Vpl> emitter_samples;
  float min_distance = 0.0f;  // d_min, scene units: the clamp being compensated
  float ray_offset = 0.0f;
  int rays = 0;
  graph::RowBand rows;
};
std::uint64_t compensate_clamp(const ClampCompensation& inputs, std::span<glm::vec3> radiance);

// Per-pixel results of a shading pass, and their statistics.
struct ShadingStatistics {
  std::uint64_t shading_points = 0;  // lightcuts evaluated (pixels, or cache records)
  std::uint64_t cut_size_sum = 0;    // integer sums: the same whatever the thread count
  std::uint32_t max_cut_size = 0;
  std::uint64_t shadow_rays = 0;
  std::uint64_t walks = 0;  // tree walks of the tile lightcuts (search and shading)
  double mean_cut_size() const {
    return shading_points ? static_cast<double>(cut_size_sum) / static_cast<double>(shading_points) : 0.0;
  }
  void add(const ShadingStatistics& other) {
    shading_points += other.shading_points;
    cut_size_sum += other.cut_size_sum;
    max_cut_size = std::max(max_cut_size, other.max_cut_size);
    shadow_rays += other.shadow_rays;
    walks += other.walks;
  }
};

// The ΔY (luminance of radiance) that steers a pixel's lightcut, or light::kRelativeThreshold
// for the relative rule. Empty span: every pixel uses the relative rule.
struct PixelLightcutInputs {
  const accel::AccelState* accel = nullptr;
  const camera::GBuffer* gbuffer = nullptr;
  const light::LightTree* tree = nullptr;
  light::LightcutOptions options;
  float ray_offset = 0.0f;
  std::span<const float> pixel_thresholds;
  // The pixels' direct radiance (empty: none known). With what `radiance` already holds (e.g.
  // dynamic-object VPLs) it is the light outside the tree that the relative rule counts.
  std::span<const glm::vec3> direct_radiance;
  graph::RowBand rows;  // only these rows are shaded (a node rendering by band); default all
  // The pixels refined together, within a macroblock: width x height ≤ 16. The image does not
  // depend on it (a point's cut is its own), only the speed does.
  struct Tile {
    int width = 4, height = 4;
  } tile;
  // Per pixel, where its search may start (TilePoints::guess: the previous frame's frontier
  // ratio carried along the motion; ≤ 0: none), and where each pixel's cut ended (the ratio;
  // empty: not kept).
  std::span<const float> guesses;
  std::span<float> frontiers;
  // Pixels not to shade (their result comes from elsewhere, e.g. shade::PixelReuse); empty: none.
  std::span<const std::uint8_t> skip;
  // Per shaded pixel, the smallest ΔY its cut meets the rule for (TileCuts::meets); empty: not kept.
  std::span<float> meets;
};

// A lightcut at every hit pixel: `radiance` gets ρ/π·Σ (added), `cut_sizes` each pixel's cut.
// The relative rule takes 2 % of the pixel's whole luminance: direct_radiance + what
// `radiance` holds on entry + the cut's estimate. One task per 16x16 macroblock, whose tiles
// are cut together (shade::TileLightcut).
ShadingStatistics lightcut_pixels(const PixelLightcutInputs& inputs, std::span<glm::vec3> radiance,
                                  std::span<float> cut_sizes);

// Every light of `lights` at every hit pixel of `rows`, shadow rays as packets; `radiance`
// gets ρ/π·Σ (added). Statistics count the lights as the cut size.
ShadingStatistics all_lights_pixels(const accel::AccelState& accel, const camera::GBuffer& gbuffer,
                                    const LightArrays& lights, float min_distance, float ray_offset,
                                    std::span<glm::vec3> radiance, graph::RowBand rows = {});

}  // namespace r2m::shade
