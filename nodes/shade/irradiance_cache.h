#pragma once
// Irradiance caching (Ward et al. 1988; ALGORITHMS.md §4) of the indirect light from the
// anchor-VPL light tree, each record evaluated by a lightcut whose stopping threshold comes
// from the perceptual threshold map (paper §3).
//
// Records live in world space and store *irradiance* E, not radiance: a pixel's indirect
// radiance is its own albedo/π × the interpolated E, so textures and geometric edges stay as
// sharp as the G-buffer. A record's validity follows Ward's error criterion,
//   ε_i(x) = |x − x_i| / R_i + sqrt(1 − n·n_i)  <  a   (a = `accuracy`),
// R_i the harmonic mean distance to the surfaces around x_i (from a fixed set of hemisphere
// rays), clamped so that a·R_i spans between min_spacing and max_spacing pixels (Tabellion
// and Lamorlette 2004: neither a record per pixel in corners nor one for a whole wall).
// Records in front of x (Ward's d_i < 0 test) are skipped. Interpolation weights are
// w_i = 1/ε_i − 1/a, which fall continuously to zero at the validity boundary, so records
// appearing or disappearing do not leave seams.
//
// Placement is deterministic: candidate pixels are visited on a hierarchy of screen grids
// (stride max_spacing, then halving down to 1); a candidate not covered by any record of the
// coarser levels (or of earlier frames) becomes a record. Within one level the decisions read
// only records of coarser levels, so they run in parallel and the result does not depend on
// the thread count; at stride 1 every uncovered pixel gets a record, so every pixel is covered.
//
// A record's lightcut threshold is the Gaussian-weighted mean ΔY of the threshold map over
// the record's image footprint (the disk of radius a·R_i in pixels, σ = half of it),
// converted to irradiance by π / albedo: ΔE = π · mean(ΔY) / mean(Y(albedo)), a ratio of
// means so a few black texels cannot blow the threshold up. Where less than half of that
// weight falls on pixels whose threshold holds, the record uses the relative rule.
//
// Across frames the cache keeps its records only while they stay correct: the caller passes
// `keep_records` only when geometry and lighting are unchanged (same tree content version,
// same accel geometry version); otherwise it starts empty. Records are screen-binned anew
// every frame, so a moving camera reuses everything still in view and adds records only where
// new surfaces appear. A record keeps the threshold of the frame that made it.
#include <cstdint>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "nodes/accel/accel.h"
#include "nodes/camera/gbuffer.h"
#include "nodes/light/lightcut.h"
#include "nodes/shade/indirect_lighting.h"

namespace r2m::shade {

struct IrradianceCacheOptions {
  float accuracy = 0.1f;        // Ward's a
  float min_spacing = 2.0f;     // smallest a·R_i, pixels
  float max_spacing = 32.0f;    // largest a·R_i, pixels; also the coarsest placement stride
  int hemisphere_rays = 64;     // rays for R_i (rounded up to a multiple of 16)
  float ray_offset = 0.0f;      // shadow and hemisphere ray origin offset, scene units
  light::LightcutOptions lightcut;
};

struct CacheRecord {
  glm::vec3 position{0.0f};
  glm::vec3 normal{0.0f};            // shading normal
  glm::vec3 geometric_normal{0.0f};  // for ray offsets
  float harmonic_distance = 0.0f;    // R_i after clamping
  glm::vec3 irradiance{0.0f};
  float threshold = 0.0f;            // ΔE the lightcut stopped at (negative: relative rule)
  std::uint32_t cut_size = 0;
  std::uint32_t pixel = 0;           // where it was placed, in its frame's grid
};

struct CacheFrameStatistics {
  ShadingStatistics lightcuts;        // over the records evaluated this frame
  ShadingStatistics in_view;          // cut sizes over the records in view (new and reused), no rays
  std::uint64_t records_new = 0;
  std::uint64_t records_reused = 0;   // kept from earlier frames and used by some pixel's tile
  std::uint64_t records_total = 0;
  std::uint64_t hemisphere_rays = 0;
};

class IrradianceCache {
 public:
  explicit IrradianceCache(IrradianceCacheOptions options) : options_(options) {}

  // Indirect irradiance at every hit pixel of `gbuffer` from `tree`: `irradiance` is written
  // per pixel (zero where nothing was hit), `cut_sizes` the weighted mean cut size of the
  // records a pixel interpolates. `pixel_thresholds` as in PixelLightcutInputs (ΔY of
  // radiance, negative: relative rule; empty: relative everywhere).
  CacheFrameStatistics shade(const accel::AccelState& accel, const camera::GBuffer& gbuffer,
                             const light::LightTree& tree, std::span<const float> pixel_thresholds,
                             bool keep_records, std::span<glm::vec3> irradiance, std::span<float> cut_sizes);

  const std::vector<CacheRecord>& records() const { return records_; }
  const IrradianceCacheOptions& options() const { return options_; }

 private:
  static constexpr int kTileSize = 8;
  struct View;
  void bin_records(const View& view, std::size_t first_record);
  // Whether some record already in place is valid at the pixel (Ward's criterion).
  bool covered(const View& view, std::uint32_t pixel) const;
  // The ΔE a new record's lightcut stops at: the footprint-weighted ΔY (the paper's).
  float record_threshold(const camera::GBuffer& gbuffer, const CacheRecord& record,
                         std::span<const float> pixel_thresholds) const;
  float weight(const CacheRecord& record, const glm::vec3& position, const glm::vec3& normal) const;

  IrradianceCacheOptions options_;
  std::vector<CacheRecord> records_;
  std::vector<std::vector<std::uint32_t>> tiles_;  // record indices per screen tile, in record order
  std::vector<std::uint8_t> record_seen_;          // binned into some tile this frame
};

}  // namespace r2m::shade
