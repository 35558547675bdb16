#pragma once
// The light tree of Walter et al. 2005 "Lightcuts" (ALGORITHMS.md §3.1, §3.3): a binary
// tree of VPL clusters in one flat node array.
//
// Layout: node i < light_count() is the leaf of VPL i; internal nodes follow, every parent
// after its children, the root last. So a bottom-up pass is a plain loop over the array; a
// node is one 64-byte cache line. Lightcuts walk a second, derived array (NodeChildren): per
// internal node, what refining it reads, both children side by side.
//
// Invariant: an internal node's representative is its *first* child's representative. A
// representative swap (§3.3) therefore just exchanges the two child slots, and a
// representative is always a leaf of the node's subtree.
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "nodes/light/vpl.h"

namespace r2m::light {

inline constexpr std::uint32_t kNoNode = 0xffffffffu;

struct alignas(64) LightTreeNode {
  glm::vec3 lower{0.0f};      // bounding box of the cluster's light positions
  glm::vec3 upper{0.0f};
  glm::vec3 cone_axis{0.0f, 0.0f, 1.0f};  // bounding cone of the emitter normals
  float cone_cos_half_angle = 1.0f;       // -1: emits in every direction (omni lights inside)
  glm::vec3 intensity{0.0f};              // RGB sum over the cluster's lights
  std::uint32_t representative = 0;       // VPL index of the light that stands for the cluster
  std::uint32_t first_child = kNoNode;    // the child the representative comes from
  std::uint32_t second_child = kNoNode;
};
static_assert(sizeof(LightTreeNode) == 64);

// Where a representative sits; intensity is the cluster's, not the light's.
struct EmitterGeometry {
  glm::vec3 position{0.0f};
  EmitterKind kind = EmitterKind::oriented_cosine;
  glm::vec3 normal{0.0f, 0.0f, 1.0f};
};

// Orthonormal basis with `axis` as its third vector (Duff et al. 2017, branch free).
struct Frame {
  glm::vec3 tangent{1.0f, 0.0f, 0.0f}, bitangent{0.0f, 1.0f, 0.0f}, axis{0.0f, 0.0f, 1.0f};
  Frame() = default;
  explicit Frame(const glm::vec3& unit_axis) : axis(unit_axis) {
    const float sign = std::copysign(1.0f, unit_axis.z);
    const float a = -1.0f / (sign + unit_axis.z);
    const float b = unit_axis.x * unit_axis.y * a;
    tangent = {1.0f + sign * unit_axis.x * unit_axis.x * a, sign * b, -sign * unit_axis.x};
    bitangent = {b, sign + unit_axis.y * unit_axis.y * a, -unit_axis.y};
  }
};

// Everything refining an internal node reads, in four adjacent cache lines: both children's
// bound data (box, intensity, normal cone with its frame precomputed) as pairs, lane c for
// child c, so that one vector evaluates both bounds; the second child's representative (the
// first child's is the node's); and the node's own intensity. The heap walk of a lightcut
// jumps to a node it popped; with the LightTreeNode layout that was three dependent,
// scattered loads (node, children, emitter) and a frame rebuilt at every bound.
struct alignas(64) NodeChildren {
  float lower[3][2], upper[3][2], intensity[3][2];
  float cone_tangent[3][2], cone_bitangent[3][2], cone_axis[3][2];
  float cone_cos_half_angle[2];
  float cone_sin_half_angle[2];  // sqrt(1 - cos²), which every bound of the cluster needs
  std::uint32_t node[2];
  EmitterGeometry second_emitter;
  glm::vec3 node_intensity{0.0f};

  glm::vec3 child_intensity(int lane) const { return {intensity[0][lane], intensity[1][lane], intensity[2][lane]}; }
};
static_assert(sizeof(NodeChildren) == 256);

enum class TreeBuild : std::uint8_t {
  greedy,    // bottom-up, always merging the cheapest pair (Walter et al.'s construction)
  top_down,  // recursive binned split on the same cost: much faster, somewhat larger cuts
};

struct LightTreeBuildOptions {
  TreeBuild method = TreeBuild::greedy;
  std::uint64_t seed = 0;  // drives the stochastic choice of representatives
  // The cost metric I_C·(α² + c²(1-cos β)²) is blind to geometry for dark clusters, so an
  // anchor that is unlit at build time would be paired with an arbitrary far light and stay
  // there for the whole animation (the topology is fixed). The intensity the *cost* sees is
  // therefore floored at this fraction of the mean leaf luminance (1 if all are dark).
  float cost_intensity_floor = 1e-3f;
};

class LightTree {
 public:
  LightTree() = default;

  static LightTree build(std::span<const Vpl> lights, const LightTreeBuildOptions& options = {});

  // Per-frame update (§3.3): new intensity per VPL (same order as at build time). Cluster
  // sums are recomputed from the leaves (exact over any number of updates), the topology is
  // kept, and a node whose representative child is darker than swap_ratio times the other
  // child takes the other child's representative. Returns the number of swaps.
  std::uint32_t update_intensities(std::span<const glm::vec3> leaf_intensities,
                                   float swap_ratio = 0.7f);

  std::uint32_t light_count() const { return light_count_; }
  std::uint32_t node_count() const { return static_cast<std::uint32_t>(nodes_.size()); }
  bool empty() const { return nodes_.empty(); }
  std::uint32_t root() const { return nodes_.empty() ? kNoNode : node_count() - 1; }
  bool is_leaf(std::uint32_t node) const { return node < light_count_; }

  const LightTreeNode& node(std::uint32_t index) const { return nodes_[index]; }
  std::span<const LightTreeNode> nodes() const { return nodes_; }
  // Luminance of a node's intensity (accumulated in double), what the swap rule compares.
  float node_luminance(std::uint32_t index) const { return luminances_[index]; }
  const EmitterGeometry& emitter(std::uint32_t light) const { return emitters_[light]; }
  std::span<const EmitterGeometry> emitters() const { return emitters_; }
  // The walk layout (see NodeChildren): the refinement record of an internal node, and the
  // root's record, the root in lane 0 and nothing (no intensity, kNoNode) in lane 1. Kept in
  // step with the nodes by the builders and update_intensities.
  const NodeChildren& children_of(std::uint32_t internal_node) const {
    return children_[internal_node - light_count_];
  }
  const NodeChildren& root_record() const { return children_.back(); }

  // Whether `lights` have exactly the positions, normals and kinds this tree was built over
  // (after the same normalisation), i.e. whether its topology still applies to them.
  bool same_emitters(std::span<const Vpl> lights) const;

  // Diagonal of the box around all lights: the c of the cost metric, and a natural scale
  // for the distance clamp of §2.
  float diagonal() const;
  // Sum of I_C·(α_C² + c²(1 − cos β_C)²) over internal nodes, with the true (unfloored)
  // luminance: the quantity the greedy build minimises step by step.
  double total_cost() const;

  // Builders produce only the topology: for each internal node in creation order (children
  // before parents, entries are node indices), its two children. Everything else (boxes,
  // cones, sums, representatives) is derived here, identically for every builder.
  struct Topology {
    std::vector<std::uint32_t> first_child;
    std::vector<std::uint32_t> second_child;
  };
  static LightTree from_topology(std::span<const Vpl> lights, const Topology& topology,
                                 std::uint64_t seed);

 private:
  void derive_walk_layout();

  std::uint32_t light_count_ = 0;
  std::vector<LightTreeNode> nodes_;
  std::vector<NodeChildren> children_;  // internal nodes in node order, then the root's record
  std::vector<float> luminances_;
  std::vector<EmitterGeometry> emitters_;
};

// Builders (light_tree_build.cpp); exposed for tests and benchmarks.
LightTree::Topology build_topology_greedy(std::span<const Vpl> lights, float cost_intensity_floor);
LightTree::Topology build_topology_top_down(std::span<const Vpl> lights,
                                            float cost_intensity_floor);

// Bounding cones of unit vectors, as half-angles in radians (π: every direction).
struct NormalCone {
  glm::dvec3 axis{0.0, 0.0, 1.0};
  double half_angle = 0.0;
};
// Smallest cone (of the axis-in-the-plane family) containing both; commutative up to rounding.
NormalCone cone_union(const NormalCone& a, const NormalCone& b);

// The per-cluster cost of §3.1 for a box diagonal², cone half-angle and scene diagonal c.
inline double cluster_cost(double intensity, double diagonal_squared, double cos_half_angle,
                           double scene_diagonal) {
  const double cone_term = 1.0 - cos_half_angle;
  return intensity * (diagonal_squared + scene_diagonal * scene_diagonal * cone_term * cone_term);
}

}  // namespace r2m::light
