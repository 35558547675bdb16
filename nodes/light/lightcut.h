#pragma once
// Lightcuts (Walter et al. 2005; ALGORITHMS.md §3.2) over a LightTree, and the brute-force
// sum over every VPL that serves as its ground truth. Both use the same material term M,
// geometry term G with the distance clamp of §2, and the caller's visibility, so the
// difference between them is exactly the lightcut approximation.
//
//   radiance(x) = ρ/π · Σ_lights I · cos θ_x · G · V,
//   G = cos θ_light / max(d², d_min²)   (oriented cosine emitters; omni: 1 / max(d², d_min²))
//
// Clamping d at d_min (a fraction of the scene diagonal is the usual choice) trades a little
// energy next to each VPL for the absence of the 1/d² singularity, and it is applied to
// estimates and bounds alike, so a bound always dominates what it bounds. A VPL exactly on
// the shading point has no direction and contributes nothing.
//
// Visibility is any callable `bool(const glm::vec3& from, const glm::vec3& to)` (from the
// shading point to the light), taken as a template parameter so the hot loop makes direct
// calls; offsetting the ray origin against self-intersection is the caller's business.
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "nodes/light/light_tree.h"
#include "nodes/light/lightcut_bounds.h"
#include "nodes/light/vpl.h"

namespace r2m::light {

struct ShadingPoint {
  glm::vec3 position{0.0f};
  glm::vec3 normal{0.0f, 0.0f, 1.0f};  // unit length
  glm::vec3 albedo{0.0f};              // diffuse reflectance ρ, linear RGB
};

// When a cut is good enough. Both refine the cluster with the largest error bound first.
//  worst_cluster: Walter et al.'s rule, stop once the largest bound is below ΔY. It bounds each
//    cluster's error, not the pixel's: a cut ends with dozens of clusters whose bounds sit just
//    under ΔY, and their errors (random in sign, the representatives being drawn by intensity)
//    add up; on the Cornell box 9.5 % of pixels end more than 2 % off with ΔY = 2 %.
//  cut_error: stop once the root-sum-square of the bounds is below ΔY. Cluster errors are
//    independent, zero-mean (unbiased representatives) and bounded by their b_i, so the
//    pixel's error has a spread of the order of sqrt(Σ b_i²); holding that below ΔY holds the
//    pixel's error below ΔY, not each cluster's. It refines more (roughly sqrt(cut) times
//    smaller bounds) and is what a threshold that means "the pixel may be this far off" asks.
enum class StoppingRule { worst_cluster, cut_error };

struct LightcutOptions {
  float min_distance = 0.0f;         // the d_min clamp of §2, in scene units; must be > 0
  float relative_threshold = 0.02f;  // used when no absolute threshold is given
  std::uint32_t max_cut = 1000;      // most clusters a cut may hold
  StoppingRule stopping = StoppingRule::worst_cluster;
  // The bounds assume full visibility and the most favourable angles, so a cut's actual error
  // is a fraction of them: the rule compares its bound-based figure with error_scale × ΔY.
  float error_scale = 1.0f;
  // Where the bounds are looser than elsewhere (their sum over the cut at error_scale × ΔY
  // against that cut's unshadowed estimate), the threshold grows by that ratio to this power
  // (shade::TileLightcut; 0: not at all). The heap walks here do not apply it.
  float looseness = 0.0f;
};

// Passing this (or any negative value) as the absolute threshold selects the relative rule:
// stop when the worst bound is below relative_threshold × the running estimate (Weber's law,
// the original lightcuts rule).
inline constexpr float kRelativeThreshold = -1.0f;

struct LightcutResult {
  glm::vec3 radiance{0.0f};     // outgoing diffuse radiance toward the viewer, linear RGB
  std::uint32_t cut_size = 0;   // clusters in the final cut (lights, for brute force)
  std::uint32_t shadow_rays = 0;
};

namespace detail {

// The priority queue of a cut: a 4-ary max-heap of 64-bit keys, the bound's bits above the
// complemented node index, so that one integer comparison gives the order "largest bound
// first, ties to the smaller node" (non-negative floats order as their bits). The order is
// total, so the pops (and thus the cuts) are those of any heap with that order; four
// children per level halve the depth of a binary heap's unpredictable branch chain, and the
// slots past the end hold key 0, below every real key, so a node's four children are
// compared without counting them. Fixed capacity: reserve() once per cut, no allocation.
class CutHeap {
 public:
  struct Entry {
    std::uint64_t key = 0;
    std::uint32_t geometry_slot = 0;  // where evaluate_lightcut keeps the cluster's cos θ_x · G · V
  };

  static std::uint64_t key(float bound, std::uint32_t node) {
    // + 0.0f turns a -0 bound (a clamp can return one) into +0, whose bits sort first.
    return (static_cast<std::uint64_t>(std::bit_cast<std::uint32_t>(bound + 0.0f)) << 32) |
           (0xffffffffu - node);
  }
  static float bound_of(const Entry& entry) { return std::bit_cast<float>(static_cast<std::uint32_t>(entry.key >> 32)); }
  static std::uint32_t node_of(const Entry& entry) {
    return 0xffffffffu - static_cast<std::uint32_t>(entry.key & 0xffffffffu);
  }

  // Empties the heap and makes room for `capacity` entries.
  void reset(std::size_t capacity) {
    std::fill(entries_.begin(), entries_.begin() + static_cast<std::ptrdiff_t>(size_), Entry{});
    size_ = 0;
    if (entries_.size() < capacity + 4) entries_.assign(capacity + 4, Entry{});
  }
  bool empty() const { return size_ == 0; }
  std::size_t size() const { return size_; }
  const Entry& top() const { return entries_[0]; }
  std::span<const Entry> entries() const { return {entries_.data(), size_}; }

  void push(const Entry& entry) {
    std::size_t hole = size_++;
    while (hole > 0) {
      const std::size_t parent = (hole - 1) / 4;
      if (entries_[parent].key > entry.key) break;
      entries_[hole] = entries_[parent];
      hole = parent;
    }
    entries_[hole] = entry;
  }

  Entry pop() {
    const Entry top = entries_[0];
    const Entry last = entries_[--size_];
    entries_[size_] = Entry{};
    std::size_t hole = 0;
    for (;;) {
      const std::size_t first = 4 * hole + 1;
      if (first >= size_) break;
      const Entry* c = &entries_[first];
      const std::size_t a = c[1].key > c[0].key ? 1 : 0;
      const std::size_t b = c[3].key > c[2].key ? 3 : 2;
      const std::size_t largest = c[b].key > c[a].key ? b : a;
      if (!(c[largest].key > last.key)) break;
      entries_[hole] = c[largest];
      hole = first + largest;
    }
    if (size_ > 0) entries_[hole] = last;
    return top;
  }

 private:
  std::vector<Entry> entries_;
  std::size_t size_ = 0;
};

}  // namespace detail

// Reusable per-thread storage: after the first few points nothing is allocated.
class LightcutScratch {
 public:
  detail::CutHeap heap;
  std::vector<float> geometry;     // per geometry slot (see CutHeap::Entry)
  std::vector<std::uint32_t> cut;  // select_cut's result: the nodes of the cut
};

namespace detail {

// Whether a cut with Σ b_i² = bound_squares and largest bound `worst_bound` is good enough
// for ΔY = threshold under `rule` (see StoppingRule).
inline bool cut_is_good_enough(StoppingRule rule, double bound_squares, float worst_bound, float threshold) {
  return rule == StoppingRule::cut_error ? bound_squares <= static_cast<double>(threshold) * threshold
                                         : worst_bound <= threshold;
}

// The refinement loop both lightcuts share: starting from the root, refine the cluster with
// the largest bound until `threshold()` (the current ΔY) is met under options.stopping or the
// cut holds options.max_cut clusters. Leaves (exact, never refined) go to `leaf(node)`; each
// refinement calls `refined(children, parent_slot, second_slot)` after both children are in
// the heap: the first child inherits the parent's geometry slot, the second gets the next one
// (the root has slot 0). Returns the cut size; the heap ends holding the cut's inner clusters.
template <class Threshold, class Leaf, class Refined>
std::uint32_t refine_cut(const LightTree& tree, const ShadingPoint& point, const LightcutOptions& options,
                         LightcutScratch& scratch, Threshold&& threshold, Leaf&& leaf, Refined&& refined) {
  const BoundPoint at{point.position, Frame(point.normal),
                      point.albedo * std::numbers::inv_pi_v<float> * kLuminanceWeights,
                      clamp_distance_squared(options.min_distance)};
  CutHeap& heap = scratch.heap;
  heap.reset(std::max<std::uint32_t>(options.max_cut, 1));
  // Σ b_i² over the clusters in the heap, for the cut_error rule.
  double bound_squares = 0.0;
  const auto add_cluster = [&](std::uint32_t node, float bound, std::uint32_t geometry_slot) {
    if (tree.is_leaf(node)) {
      leaf(node);
      return;
    }
    bound_squares += static_cast<double>(bound) * bound;
    heap.push({CutHeap::key(bound, node), geometry_slot});
  };
  float bounds[2];
  children_error_bounds(tree.root_record(), at, bounds);
  std::uint32_t cut_size = 1;
  add_cluster(tree.root(), bounds[0], 0);
  while (!heap.empty() && cut_size < options.max_cut) {
    if (cut_is_good_enough(options.stopping, bound_squares, CutHeap::bound_of(heap.top()),
                           options.error_scale * threshold()))
      break;
    const CutHeap::Entry worst = heap.pop();
    const float worst_bound = CutHeap::bound_of(worst);
    bound_squares = std::max(0.0, bound_squares - static_cast<double>(worst_bound) * worst_bound);
    const NodeChildren& children = tree.children_of(CutHeap::node_of(worst));
    children_error_bounds(children, at, bounds);
    add_cluster(children.node[0], bounds[0], worst.geometry_slot);
    add_cluster(children.node[1], bounds[1], cut_size);
    // The next cluster to refine is known now: fetch its record while the caller works.
    if (!heap.empty()) {
      const char* next = reinterpret_cast<const char*>(&tree.children_of(CutHeap::node_of(heap.top())));
      for (std::size_t line = 0; line < sizeof(NodeChildren); line += 64) __builtin_prefetch(next + line);
    }
    refined(children, worst.geometry_slot, cut_size);
    ++cut_size;
  }
  return cut_size;
}

}  // namespace detail

// Lightcut for one shading point. absolute_threshold ≥ 0 is the ΔY (luminance of radiance)
// the worst cluster bound must get below; kRelativeThreshold selects the 2 % rule.
// `luminance_outside_tree` is what the point's pixel receives besides this tree (direct light,
// dynamic-object VPLs): the relative rule is Weber's law on the luminance the viewer sees,
// "2 % of the pixel's luminance" in the paper's words, so that light counts toward the
// estimate the 2 % is taken of. It does not enter the returned radiance.
template <class Visibility>
LightcutResult evaluate_lightcut(const LightTree& tree, const ShadingPoint& point,
                                 const LightcutOptions& options, float absolute_threshold,
                                 Visibility&& visible, LightcutScratch& scratch,
                                 float luminance_outside_tree = 0.0f) {
  LightcutResult result;
  if (tree.empty()) return result;
  const float min_distance_squared = clamp_distance_squared(options.min_distance);
  const glm::vec3 albedo_over_pi = point.albedo * std::numbers::inv_pi_v<float>;
  const glm::dvec3 weighted_albedo_double(albedo_over_pi * kLuminanceWeights);
  const bool relative = !(absolute_threshold >= 0.0f);

  const auto shadowed_geometry = [&](const EmitterGeometry& emitter) {
    float geometry = unshadowed_geometry(point.position, point.normal, emitter, min_distance_squared);
    if (geometry > 0.0f) {
      ++result.shadow_rays;
      if (!visible(point.position, emitter.position)) geometry = 0.0f;
    }
    return geometry;
  };
  // cos θ_x · G · V of each cluster's representative, by geometry slot: one per refinement.
  auto& geometry = scratch.geometry;
  if (geometry.size() < std::size_t{options.max_cut} + 1) geometry.resize(std::size_t{options.max_cut} + 1);
  geometry[0] = shadowed_geometry(tree.emitter(tree.node(tree.root()).representative));
  // Running Σ I_C · geometry over the cut, in double because refining subtracts a parent's
  // share and adds its children's.
  glm::dvec3 total = static_cast<double>(geometry[0]) * glm::dvec3(tree.node(tree.root()).intensity);
  const auto threshold = [&] {
    return relative ? options.relative_threshold *
                          (luminance_outside_tree +
                           static_cast<float>(std::max(0.0, glm::dot(weighted_albedo_double, total))))
                    : absolute_threshold;
  };
  const auto refined = [&](const NodeChildren& children, std::uint32_t parent_slot, std::uint32_t second_slot) {
    // The first child shares the parent's representative, so its shadow ray is reused.
    const float parent_geometry = geometry[parent_slot];
    const float second_geometry = shadowed_geometry(children.second_emitter);
    geometry[second_slot] = second_geometry;
    total -= static_cast<double>(parent_geometry) * glm::dvec3(children.node_intensity);
    total += static_cast<double>(parent_geometry) * glm::dvec3(children.child_intensity(0));
    total += static_cast<double>(second_geometry) * glm::dvec3(children.child_intensity(1));
  };
  result.cut_size = detail::refine_cut(tree, point, options, scratch, threshold, [](std::uint32_t) {}, refined);
  result.radiance = albedo_over_pi * glm::vec3(glm::max(total, glm::dvec3(0.0)));
  return result;
}

// The cut for an absolute threshold ΔY ≥ 0, chosen from the bounds alone: they involve no
// visibility, so neither does the cut, and its shadow rays can be traced afterwards, together
// (shade::surface_lightcut traces them as packets). The same clusters, in the same refinement
// order, as evaluate_lightcut picks for that threshold; `scratch.cut` receives them. Returns the
// cut size.
inline std::uint32_t select_cut(const LightTree& tree, const ShadingPoint& point, const LightcutOptions& options,
                                float absolute_threshold, LightcutScratch& scratch) {
  auto& cut = scratch.cut;
  cut.clear();
  if (tree.empty()) return 0;
  const std::uint32_t cut_size = detail::refine_cut(
      tree, point, options, scratch, [&] { return absolute_threshold; },
      [&](std::uint32_t leaf) { cut.push_back(leaf); }, [](const NodeChildren&, std::uint32_t, std::uint32_t) {});
  for (const detail::CutHeap::Entry& entry : scratch.heap.entries()) cut.push_back(detail::CutHeap::node_of(entry));
  return cut_size;
}

// Every VPL of the tree, each with its own shadow ray: the ground truth for lightcut error.
template <class Visibility>
LightcutResult evaluate_brute_force(const LightTree& tree, const ShadingPoint& point,
                                    float min_distance, Visibility&& visible) {
  LightcutResult result;
  const float min_distance_squared = clamp_distance_squared(min_distance);
  glm::dvec3 total(0.0);
  for (std::uint32_t light = 0; light < tree.light_count(); ++light) {
    const EmitterGeometry& emitter = tree.emitter(light);
    const float geometry =
        unshadowed_geometry(point.position, point.normal, emitter, min_distance_squared);
    if (!(geometry > 0.0f)) continue;
    ++result.shadow_rays;
    if (!visible(point.position, emitter.position)) continue;
    total += static_cast<double>(geometry) * glm::dvec3(tree.node(light).intensity);
  }
  result.cut_size = tree.light_count();
  result.radiance = point.albedo * std::numbers::inv_pi_v<float> * glm::vec3(total);
  return result;
}

// The same sum over a loose list of VPLs (lights kept out of the tree, e.g. those on dynamic
// objects, evaluated as plain instant radiosity). A VPL without a usable normal counts as omni,
// as in the tree.
template <class Visibility>
LightcutResult evaluate_vpls(std::span<const Vpl> lights, const ShadingPoint& point,
                             float min_distance, Visibility&& visible) {
  LightcutResult result;
  const float min_distance_squared = clamp_distance_squared(min_distance);
  glm::dvec3 total(0.0);
  for (const Vpl& light : lights) {
    const float normal_length_squared = glm::dot(light.normal, light.normal);
    const bool oriented = light.kind == EmitterKind::oriented_cosine &&
                          std::isfinite(normal_length_squared) && normal_length_squared > 1e-12f;
    const EmitterGeometry emitter{light.position,
                                  oriented ? EmitterKind::oriented_cosine : EmitterKind::omni,
                                  oriented ? glm::normalize(light.normal) : glm::vec3(0, 0, 1)};
    const float geometry =
        unshadowed_geometry(point.position, point.normal, emitter, min_distance_squared);
    if (!(geometry > 0.0f)) continue;
    ++result.shadow_rays;
    if (!visible(point.position, emitter.position)) continue;
    total += static_cast<double>(geometry) * glm::dvec3(light.intensity);
  }
  result.cut_size = static_cast<std::uint32_t>(lights.size());
  result.radiance = point.albedo * std::numbers::inv_pi_v<float> * glm::vec3(total);
  return result;
}

}  // namespace r2m::light
