#include "nodes/light/light_tree.h"

#include "nodes/light/lightcut_bounds.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace r2m::light {
namespace {

constexpr glm::dvec3 kLuminanceWeightsDouble{0.2126, 0.7152, 0.0722};

// Counter-based random number: the representative choice of a node depends only on the seed
// and the node index, not on the order in which nodes are finalised.
double uniform_from_hash(std::uint64_t seed, std::uint64_t index) {
  std::uint64_t z = seed + 0x9e3779b97f4a7c15ull * (index + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * 0x1.0p-53;
}

bool usable_normal(const glm::vec3& n) {
  const float length_squared = glm::dot(n, n);
  return std::isfinite(length_squared) && length_squared > 1e-12f;
}

// Stored cosines are rounded down so that the float cone never excludes a normal the exact
// cone contains.
float cos_rounded_down(double half_angle) {
  if (half_angle >= std::numbers::pi) return -1.0f;
  const float c = static_cast<float>(std::cos(half_angle));
  return std::max(-1.0f, std::nextafter(c, -2.0f));
}

// A light without a usable normal cannot be oriented; it is treated as omni rather than
// letting a NaN normal poison every bound above it.
EmitterGeometry emitter_of(const Vpl& light) {
  const bool oriented = light.kind == EmitterKind::oriented_cosine && usable_normal(light.normal);
  return {light.position, oriented ? EmitterKind::oriented_cosine : EmitterKind::omni,
          oriented ? glm::normalize(light.normal) : glm::vec3(0, 0, 1)};
}

}  // namespace

NormalCone cone_union(const NormalCone& first, const NormalCone& second) {
  constexpr double pi = std::numbers::pi;
  // Padding absorbs the rounding of the rotation below, so children stay inside parents.
  constexpr double padding = 1e-9;
  const NormalCone& wide = first.half_angle >= second.half_angle ? first : second;
  const NormalCone& narrow = first.half_angle >= second.half_angle ? second : first;
  if (wide.half_angle >= pi) return {wide.axis, pi};
  const double cos_between = std::clamp(glm::dot(wide.axis, narrow.axis), -1.0, 1.0);
  const double angle_between = std::acos(cos_between);
  if (std::min(angle_between + narrow.half_angle, pi) <= wide.half_angle) return wide;
  const double half_angle = 0.5 * (wide.half_angle + angle_between + narrow.half_angle);
  if (half_angle >= pi) return {wide.axis, pi};
  // Rotate the wide cone's axis toward the narrow one's inside the plane they span.
  glm::dvec3 toward = narrow.axis - cos_between * wide.axis;
  double toward_length = glm::length(toward);
  if (toward_length < 1e-12) {
    // Opposite axes: any perpendicular direction spans a valid plane.
    toward = std::abs(wide.axis.x) < 0.9 ? glm::cross(wide.axis, glm::dvec3(1, 0, 0))
                                         : glm::cross(wide.axis, glm::dvec3(0, 1, 0));
    toward_length = glm::length(toward);
  }
  toward /= toward_length;
  const double rotation = half_angle - wide.half_angle;
  const glm::dvec3 axis =
      glm::normalize(std::cos(rotation) * wide.axis + std::sin(rotation) * toward);
  return {axis, std::min(pi, half_angle + padding)};
}

LightTree LightTree::build(std::span<const Vpl> lights, const LightTreeBuildOptions& options) {
  const Topology topology = options.method == TreeBuild::greedy
                                ? build_topology_greedy(lights, options.cost_intensity_floor)
                                : build_topology_top_down(lights, options.cost_intensity_floor);
  return from_topology(lights, topology, options.seed);
}

LightTree LightTree::from_topology(std::span<const Vpl> lights, const Topology& topology,
                                   std::uint64_t seed) {
  const std::size_t light_count = lights.size();
  if (light_count >= kNoNode / 2) throw std::invalid_argument("light tree: too many lights");
  const std::size_t internal_count = topology.first_child.size();
  if (topology.second_child.size() != internal_count ||
      (light_count > 0 && internal_count != light_count - 1) ||
      (light_count == 0 && internal_count != 0)) {
    throw std::invalid_argument("light tree: topology does not match the light count");
  }

  LightTree tree;
  tree.light_count_ = static_cast<std::uint32_t>(light_count);
  tree.nodes_.resize(light_count + internal_count);
  tree.luminances_.resize(tree.nodes_.size());
  tree.emitters_.resize(light_count);
  std::vector<NormalCone> cones(tree.nodes_.size());
  std::vector<glm::dvec3> sums(tree.nodes_.size());

  for (std::size_t i = 0; i < light_count; ++i) {
    const Vpl& light = lights[i];
    tree.emitters_[i] = emitter_of(light);
    const bool oriented = tree.emitters_[i].kind == EmitterKind::oriented_cosine;
    const glm::vec3 normal = tree.emitters_[i].normal;
    cones[i] = {glm::dvec3(normal), oriented ? 0.0 : std::numbers::pi};
    LightTreeNode& leaf = tree.nodes_[i];
    leaf.lower = leaf.upper = light.position;
    leaf.cone_axis = normal;
    leaf.cone_cos_half_angle = oriented ? 1.0f : -1.0f;
    leaf.intensity = light.intensity;
    leaf.representative = static_cast<std::uint32_t>(i);
    sums[i] = glm::dvec3(light.intensity);
    tree.luminances_[i] = static_cast<float>(glm::dot(kLuminanceWeightsDouble, sums[i]));
  }

  std::vector<bool> used(tree.nodes_.size(), false);
  for (std::size_t k = 0; k < internal_count; ++k) {
    const std::size_t index = light_count + k;
    std::uint32_t first = topology.first_child[k];
    std::uint32_t second = topology.second_child[k];
    if (first >= index || second >= index || first == second || used[first] || used[second]) {
      throw std::invalid_argument("light tree: topology is not a tree with children first");
    }
    used[first] = used[second] = true;
    sums[index] = sums[first] + sums[second];
    const double first_luminance = tree.luminances_[first];
    const double second_luminance = tree.luminances_[second];
    const double total = first_luminance + second_luminance;
    const double probability_first = total > 0.0 ? first_luminance / total : 0.5;
    if (uniform_from_hash(seed, index) >= probability_first) std::swap(first, second);

    LightTreeNode& node = tree.nodes_[index];
    const LightTreeNode& a = tree.nodes_[first];
    const LightTreeNode& b = tree.nodes_[second];
    node.lower = glm::min(a.lower, b.lower);
    node.upper = glm::max(a.upper, b.upper);
    cones[index] = cone_union(cones[first], cones[second]);
    node.cone_axis = glm::vec3(cones[index].axis);
    node.cone_cos_half_angle = cos_rounded_down(cones[index].half_angle);
    node.intensity = glm::vec3(sums[index]);
    node.representative = a.representative;
    node.first_child = first;
    node.second_child = second;
    tree.luminances_[index] = static_cast<float>(glm::dot(kLuminanceWeightsDouble, sums[index]));
  }
  tree.derive_walk_layout();
  return tree;
}

void LightTree::derive_walk_layout() {
  const auto set_lane = [&](NodeChildren& record, int lane, std::uint32_t index) {
    const LightTreeNode& node = nodes_[index];
    const Frame cone(node.cone_axis);
    for (int axis = 0; axis < 3; ++axis) {
      record.lower[axis][lane] = node.lower[axis];
      record.upper[axis][lane] = node.upper[axis];
      record.intensity[axis][lane] = node.intensity[axis];
      record.cone_tangent[axis][lane] = cone.tangent[axis];
      record.cone_bitangent[axis][lane] = cone.bitangent[axis];
      record.cone_axis[axis][lane] = cone.axis[axis];
    }
    record.cone_cos_half_angle[lane] = node.cone_cos_half_angle;
    record.cone_sin_half_angle[lane] = sine_of(node.cone_cos_half_angle);
    record.node[lane] = index;
  };
  children_.assign(nodes_.empty() ? 0 : nodes_.size() - light_count_ + 1, NodeChildren{});
  if (nodes_.empty()) return;
  for (std::size_t index = light_count_; index < nodes_.size(); ++index) {
    const LightTreeNode& node = nodes_[index];
    NodeChildren& record = children_[index - light_count_];
    set_lane(record, 0, node.first_child);
    set_lane(record, 1, node.second_child);
    record.second_emitter = emitters_[nodes_[node.second_child].representative];
    record.node_intensity = node.intensity;
  }
  NodeChildren& root = children_.back();
  set_lane(root, 0, this->root());
  root.node[1] = kNoNode;
  root.node_intensity = nodes_.back().intensity;
}

std::uint32_t LightTree::update_intensities(std::span<const glm::vec3> leaf_intensities,
                                            float swap_ratio) {
  if (leaf_intensities.size() != light_count_) {
    throw std::invalid_argument("light tree update: one intensity per light expected");
  }
  // Double sums rounded once per node: every cluster is within one float rounding of the
  // exact sum of its leaves, however deep the (greedy, unbalanced) tree is.
  std::vector<glm::dvec3> sums(nodes_.size());
  for (std::uint32_t i = 0; i < light_count_; ++i) {
    nodes_[i].intensity = leaf_intensities[i];
    sums[i] = glm::dvec3(leaf_intensities[i]);
    luminances_[i] = static_cast<float>(glm::dot(kLuminanceWeightsDouble, sums[i]));
  }
  std::uint32_t swaps = 0;
  for (std::size_t index = light_count_; index < nodes_.size(); ++index) {
    LightTreeNode& node = nodes_[index];
    sums[index] = sums[node.first_child] + sums[node.second_child];
    node.intensity = glm::vec3(sums[index]);
    luminances_[index] = static_cast<float>(glm::dot(kLuminanceWeightsDouble, sums[index]));
    if (luminances_[node.first_child] < swap_ratio * luminances_[node.second_child]) {
      std::swap(node.first_child, node.second_child);
      ++swaps;
    }
    // Children were updated first, so this also carries their swaps up the tree.
    node.representative = nodes_[node.first_child].representative;
  }
  derive_walk_layout();
  return swaps;
}

bool LightTree::same_emitters(std::span<const Vpl> lights) const {
  if (lights.size() != light_count_) return false;
  for (std::size_t i = 0; i < lights.size(); ++i) {
    const EmitterGeometry expected = emitter_of(lights[i]);
    const EmitterGeometry& actual = emitters_[i];
    if (expected.position != actual.position || expected.normal != actual.normal ||
        expected.kind != actual.kind) {
      return false;
    }
  }
  return true;
}

float LightTree::diagonal() const {
  if (nodes_.empty()) return 0.0f;
  const LightTreeNode& top = nodes_.back();
  return glm::length(top.upper - top.lower);
}

double LightTree::total_cost() const {
  const double scene_diagonal = diagonal();
  double total = 0.0;
  for (std::size_t index = light_count_; index < nodes_.size(); ++index) {
    const LightTreeNode& node = nodes_[index];
    const glm::dvec3 extent = glm::dvec3(node.upper) - glm::dvec3(node.lower);
    total += cluster_cost(luminances_[index], glm::dot(extent, extent), node.cone_cos_half_angle,
                          scene_diagonal);
  }
  return total;
}

}  // namespace r2m::light
