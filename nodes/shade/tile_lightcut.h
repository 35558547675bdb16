#pragma once
// Block-coherent lightcuts: the cuts of the shading points of a pixel tile refined together,
// one cluster bounded for all of them in the lanes of one vector register (sixteen points with
// AVX-512, eight with AVX2), and the shadow rays of a cluster's representative traced from
// every point that needs it as one Embree packet of that width (nearby origins, one target:
// coherent).
//
// Which cut a point gets. A lightcut refines the cluster with the largest bound first, and a
// child's bound never exceeds its parent's (it is clamped to it), so every cut the heap walk
// passes through is a frontier F(τ): the clusters whose bound is at most τ and whose parent's
// exceeds it. Frontiers need no heap: a depth-first walk that refines a point's cluster while
// its bound exceeds τ finds F(τ), and one walk finds it for all the tile's points, each with its own τ. So
// each point's cut here is the frontier at the largest τ on a fixed grid (eight steps per
// octave: the float's exponent and three mantissa bits) that the stopping rule accepts:
//  worst_cluster: F(k·ΔY), Walter et al.'s rule (every bound at most k·ΔY), no grid needed;
//  cut_error: the root-sum-square of F(τ)'s bounds at most k·ΔY (leaves are exact and count
//    nothing), or F(τ) holding max_cut clusters.
// Both tests are monotone in τ (refining never raises the root-sum-square), so the accepted τ is
// the boundary between the grid steps that fail and those that pass, whatever step a search
// starts from: a point's cut, its shadow rays and its radiance are those of the point alone,
// bit for bit the same in any tile shape, tile order or thread count. A walk tests eight grid
// steps at once; the search starts where a guess says (the previous frame's cut carried along
// the motion, or the neighbouring tile's), and where the guess is good one walk finds the
// boundary. k is LightcutOptions::error_scale; ΔY is the point's absolute threshold, raised
// where the bounds are looser than usual: by (Σ b / Σ unshadowed estimate)^looseness over
// F(k·ΔY), at most 4-fold (one cheap walk, no rays). The actual error follows what the lights
// give rather than the worst case the bounds assume; with this the same k spends about the
// same share of ΔY on the Cornell box and on Sponza, at every qscale (lightcut_budget_bench).
//
// The relative rule (ΔY = relative_threshold × the pixel's luminance, which the cut itself
// estimates) becomes an absolute one: a coarse traced cut, F(max(b_root/16, k·rel·outside)),
// gives the luminance, the cut is chosen for ΔY from it, and if the chosen cut's own estimate
// comes out more than a fifth darker, once more from that estimate. The cut is then chosen
// before any of its rays is traced (cut first, trace second), as for a threshold map.
//
// Sums are accumulated per point in the walk's order (a fixed order of the tree), in float.
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include <embree3/rtcore.h>
#include <glm/glm.hpp>

#include "nodes/accel/accel.h"
#include "nodes/light/light_tree.h"
#include "nodes/light/lightcut.h"
#include "nodes/light/lightcut_bounds.h"

namespace r2m::shade {

// Points cut together: one per lane of a vector register (light::PixelLanes).
inline constexpr int kTileLanes = light::kPixelLanes;

// The points of one tile, lane by lane; lanes from `count` on are idle.
struct TilePoints {
  int count = 0;
  std::array<glm::vec3, kTileLanes> position{}, shading_normal{}, geometric_normal{}, albedo{};
  // ΔY (luminance of radiance) ≥ 0, or negative: the relative rule.
  std::array<float, kTileLanes> threshold{};
  // Luminance the point receives besides this tree (direct light, dynamic VPLs): the relative
  // rule takes its fraction of the whole pixel.
  std::array<float, kTileLanes> outside{};
  // Where the search should start: the ratio τ / (k·ΔY) a neighbour's or the previous frame's
  // cut ended at (TileCuts::frontier_ratio; the ratio varies much more smoothly over an image
  // than ΔY does); ≤ 0 or NaN: none. It changes how much walking the search does, never its result.
  std::array<float, kTileLanes> guess{};
};

struct TileCuts {
  std::array<glm::vec3, kTileLanes> radiance{};  // ρ/π · Σ I·cos θ·G·V over the cut
  std::array<std::uint32_t, kTileLanes> cut_size{};
  std::array<float, kTileLanes> frontier{};        // the τ of each point's cut
  std::array<float, kTileLanes> frontier_ratio{};  // τ / (k·ΔY): a guess for its neighbours
  // The smallest ΔY for which the stopping rule accepts this same cut (≤ the point's ΔY; under
  // the relative rule, the ΔY its relative threshold came to): a result kept for a later frame
  // holds for any ΔY at least this.
  std::array<float, kTileLanes> meets{};
  std::uint64_t shadow_rays = 0;
  std::uint32_t walks = 0;  // depth-first walks over the tree (search and shading)
};

// Per-thread storage; nothing is allocated once the stack has grown.
class TileLightcut {
 public:
  TileLightcut();
  void evaluate(const accel::AccelState& accel, const light::LightTree& tree, const light::LightcutOptions& options,
                float ray_offset, const TilePoints& points, TileCuts& cuts);

  ~TileLightcut();
  struct Entry;
  struct Packet;

 private:
  std::vector<Entry> stack_;
  std::unique_ptr<Packet> packet_;
};

}  // namespace r2m::shade
