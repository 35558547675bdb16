#include "nodes/shade/tile_lightcut.h"

#include <algorithm>
#include <bit>
#include <type_traits>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <numbers>

#include <immintrin.h>

#include "nodes/light/lightcut_bounds.h"

namespace r2m::shade {
namespace {

using V = light::PixelLanes;
// A lane mask: -1 in the lanes it holds, 0 elsewhere (what comparing two V gives).
using Mask = light::PixelLanesInt;
template <class Real>
using Vec3 = light::Vec3Of<Real>;

inline V splat(float x) { return light::splat(x, V{}); }
inline Mask less(V a, V b) { return a < b; }
inline Mask less_equal(V a, V b) { return a <= b; }
inline V select(Mask k, V yes, V no) { return k ? yes : no; }
inline V masked_add(V sum, Mask k, V x) { return k ? sum + x : sum; }
// sum + a·b (fused) in the lanes of k, sum elsewhere.
inline V masked_mul_add(V a, V b, V sum, Mask k) { return k ? light::mul_add(a, b, sum) : sum; }
inline V masked_max(V sum, Mask k, V x) { return k ? (sum < x ? x : sum) : sum; }
inline V minimum(V a, V b) { return b < a ? b : a; }
inline V maximum(V a, V b) { return a < b ? b : a; }
inline V load(const float* values) {
  V x;
  std::memcpy(&x, values, sizeof x);
  return x;
}
inline void store(float* values, V x) { std::memcpy(values, &x, sizeof x); }
// Bit i set where lane i of k is.
inline unsigned bits(Mask k) {
#if defined(__AVX512F__)
  return _mm512_cmplt_epi32_mask(reinterpret_cast<__m512i>(k), _mm512_setzero_si512());
#elif defined(__AVX__)
  return static_cast<unsigned>(_mm256_movemask_ps(reinterpret_cast<__m256>(k)));
#else
  unsigned b = 0;
  for (int i = 0; i < kTileLanes; ++i) b |= (k[i] != 0 ? 1u : 0u) << i;
  return b;
#endif
}
inline Mask leaf_mask(bool leaf) { return leaf ? ~Mask{} : Mask{}; }
inline bool any(Mask k) { return bits(k) != 0; }
inline bool holds(Mask k, int lane) { return k[lane] != 0; }
inline Mask lane_mask(unsigned lanes_bits) {
  Mask k{};
  for (int i = 0; i < kTileLanes; ++i) k[i] = (lanes_bits >> i & 1u) ? -1 : 0;
  return k;
}

// The grid of frontier thresholds: a non-negative float's bits above the low 20 (exponent and
// three mantissa bits), so that level L stands for the largest grid value at most x, eight
// steps per octave, and comparing levels compares thresholds.
constexpr int kGridShift = 21;
constexpr int kTopLevel = (0x7f7fffff >> kGridShift);  // the largest level with a finite value
int level_below(float x) {
  if (!(x > 0.0f)) return 0;
  return std::min<int>(kTopLevel, static_cast<int>(std::bit_cast<std::uint32_t>(x) >> kGridShift));
}
float level_value(int level) { return std::bit_cast<float>(static_cast<std::uint32_t>(level) << kGridShift); }

// Grid steps a search walk tests at once.
constexpr int kLevels = 8;

// What a depth-first walk over the tree is asked and what it finds. A lane's cluster is refined
// while its bound exceeds the lane's finest threshold tau[levels - 1] and the lane has refined
// fewer than `cap` times; for each threshold, the frontier's Σ b², largest b and size are summed,
// and for `traced` lanes (walks with one threshold) its Σ I·cos θ·G·V with shadow rays.
struct Walk {
  int levels = 1;
  V tau[kLevels];
  Mask active{};
  Mask traced{};
  bool track_worst = true;  // the frontiers' largest bound (Walter's rule needs it)
  bool unshadowed = false;  // sum the frontier's unshadowed estimate and bounds (level 0)
  V unshadowed_sum, bound_sum;
  V cap;

  V squares[kLevels], worst[kLevels], count[kLevels];
  Vec3<V> light;  // Σ I·cos θ·G·V (traced lanes, one threshold)
  V refinements;
  Mask overflow{};  // lanes that met the cap with something left to refine
};

struct Points {
  light::PointBounds<V> at;
  Vec3<V> origin;  // shadow-ray origins: offset along the geometric normal
  V offset, twice_offset;
};

V broadcast_component(const float (&values)[3][2], int axis, int child) { return splat(values[axis][child]); }

light::ClusterBounds<V> child_bounds(const light::NodeChildren& record, int child) {
  const auto vec = [&](const float (&values)[3][2]) {
    return Vec3<V>{broadcast_component(values, 0, child), broadcast_component(values, 1, child),
                   broadcast_component(values, 2, child)};
  };
  return {vec(record.lower),          vec(record.upper),     vec(record.intensity), vec(record.cone_tangent),
          vec(record.cone_bitangent), vec(record.cone_axis), splat(record.cone_cos_half_angle[child]),
          splat(record.cone_sin_half_angle[child])};
}

// cos θ_x · G of one emitter at every lane's point, without visibility (0 behind either surface).
V unshadowed_geometry(const Points& points, const light::EmitterGeometry& emitter) {
  return light::point_geometry(points.at.position, points.at.axis, emitter, points.at.min_distance_squared);
}

}  // namespace

// An Embree packet as wide as the lanes.
struct TileLightcut::Packet {
  std::conditional_t<kTileLanes == 16, RTCRay16, RTCRay8> rays;
  void trace(const accel::AccelState& accel, const int* valid) { trace(accel, valid, rays); }
  static void trace(const accel::AccelState& accel, const int* valid, RTCRay16& packet) {
    accel.occluded16(valid, packet, true);
  }
  static void trace(const accel::AccelState& accel, const int* valid, RTCRay8& packet) {
    accel.occluded8(valid, packet, true);
  }
};

struct alignas(64) TileLightcut::Entry {
  V bound;     // the refined cluster's bound per lane
  V geometry;  // cos θ·G·V of its representative per lane (traced lanes)
  Mask lanes{};  // the lanes that refine it
  std::uint32_t node = 0;
};

namespace {

class Walker {
 public:
  Walker(const accel::AccelState& accel, const light::LightTree& tree, const Points& points,
         TileLightcut::Packet& packet,
         std::vector<TileLightcut::Entry>& stack, std::uint64_t& rays)
      : accel_(accel), tree_(tree), points_(points), packet_(packet), stack_(stack), rays_(rays) {}

  // cos θ·G·V of one emitter for the lanes of `wanted`, their shadow rays as one packet.
  V shadowed_geometry(const light::EmitterGeometry& emitter, Mask wanted) {
    const V zero = splat(0.0f);
    const V geometry = unshadowed_geometry(points_, emitter);
    Mask lit = wanted & less(zero, geometry);
    if (!any(lit)) return zero;
    const Vec3<V>& origin = points_.origin;
    const Vec3<V> ray{splat(emitter.position.x) - origin.x, splat(emitter.position.y) - origin.y,
                      splat(emitter.position.z) - origin.z};
    const V length = light::square_root(light::dot(ray, ray));
    // A light within the offset has nothing between it and the point that a ray could find.
    const Mask cast = lit & less(points_.twice_offset, length);
    if (any(cast)) {
      alignas(64) int valid[kTileLanes];
      std::memcpy(valid, &cast, sizeof valid);
      auto& rays = packet_.rays;
      store(rays.dir_x, ray.x);
      store(rays.dir_y, ray.y);
      store(rays.dir_z, ray.z);
      // The VPL sits on a surface: stop short of it, or it would shadow itself. Lanes without a
      // ray get an empty segment, which no Embree path traces.
      store(rays.tfar, select(cast, splat(1.0f) - points_.offset / length, splat(-1.0f)));
      packet_.trace(accel_, valid);
      lit &= ~(cast & less(load(rays.tfar), zero));
      rays_ += static_cast<std::uint64_t>(std::popcount(bits(cast)));
    }
    return select(lit, geometry, zero);
  }

  void run(Walk& walk) {
    const V zero = splat(0.0f);
    for (int j = 0; j < walk.levels; ++j) walk.squares[j] = walk.worst[j] = walk.count[j] = zero;
    walk.light = {zero, zero, zero};
    walk.unshadowed_sum = walk.bound_sum = zero;
    walk.refinements = zero;
    walk.overflow = Mask{};
    stack_.clear();
    const std::uint32_t root = tree_.root();
    const bool root_is_leaf = tree_.is_leaf(root);
    const V root_bound =
        root_is_leaf ? zero : light::error_bound(child_bounds(tree_.root_record(), 0), points_.at);
    const light::LightTreeNode& root_node = tree_.node(root);
    const V root_geometry = any(walk.traced & walk.active)
                                ? shadowed_geometry(tree_.emitter(root_node.representative), walk.traced & walk.active)
                                : walk.unshadowed ? unshadowed_geometry(points_, tree_.emitter(root_node.representative)) : zero;
    const Mask refine_root = consider(walk, root_is_leaf, root_bound, splat(std::numeric_limits<float>::infinity()),
                                      root_geometry, walk.active, root_node.intensity);
    if (any(refine_root)) stack_.push_back({root_bound, root_geometry, refine_root, root});
    // Breadth first: the clusters to refine queue up, so their records (scattered over the
    // tree's memory) are fetched long before they are needed.
    for (std::size_t next = 0; next < stack_.size(); ++next) {
      const TileLightcut::Entry entry = stack_[next];
      const light::NodeChildren& record = tree_.children_of(entry.node);
      bool leaf[2];
      V bound[2];
      for (int c = 0; c < 2; ++c) {
        leaf[c] = tree_.is_leaf(record.node[c]);
        // A child's light is part of its parent's, so the parent's bound holds for it too: the
        // clamp keeps bounds monotone down the tree, which makes every cut a frontier.
        bound[c] = leaf[c] ? zero
                           : minimum(light::error_bound(child_bounds(record, c), points_.at), entry.bound);
      }
      const Mask traced = entry.lanes & walk.traced;
      // The first child stands for the parent's representative: its ray is the parent's.
      const V geometry[2] = {entry.geometry, any(traced)        ? shadowed_geometry(record.second_emitter, traced)
                                             : walk.unshadowed ? unshadowed_geometry(points_, record.second_emitter)
                                                               : zero};
      Mask refine[2];
      for (int c = 0; c < 2; ++c)
        refine[c] = consider(walk, leaf[c], bound[c], entry.bound, geometry[c], entry.lanes, record.child_intensity(c));
      for (int c = 0; c < 2; ++c) {
        if (!any(refine[c])) continue;
        stack_.push_back({bound[c], geometry[c], refine[c], record.node[c]});
        // Fetch what refining it reads while the walk goes on: its record is far in memory.
        const char* next = reinterpret_cast<const char*>(&tree_.children_of(record.node[c]));
        for (std::size_t line = 0; line < sizeof(light::NodeChildren); line += 64) __builtin_prefetch(next + line);
      }
    }
  }

 private:
  // A cluster reached by `lanes` (their walk refined its parent, whose bound is parent_bound):
  // adds it to the frontiers it belongs to and returns the lanes that refine it further.
  Mask consider(Walk& walk, bool leaf, V bound, V parent_bound, V geometry, Mask lanes, const glm::vec3& intensity) {
    const V one = splat(1.0f);
    const Mask wanted = leaf ? Mask{} : Mask(lanes & less(walk.tau[walk.levels - 1], bound));
    const Mask refined = wanted & less(walk.refinements, walk.cap);
    const Mask capped = wanted & ~refined;
    walk.overflow |= capped;
    walk.refinements = masked_add(walk.refinements, refined, one);
    for (int j = 0; j < walk.levels; ++j) {
      // In F(tau_j) when its parent is refined there (the parent's bound exceeds tau_j) and it
      // is not (its own bound is at most tau_j, it is a leaf, or its lane met the cap). No
      // branches: which levels a cluster joins is as unpredictable as its bound.
      Mask in = lanes & less(walk.tau[j], parent_bound);
      if (!leaf) in &= less_equal(bound, walk.tau[j]) | capped;
      walk.count[j] = masked_add(walk.count[j], in, one);
      if (!leaf) {
        walk.squares[j] = masked_mul_add(bound, bound, walk.squares[j], in);
        if (walk.track_worst) walk.worst[j] = masked_max(walk.worst[j], in, bound);
      }
      if (j == 0 && walk.unshadowed) {
        const V energy = light::dot(points_.at.weighted_albedo,
                                            Vec3<V>{splat(intensity.x), splat(intensity.y), splat(intensity.z)});
        walk.unshadowed_sum = masked_mul_add(energy, geometry, walk.unshadowed_sum, in);
        walk.bound_sum = masked_add(walk.bound_sum, in & ~leaf_mask(leaf), bound);
        // A leaf is exact: its bound is its unshadowed value.
        walk.bound_sum = masked_mul_add(energy, geometry, walk.bound_sum, in & leaf_mask(leaf));
      }
      if (j == 0 && walk.levels == 1) {
        const Mask summed = in & walk.traced;
        if (any(summed)) {
          walk.light.x = masked_mul_add(splat(intensity.x), geometry, walk.light.x, summed);
          walk.light.y = masked_mul_add(splat(intensity.y), geometry, walk.light.y, summed);
          walk.light.z = masked_mul_add(splat(intensity.z), geometry, walk.light.z, summed);
        }
      }
    }
    return refined;
  }

  const accel::AccelState& accel_;
  const light::LightTree& tree_;
  const Points& points_;
  TileLightcut::Packet& packet_;
  std::vector<TileLightcut::Entry>& stack_;
  std::uint64_t& rays_;
};

float lane(V x, int i) { return x[i]; }

}  // namespace

TileLightcut::TileLightcut() : packet_(std::make_unique<Packet>()) {
  for (int i = 0; i < kTileLanes; ++i) {
    packet_->rays.tnear[i] = 0.0f;
    packet_->rays.time[i] = 0.0f;
    packet_->rays.mask[i] = 0xFFFFFFFFu;
    packet_->rays.id[i] = static_cast<unsigned>(i);
    packet_->rays.flags[i] = 0;
  }
}

TileLightcut::~TileLightcut() = default;

void TileLightcut::evaluate(const accel::AccelState& accel, const light::LightTree& tree,
                            const light::LightcutOptions& options, float ray_offset, const TilePoints& input,
                            TileCuts& cuts) {
  cuts.radiance.fill(glm::vec3(0.0f));
  cuts.cut_size.fill(0);
  cuts.frontier.fill(0.0f);
  cuts.shadow_rays = 0;
  cuts.walks = 0;
  const int count = std::clamp(input.count, 0, kTileLanes);
  if (tree.empty() || count == 0) return;
  const unsigned used = (1u << count) - 1u;

  // The points in lanes; idle lanes get a black albedo (bound 0) and are never walked.
  alignas(64) float values[19][kTileLanes] = {};
  for (int i = 0; i < count; ++i) {
    const light::Frame frame(input.shading_normal[i]);
    const glm::vec3 weighted = input.albedo[i] * std::numbers::inv_pi_v<float> * light::kLuminanceWeights;
    const glm::vec3 origin = input.position[i] + input.geometric_normal[i] * ray_offset;
    const glm::vec3 fields[] = {input.position[i], frame.tangent, frame.bitangent, frame.axis, weighted, origin};
    for (int f = 0; f < 6; ++f)
      for (int a = 0; a < 3; ++a) values[3 * f + a][i] = fields[f][a];
    packet_->rays.org_x[i] = origin.x;
    packet_->rays.org_y[i] = origin.y;
    packet_->rays.org_z[i] = origin.z;
  }
  const auto vec = [&](int f) { return Vec3<V>{load(values[3 * f]), load(values[3 * f + 1]), load(values[3 * f + 2])}; };
  Points points;
  points.at = {vec(0), vec(1), vec(2), vec(3), vec(4),
               splat(light::clamp_distance_squared(options.min_distance))};
  points.origin = vec(5);
  points.offset = splat(ray_offset);
  points.twice_offset = splat(2.0f * ray_offset);

  Walker walker(accel, tree, points, *packet_, stack_, cuts.shadow_rays);
  const float scale = options.error_scale;
  const float max_cut = static_cast<float>(std::max<std::uint32_t>(options.max_cut, 1));
  const auto luminance_of = [&](const Vec3<V>& light, int i) {
    return values[12][i] * light.x[i] + values[13][i] * light.y[i] + values[14][i] * light.z[i];
  };

  // The threshold each lane's cut is chosen for: k·ΔY, or for the relative rule k·rel·(the
  // luminance a coarse traced cut estimates + the light outside the tree).
  std::array<float, kTileLanes> threshold{};
  unsigned relative = 0;
  for (int i = 0; i < count; ++i) {
    if (input.threshold[i] >= 0.0f)
      threshold[i] = scale * input.threshold[i];
    else
      relative |= 1u << i;
  }
  std::array<float, kTileLanes> relative_luminance{};
  Walk walk;
  walk.cap = splat(max_cut - 1.0f);
  if (relative) {
    const V root_bound = tree.is_leaf(tree.root())
                             ? splat(0.0f)
                             : light::error_bound(child_bounds(tree.root_record(), 0), points.at);
    alignas(64) float coarse[kTileLanes] = {};
    for (int i = 0; i < count; ++i)
      coarse[i] = std::max(lane(root_bound, i) * (1.0f / 16.0f),
                           scale * options.relative_threshold * std::max(input.outside[i], 0.0f));
    walk.levels = 1;
    walk.tau[0] = load(coarse);
    walk.active = walk.traced = lane_mask(relative);
    walker.run(walk);
    ++cuts.walks;
    for (int i = 0; i < count; ++i) {
      if (!(relative >> i & 1u)) continue;
      relative_luminance[i] = std::max(0.0f, luminance_of(walk.light, i));
      threshold[i] = scale * options.relative_threshold * (relative_luminance[i] + std::max(input.outside[i], 0.0f));
    }
  }

  // The frontier threshold of each lane's cut, and the smallest threshold it meets the rule for.
  std::array<float, kTileLanes> frontier{}, fits{};
  // How much the looseness of each point's bounds raised its threshold (set below).
  std::array<float, kTileLanes> looseness_factor;
  looseness_factor.fill(1.0f);
  const bool walter = options.stopping == light::StoppingRule::worst_cluster;
  const auto search = [&](unsigned lanes_to_choose, const std::array<float, kTileLanes>& guess) {
    // The boundary on the grid between the levels the test fails and those it passes: pass[i]
    // is the coarsest level known to pass, fail[i] the finest known to fail (all above fail).
    // A level also "passes" where its frontier holds more than max_cut clusters; where the
    // boundary is of that kind the cut is the frontier just coarser (at most max_cut clusters,
    // the largest bounds refined first, as the heap walk caps it), not a capped finer one.
    int top[kTileLanes], pass[kTileLanes], fail[kTileLanes];
    bool pass_by_count[kTileLanes] = {};
    float pass_squares[kTileLanes] = {};
    const auto limit_of = [&](int i) { return threshold[i] * threshold[i]; };
    bool first = true;
    unsigned pending = lanes_to_choose;
    for (int i = 0; i < count; ++i) {
      top[i] = level_below(threshold[i]);
      pass[i] = -1;
      fail[i] = top[i] + 1;
    }
    Walk search;
    search.levels = kLevels;
    search.traced = Mask{};
    search.track_worst = walter;
    // A walk deeper than this has more than max_cut clusters at its finest threshold, which
    // passes: its coarser sums are incomplete and say nothing.
    search.cap = splat(4.0f * max_cut);
    while (pending) {
      alignas(64) float tau[kLevels][kTileLanes] = {};
      int level[kLevels][kTileLanes] = {};
      for (int i = 0; i < count; ++i) {
        if (!(pending >> i & 1u)) continue;
        const int low = pass[i] + 1, high = fail[i] - 1;  // the unknown levels
        int chosen[kLevels];
        const float g = guess[i] * threshold[i];
        if (first && g > 0.0f && std::isfinite(g)) {
          // Cuts end a little coarser than their neighbours' about as often as finer; the
          // window reaches further up, where walking costs less.
          const int start = std::min(high, std::max(low, level_below(g)) + 5);
          for (int j = 0; j < kLevels; ++j) chosen[j] = std::max(low, start - j);
        } else if (pass[i] < 0) {
          static constexpr int gallop[kLevels] = {0, 1, 3, 7, 11, 15, 23, 31};
          for (int j = 0; j < kLevels; ++j) chosen[j] = std::max(0, high - gallop[j]);
        } else if (fail[i] > top[i]) {
          // Everything tried passes: the boundary is above, between them and the threshold.
          static constexpr int gallop[kLevels] = {31, 23, 15, 11, 7, 3, 1, 0};
          for (int j = 0; j < kLevels; ++j) chosen[j] = std::min(high, low + gallop[j]);
        } else {
          const int span = high - low;
          for (int j = 0; j < kLevels; ++j)
            chosen[j] = span < kLevels ? std::max(low, high - j) : high - (j * span + (kLevels - 1) / 2) / (kLevels - 1);
        }
        for (int j = 0; j < kLevels; ++j) {
          level[j][i] = chosen[j];
          tau[j][i] = level_value(chosen[j]);
        }
      }
      for (int j = 0; j < kLevels; ++j) search.tau[j] = load(tau[j]);
      search.active = lane_mask(pending);
      walker.run(search);
      ++cuts.walks;
      first = false;
      for (int i = 0; i < count; ++i) {
        if (!(pending >> i & 1u)) continue;
        const auto passed = [&](int passing_level, bool by_count, float squares) {
          if (passing_level > pass[i]) {
            pass[i] = passing_level;
            pass_by_count[i] = by_count;
            pass_squares[i] = squares;
          }
        };
        if (holds(search.overflow, i)) {
          passed(level[kLevels - 1][i], true, limit_of(i));
        } else {
          const float limit = threshold[i] * threshold[i];
          for (int j = 0; j < kLevels; ++j) {
            const bool within = options.stopping == light::StoppingRule::cut_error
                                    ? lane(search.squares[j], i) <= limit
                                    : lane(search.worst[j], i) <= threshold[i];
            const bool too_many = lane(search.count[j], i) > max_cut;
            if (within || too_many)
              passed(level[j][i], too_many, walter ? limit : lane(search.squares[j], i));
            else
              fail[i] = std::min(fail[i], level[j][i]);
          }
        }
        // Level 0 (τ = 0) refines everything that can contribute: it always passes.
        if (fail[i] == 0) passed(0, false, 0.0f);
        if (pass[i] >= fail[i] - 1) {
          if (pass_by_count[i] && fail[i] > top[i] && top[i] < kTopLevel) {
            // Even F(k·ΔY) holds too many clusters: find the largest frontier that does not,
            // above the threshold.
            top[i] = kTopLevel;
            fail[i] = kTopLevel + 1;
            continue;
          }
          const bool coarser = pass_by_count[i] && fail[i] <= top[i];
          frontier[i] = level_value(coarser ? fail[i] : std::max(pass[i], 0));
          // The cut is good for any threshold its Σ b² is within (a cut capped at max_cut only
          // for the one it was chosen for).
          fits[i] = coarser || pass_by_count[i] ? threshold[i] : std::sqrt(pass_squares[i]);
          pending &= ~(1u << i);
        }
      }
    }
  };
  // Walter's rule needs no search, F(k·ΔY) being its cut, unless that holds more than max_cut
  // clusters (shade says where): then, as for cut_error, the largest frontier that does not.
  const auto choose = [&](unsigned lanes_to_choose, const std::array<float, kTileLanes>& guess) {
    if (!walter) return search(lanes_to_choose, guess);
    for (int i = 0; i < count; ++i)
      if (lanes_to_choose >> i & 1u) frontier[i] = fits[i] = threshold[i];
  };
  const auto shade_walk = [&](unsigned lanes_to_shade) {
    walk.levels = 1;
    walk.tau[0] = load(frontier.data());
    walk.active = walk.traced = lane_mask(lanes_to_shade);
    walk.cap = splat(max_cut - 1.0f);
    walker.run(walk);
    ++cuts.walks;
    for (int i = 0; i < count; ++i) {
      if (!(lanes_to_shade >> i & 1u)) continue;
      cuts.radiance[i] = input.albedo[i] * std::numbers::inv_pi_v<float> *
                         glm::vec3(lane(walk.light.x, i), lane(walk.light.y, i), lane(walk.light.z, i));
      cuts.cut_size[i] = static_cast<std::uint32_t>(lane(walk.count[0], i));
      cuts.frontier[i] = frontier[i];
      cuts.frontier_ratio[i] = threshold[i] > 0.0f ? frontier[i] / threshold[i] : 0.0f;
      // Back in ΔY units: without this point's scale and looseness.
      const float factor = scale * looseness_factor[i];
      cuts.meets[i] = factor > 0.0f ? fits[i] / factor : 0.0f;
    }
  };
  const auto shade = [&](unsigned lanes_to_shade) {
    shade_walk(lanes_to_shade);
    const unsigned capped = bits(walk.overflow) & lanes_to_shade;
    if (walter && capped) {
      std::array<float, kTileLanes> at_threshold;
      at_threshold.fill(1.0f);
      search(capped, at_threshold);
      shade_walk(capped);
    }
  };

  // The bounds' looseness at each point: how far the bounds of its cut at k·ΔY exceed that cut's
  // own unshadowed estimate. The actual error scales with what the lights give, not with the
  // worst case, so loose bounds (large clusters seen at grazing angles, far lights) let the
  // threshold grow, by (bounds / estimate)^looseness, at most 4-fold.
  if (options.looseness > 0.0f && !walter) {
    Walk probe;
    probe.levels = 1;
    probe.tau[0] = load(threshold.data());
    probe.active = lane_mask(used);
    probe.traced = Mask{};
    probe.track_worst = false;
    probe.unshadowed = true;
    probe.cap = splat(max_cut - 1.0f);
    walker.run(probe);
    ++cuts.walks;
    for (int i = 0; i < count; ++i) {
      const float estimate = lane(probe.unshadowed_sum, i), bounds = lane(probe.bound_sum, i);
      if (estimate > 0.0f && bounds > estimate)
        looseness_factor[i] = std::min(4.0f, std::pow(bounds / estimate, options.looseness));
      threshold[i] *= looseness_factor[i];
    }
  }
  choose(used, input.guess);
  shade(used);
  std::array<float, kTileLanes> ratio_guess{};
  // The relative rule's luminance came first from a coarse cut, which may have seen light that
  // finer clusters find shadowed: where the chosen cut finds the pixel darker than the
  // threshold assumed, the threshold was too lax, so choose again from the new estimate, until
  // the threshold and the cut's own estimate agree (each round only tightens it).
  for (int round = 0; round < 4 && relative; ++round) {
    unsigned again = 0;
    for (int i = 0; i < count; ++i) {
      if (!(relative >> i & 1u)) continue;
      const float estimate = std::max(0.0f, light::luminance(cuts.radiance[i]));
      if (estimate < 0.95f * relative_luminance[i]) {
        relative_luminance[i] = estimate;
        threshold[i] =
            scale * options.relative_threshold * (estimate + std::max(input.outside[i], 0.0f)) * looseness_factor[i];
        again |= 1u << i;
      }
    }
    if (!again) break;
    for (int i = 0; i < count; ++i) ratio_guess[i] = cuts.frontier_ratio[i];
    choose(again, ratio_guess);
    shade(again);
  }
}

}  // namespace r2m::shade
