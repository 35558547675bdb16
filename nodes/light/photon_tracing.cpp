#include "nodes/light/photon_tracing.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <limits>
#include <numbers>

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/parallel_for.h>

namespace r2m::light {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;

// An orthonormal basis around unit `n` (Duff et al. 2017, branchless).
void basis(const glm::vec3& n, glm::vec3& tangent, glm::vec3& bitangent) {
  const float sign = std::copysign(1.0f, n.z);
  const float a = -1.0f / (sign + n.z);
  const float b = n.x * n.y * a;
  tangent = glm::vec3(1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x);
  bitangent = glm::vec3(b, sign + n.y * n.y * a, -n.y);
}

glm::vec3 cosine_direction(const glm::vec3& normal, float u1, float u2) {
  glm::vec3 tangent, bitangent;
  basis(normal, tangent, bitangent);
  const float r = std::sqrt(u1);
  const float phi = 2.0f * kPi * u2;
  return glm::normalize(tangent * (r * std::cos(phi)) + bitangent * (r * std::sin(phi)) +
                        normal * std::sqrt(std::max(0.0f, 1.0f - u1)));
}

// Uniform over the cap of directions within acos(cos_max) of `axis` (cos_max = -1: the sphere).
glm::vec3 cone_direction(const glm::vec3& axis, float cos_max, float u1, float u2) {
  glm::vec3 tangent, bitangent;
  basis(axis, tangent, bitangent);
  const float cos_theta = 1.0f - u1 * (1.0f - cos_max);
  const float sin_theta = std::sqrt(std::max(0.0f, 1.0f - cos_theta * cos_theta));
  const float phi = 2.0f * kPi * u2;
  return glm::normalize(tangent * (sin_theta * std::cos(phi)) + bitangent * (sin_theta * std::sin(phi)) +
                        axis * cos_theta);
}

// std::llround's result without the libm call (a tenth of a photon frame went there): exact
// for every finite value in the int64 range, as the fraction value - trunc(value) is exact.
std::int64_t round_half_away(double value) {
  const double whole = std::trunc(value);
  const double fraction = value - whole;
  return static_cast<std::int64_t>(whole) + (fraction >= 0.5 ? 1 : 0) - (fraction <= -0.5 ? 1 : 0);
}

bool finite(const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

enum class SourceKind : std::uint8_t { triangle, point, spot, directional };

// One light as photons see it: where they start, how they leave, and the power that its
// selection probability is proportional to.
struct PhotonSource {
  SourceKind kind = SourceKind::point;
  glm::vec3 corner0{0.0f}, corner1{0.0f}, corner2{0.0f};  // triangle, world space
  glm::vec3 position{0.0f};   // point, spot; directional: centre of the emitting disk
  glm::vec3 direction{0.0f};  // triangle: front normal; spot: axis; directional: travel direction
  glm::vec3 power{0.0f};      // triangle, point, directional: W per channel
  glm::vec3 intensity{0.0f};  // spot: W/sr on the axis
  float disk_radius = 0.0f;   // directional
  scene::LightState spot;     // spot: the falloff
  float cone_solid_angle = 0.0f;  // spot: the outer cone the photons are spread over
  double selection_weight = 0.0;  // luminance of the expected power
};

std::vector<PhotonSource> photon_sources(const accel::AccelState& accel, const AnchorSet& anchors) {
  const scene::Scene& scene = accel.scene();
  const scene::SceneState& state = accel.state();
  std::vector<PhotonSource> sources;
  const scene::EmitterTable table = scene.emitters(state);
  for (std::size_t i = 0; i < table.triangles.size(); ++i) {
    const scene::EmissiveTriangle& emitter = table.triangles[i];
    const scene::Object& object = scene.objects[emitter.object];
    const glm::uvec3 corners = object.mesh.triangles[emitter.triangle];
    const glm::mat4& transform = state.object_transforms[emitter.object];
    PhotonSource source;
    source.kind = SourceKind::triangle;
    source.corner0 = glm::vec3(transform * glm::vec4(object.mesh.positions[corners.x], 1.0f));
    source.corner1 = glm::vec3(transform * glm::vec4(object.mesh.positions[corners.y], 1.0f));
    source.corner2 = glm::vec3(transform * glm::vec4(object.mesh.positions[corners.z], 1.0f));
    const glm::vec3 cross = glm::cross(source.corner1 - source.corner0, source.corner2 - source.corner0);
    const float length = glm::length(cross);
    if (!(length > 0.0f)) continue;
    source.direction = cross / length;
    source.power = table.power[i];
    source.selection_weight = luminance(source.power);
    sources.push_back(source);
  }
  const scene::Bounds& bounds = anchors.photon_bounds.empty() ? anchors.static_bounds : anchors.photon_bounds;
  for (const scene::LightState& light : state.lights) {
    PhotonSource source;
    switch (light.type) {
      case scene::LightType::point:
        source.kind = SourceKind::point;
        source.position = light.position;
        source.power = 4.0f * kPi * light.intensity;
        break;
      case scene::LightType::spot: {
        source.kind = SourceKind::spot;
        source.position = light.position;
        source.direction = glm::normalize(light.direction);
        source.intensity = light.intensity;
        source.spot = light;
        source.cone_solid_angle = 2.0f * kPi * (1.0f - light.cos_outer);
        // The falloff between the cones is smooth, so its mean is close to a half: this only
        // steers how many photons the spot gets; their flux is exact whatever it is.
        source.power = light.intensity * (2.0f * kPi * (1.0f - 0.5f * (light.cos_inner + light.cos_outer)));
        break;
      }
      case scene::LightType::directional: {
        if (bounds.empty()) continue;
        source.kind = SourceKind::directional;
        source.direction = glm::normalize(light.direction);
        source.disk_radius = 0.5f * bounds.diagonal();
        source.position = bounds.centre() - source.direction * (1.01f * source.disk_radius);
        source.power = light.intensity * (kPi * source.disk_radius * source.disk_radius);
        break;
      }
    }
    source.selection_weight = luminance(source.power);
    sources.push_back(source);
  }
  std::erase_if(sources, [](const PhotonSource& s) {
    return !(s.selection_weight > 0.0) || !std::isfinite(s.selection_weight) || !finite(s.power);
  });
  return sources;
}

// Halton dimensions of photon `i`: which light, where on it, which direction; then per
// continued bounce: survival, direction.
constexpr int kSourceDimension = 0;
constexpr int kPositionDimension = 1;
constexpr int kEmissionDimension = 3;
constexpr int kFirstBounceDimension = 5;
constexpr int kDimensionsPerBounce = 3;
static_assert(kFirstBounceDimension + kDimensionsPerBounce * (kMaxBounces - 1) + 2 < HaltonSequence::kMaxDimensions);

// One surface interaction of a path, as much as splatting and the bounce rays need again.
struct PathVertex {
  glm::vec3 position{0.0f};
  glm::vec3 normal{0.0f};  // geometric, on the side the photon came from
  glm::vec3 flux{0.0f};    // arriving
  std::uint8_t flags = 0;
};
constexpr std::uint8_t kDynamicVertex = 1;   // on a dynamic object
constexpr std::uint8_t kBackFaceVertex = 2;  // static, behind the triangle's winding normal

struct StoredPath {
  glm::vec3 origin{0.0f};  // on the light
  glm::vec3 escape{0.0f};  // the ray that left the scene after the last vertex; zero: none did
  std::uint32_t first_vertex = 0;  // in its chunk's vertices
  std::uint8_t vertex_count = 0;
  std::uint8_t vertex_capacity = 0;  // slots it owns there, from first_vertex on
  bool near_dynamic = false;  // met a dynamic object or its bounds when it was traced
  std::uint32_t source = 0;   // the light it left: its paths go stale when that light moves
};

// A retraced path overwrites its old slots when it fits and moves to the end otherwise, so a
// frame that changes few paths copies little; the abandoned slots are reclaimed once they
// are half of the whole.
struct ChunkPaths {
  std::vector<StoredPath> paths;
  std::vector<PathVertex> vertices;
  std::size_t abandoned = 0;
  void place(StoredPath& slot, StoredPath path, const PathVertex* path_vertices) {
    if (path.vertex_count <= slot.vertex_capacity) {
      path.first_vertex = slot.first_vertex;
      path.vertex_capacity = slot.vertex_capacity;
    } else {
      abandoned += slot.vertex_capacity;
      path.first_vertex = static_cast<std::uint32_t>(vertices.size());
      path.vertex_capacity = path.vertex_count;
      vertices.resize(vertices.size() + path.vertex_count);
    }
    std::copy(path_vertices, path_vertices + path.vertex_count, vertices.begin() + path.first_vertex);
    slot = path;
  }
  void compact_if_sparse() {
    if (2 * abandoned <= vertices.size()) return;
    std::vector<PathVertex> compact;
    compact.reserve(vertices.size() - abandoned);
    for (StoredPath& path : paths) {
      const auto first = vertices.begin() + path.first_vertex;
      path.first_vertex = static_cast<std::uint32_t>(compact.size());
      path.vertex_capacity = path.vertex_count;
      compact.insert(compact.end(), first, first + path.vertex_count);
    }
    vertices = std::move(compact);
    abandoned = 0;
  }
};

// Counters as signed changes: a retraced path takes its old interactions out and puts its new
// ones in.
struct ChunkResult {
  std::vector<Vpl> dynamic_vpls;
  std::int64_t hits = 0;
  std::int64_t unsplatted_hits = 0;
  std::int64_t dynamic_hits = 0;
  std::int64_t back_face_hits = 0;
  std::uint64_t retraced = 0;
};

// Whether origin + s * direction for some s in [0, s_max] lies in the box. Conservative: a
// NaN anywhere answers yes.
bool segment_meets(const scene::Bounds& box, const glm::vec3& origin, const glm::vec3& direction, float s_max) {
  float low = 0.0f, high = s_max;
  for (int axis = 0; axis < 3; ++axis) {
    if (direction[axis] == 0.0f) {
      if (origin[axis] < box.min[axis] || origin[axis] > box.max[axis]) return false;
      continue;
    }
    const float inverse = 1.0f / direction[axis];
    float entry = (box.min[axis] - origin[axis]) * inverse, exit = (box.max[axis] - origin[axis]) * inverse;
    if (entry > exit) std::swap(entry, exit);
    low = std::max(low, entry);
    high = std::min(high, exit);
    if (low > high) return false;
  }
  return true;
}

}  // namespace

struct PhotonPathCache::State {
  std::shared_ptr<const scene::Scene> scene;  // held, so that its address stays its own
  const AnchorSet* anchors = nullptr;
  const HaltonSequence* halton = nullptr;
  // The bits of the sources and options the paths were traced with (TraceSignature).
  std::vector<std::uint32_t> shared_signature, source_signatures;
  std::vector<ChunkPaths> chunks;
  std::unique_ptr<std::atomic<std::int64_t>[]> deposits;  // 3 per anchor, fixed point
  double units_per_watt = 0.0;
  std::uint64_t hits = 0, unsplatted_hits = 0, dynamic_hits = 0, back_face_hits = 0;
};

PhotonPathCache::PhotonPathCache() = default;
PhotonPathCache::~PhotonPathCache() = default;
PhotonPathCache::PhotonPathCache(PhotonPathCache&&) noexcept = default;
PhotonPathCache& PhotonPathCache::operator=(PhotonPathCache&&) noexcept = default;
void PhotonPathCache::reset() { state_.reset(); }

namespace {

// Everything a trace depends on besides the static scene, the anchors and the sequence.
// The bits a photon path depends on besides the geometry, in two parts. What every path
// depends on: which light each photon index picks and the flux it carries (the lights' kinds
// and selection weights), and the options. And per light, where and how it emits: a light that
// moves or changes makes stale only the paths that left it.
struct TraceSignature {
  std::vector<std::uint32_t> shared;
  std::vector<std::uint32_t> per_source;  // kSourceSignatureWords per source, in source order
};
constexpr std::size_t kSourceSignatureWords = 3 * 10 + 4;

TraceSignature trace_signature(const std::vector<PhotonSource>& sources, const PhotonOptions& options, int bounces,
                               std::size_t k) {
  TraceSignature signature;
  std::vector<std::uint32_t>* bits = &signature.shared;
  const auto add = [&](float value) { bits->push_back(std::bit_cast<std::uint32_t>(value)); };
  const auto add_vector = [&](const glm::vec3& v) {
    for (int c = 0; c < 3; ++c) add(v[c]);
  };
  const auto add_integer = [&](std::uint64_t value) {
    bits->push_back(static_cast<std::uint32_t>(value));
    bits->push_back(static_cast<std::uint32_t>(value >> 32));
  };
  for (const PhotonSource& source : sources) {
    bits = &signature.shared;
    add_integer(static_cast<std::uint64_t>(source.kind));
    add_integer(std::bit_cast<std::uint64_t>(source.selection_weight));
    bits = &signature.per_source;
    for (const glm::vec3* v : {&source.corner0, &source.corner1, &source.corner2, &source.position, &source.direction,
                               &source.power, &source.intensity, &source.spot.position, &source.spot.direction,
                               &source.spot.intensity})
      add_vector(*v);
    add(source.disk_radius);
    add(source.spot.cos_inner);
    add(source.spot.cos_outer);
    add(source.cone_solid_angle);
  }
  bits = &signature.shared;
  add_integer(sources.size());
  add_integer(options.photons);
  add_integer(static_cast<std::uint64_t>(bounces));
  add_integer(static_cast<std::uint64_t>(options.splat));
  add_integer(k);
  add(options.radius);
  add(options.max_distance);
  add(options.normal_similarity);
  add_integer(options.dynamic_photons);
  add(options.ray_offset);
  return signature;
}

}  // namespace

AnchorSet sample_anchors(const accel::AccelState& accel, std::size_t count, std::uint64_t seed) {
  const scene::Scene& scene = accel.scene();
  AnchorSet set;
  set.photon_bounds = scene.bounds(accel.state());
  struct StaticTriangle {
    std::uint32_t object;
    std::uint32_t triangle;
  };
  std::vector<StaticTriangle> triangles;
  std::vector<double> area_cdf;
  double total_area = 0.0;
  for (std::uint32_t o = 0; o < scene.objects.size(); ++o) {
    const scene::Object& object = scene.objects[o];
    if (object.dynamic) continue;
    set.static_bounds.extend(object.mesh.bounds());
    for (std::uint32_t t = 0; t < object.mesh.triangle_count(); ++t) {
      const double area = object.mesh.triangle_area(t);
      if (!(area > 0.0) || !std::isfinite(area)) continue;
      total_area += area;
      triangles.push_back({o, t});
      area_cdf.push_back(total_area);
    }
  }
  set.static_area = static_cast<float>(total_area);
  if (triangles.empty() || count == 0) {
    set.index = AnchorIndex({}, {});
    return set;
  }
  const HaltonSequence halton(seed);
  const float footprint = std::sqrt(set.static_area / static_cast<float>(count));
  set.anchors.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    const double target = (static_cast<double>(i) + 0.5) / static_cast<double>(count) * total_area;
    const std::size_t j = std::min<std::size_t>(
        static_cast<std::size_t>(std::upper_bound(area_cdf.begin(), area_cdf.end(), target) - area_cdf.begin()),
        triangles.size() - 1);
    const double stratum_begin = j == 0 ? 0.0 : area_cdf[j - 1];
    const double within = std::clamp((target - stratum_begin) / (area_cdf[j] - stratum_begin), 0.0, 1.0);
    // Square-root warp: (within, halton) uniform in the unit square -> uniform in the triangle.
    const float s = static_cast<float>(std::sqrt(within));
    const float t = static_cast<float>(halton.sample_double(0, i));
    const float u = s * (1.0f - t), v = s * t;
    const scene::TriangleMesh& mesh = scene.objects[triangles[j].object].mesh;
    Anchor anchor;
    anchor.object = triangles[j].object;
    anchor.triangle = triangles[j].triangle;
    anchor.normal = mesh.geometric_normal(anchor.triangle);
    // Looking straight at the front face from one unit away with a cone as wide as the
    // anchor's share of the area: the texture is filtered over what the anchor stands for.
    const accel::SurfaceHit surface = accel.surface(anchor.object, anchor.triangle, u, v, -anchor.normal, 1.0f, footprint);
    anchor.position = surface.position;
    anchor.albedo = surface.albedo;
    set.anchors.push_back(anchor);
  }
  std::vector<glm::vec3> positions(count), normals(count);
  for (std::size_t i = 0; i < count; ++i) {
    positions[i] = set.anchors[i].position;
    normals[i] = set.anchors[i].normal;
  }
  set.index = AnchorIndex(positions, normals);
  return set;
}

PhotonResult trace_photons(const accel::AccelState& accel, const AnchorSet& anchors, const HaltonSequence& halton,
                           const PhotonOptions& options, PhotonPathCache* cache) {
  PhotonResult result;
  result.anchor_flux.assign(anchors.anchors.size(), glm::vec3(0.0f));
  const std::vector<PhotonSource> sources = photon_sources(accel, anchors);
  if (sources.empty() || options.photons == 0) {
    if (cache) cache->reset();
    return result;
  }

  std::vector<double> source_cdf;
  double total_weight = 0.0;
  for (const PhotonSource& source : sources) {
    total_weight += source.selection_weight;
    source_cdf.push_back(total_weight);
    result.emitted_power += source.power;
  }
  const std::uint64_t photon_count = options.photons;
  const int bounces = std::clamp(options.bounces, 1, kMaxBounces);
  const std::uint64_t dynamic_photons = std::min(options.dynamic_photons, photon_count);
  const float dynamic_scale =
      dynamic_photons > 0 ? static_cast<float>(static_cast<double>(photon_count) / static_cast<double>(dynamic_photons))
                          : 0.0f;
  const float min_cos = options.normal_similarity;
  const std::size_t k = static_cast<std::size_t>(std::clamp<int>(options.k, 1, AnchorIndex::kMaxNeighbours - 1));

  // Fixed-point deposits: 2^30 units per mean photon flux, lowered when the worst case (every
  // photon of every bounce on one anchor, channels up to 16x the luminance) could overflow.
  const double mean_photon_flux = total_weight / static_cast<double>(photon_count);
  const double headroom = 0x1p62 / (static_cast<double>(photon_count) * bounces * 16.0 * mean_photon_flux);
  const double units_per_watt = std::min(0x1p30 / mean_photon_flux, headroom);
  const double max_units = 0x1p62;

  constexpr std::uint64_t kChunk = 512;
  const std::uint64_t chunk_count = (photon_count + kChunk - 1) / kChunk;

  // The dynamic objects' world bounds, widened far beyond rounding: a path whose segments
  // stay outside them cannot have met a dynamic triangle.
  const scene::Scene& scene = accel.scene();
  std::vector<scene::Bounds> dynamic_bounds;
  {
    const scene::Bounds& extent = anchors.static_bounds.empty() ? anchors.photon_bounds : anchors.static_bounds;
    const float margin = 1e-3f * std::max(extent.diagonal(), 1e-6f) + 4.0f * options.ray_offset;
    for (std::uint32_t o = 0; o < scene.objects.size(); ++o) {
      if (!scene.objects[o].dynamic) continue;
      scene::Bounds bounds = scene.objects[o].mesh.bounds().transformed(accel.state().object_transforms[o]);
      if (bounds.empty()) continue;
      bounds.min -= glm::vec3(margin);
      bounds.max += glm::vec3(margin);
      dynamic_bounds.push_back(bounds);
    }
  }
  const auto meets_dynamic = [&](const glm::vec3& origin, const glm::vec3& direction, float s_max) {
    for (const scene::Bounds& bounds : dynamic_bounds)
      if (segment_meets(bounds, origin, direction, s_max)) return true;
    return false;
  };

  // Reuse the cached paths only if they were traced under the same lights and options.
  PhotonPathCache::State* state = nullptr;
  bool reuse = false;
  std::unique_ptr<std::atomic<std::int64_t>[]> local_deposits;
  // Per light, whether it changed since the paths were traced (only when they are reused).
  std::vector<std::uint8_t> source_changed;
  if (cache) {
    TraceSignature signature = trace_signature(sources, options, bounces, k);
    if (!cache->state_) cache->state_ = std::make_unique<PhotonPathCache::State>();
    state = cache->state_.get();
    reuse = state->scene == accel.scene_ptr() && state->anchors == &anchors && state->halton == &halton &&
            state->shared_signature == signature.shared && state->units_per_watt == units_per_watt &&
            state->chunks.size() == chunk_count && state->source_signatures.size() == signature.per_source.size();
    if (reuse) {
      source_changed.assign(sources.size(), 0);
      for (std::size_t source = 0; source < sources.size(); ++source)
        source_changed[source] = !std::equal(signature.per_source.begin() + source * kSourceSignatureWords,
                                             signature.per_source.begin() + (source + 1) * kSourceSignatureWords,
                                             state->source_signatures.begin() + source * kSourceSignatureWords);
    } else {
      *state = PhotonPathCache::State{};
      state->scene = accel.scene_ptr();
      state->anchors = &anchors;
      state->halton = &halton;
      state->shared_signature = std::move(signature.shared);
      state->units_per_watt = units_per_watt;
      state->chunks.resize(chunk_count);
      state->deposits = std::make_unique<std::atomic<std::int64_t>[]>(3 * anchors.anchors.size());
    }
    state->source_signatures = std::move(signature.per_source);
  } else {
    local_deposits = std::make_unique<std::atomic<std::int64_t>[]>(3 * anchors.anchors.size());
  }
  std::atomic<std::int64_t>* deposits = state ? state->deposits.get() : local_deposits.get();
  std::vector<ChunkResult> chunks(chunk_count);

  // Density estimation onto the anchors: weights over a kernel, normalised so that the
  // photon's whole flux lands on anchors (energy is conserved exactly). `sign` -1 takes back
  // what the same vertex deposited before. Returns false when no anchor was in reach.
  struct SplatScratch {
    AnchorNeighbour nearest[AnchorIndex::kMaxNeighbours];
    std::vector<AnchorNeighbour> in_radius;
  };
  const auto splat = [&](const PathVertex& vertex, std::int64_t sign, SplatScratch& scratch) {
    std::size_t used = 0;
    float kernel_squared = 0.0f;
    const AnchorNeighbour* neighbours = scratch.nearest;
    if (options.splat == SplatKernel::nearest) {
      const std::size_t found =
          anchors.index.nearest(vertex.position, vertex.normal, min_cos, k + 1, options.max_distance, scratch.nearest);
      used = std::min(found, k);
      kernel_squared = found == k + 1 ? scratch.nearest[k].distance_squared : options.max_distance * options.max_distance;
    } else {
      anchors.index.within(vertex.position, vertex.normal, min_cos, options.radius, scratch.in_radius);
      used = scratch.in_radius.size();
      kernel_squared = options.radius * options.radius;
      neighbours = scratch.in_radius.data();
    }
    if (used == 0) return false;
    float weight_sum = 0.0f;
    for (std::size_t n = 0; n < used; ++n)
      weight_sum += std::max(0.0f, 1.0f - neighbours[n].distance_squared / kernel_squared);
    const bool uniform = !(weight_sum > 0.0f);  // every neighbour exactly on the kernel's edge
    for (std::size_t n = 0; n < used; ++n) {
      const float weight = uniform ? 1.0f / static_cast<float>(used)
                                   : std::max(0.0f, 1.0f - neighbours[n].distance_squared / kernel_squared) / weight_sum;
      for (int channel = 0; channel < 3; ++channel) {
        const double units = std::min(max_units, static_cast<double>(vertex.flux[channel] * weight) * units_per_watt);
        const std::int64_t quantised = round_half_away(units);
        if (quantised != 0)
          deposits[3 * neighbours[n].anchor + channel].fetch_add(sign * quantised, std::memory_order_relaxed);
      }
    }
    return true;
  };
  // A vertex's share of the counters, and of the deposits unless it is on a dynamic object.
  const auto account = [&](const PathVertex& vertex, std::int64_t sign, ChunkResult& out, SplatScratch& scratch) {
    out.hits += sign;
    if (vertex.flags & kDynamicVertex) {
      out.dynamic_hits += sign;
      return;
    }
    if (vertex.flags & kBackFaceVertex) out.back_face_hits += sign;
    if (!splat(vertex, sign, scratch)) out.unsplatted_hits += sign;
  };

  // Traces photon `photon` from scratch into `vertices` (kMaxBounces of them) and deposits it.
  const auto trace_path = [&](std::uint64_t photon, PathVertex* vertices, ChunkResult& out, SplatScratch& scratch) {
    StoredPath path;
    const std::uint64_t index = photon + 1;
    const double pick = halton.sample_double(kSourceDimension, index) * total_weight;
    const std::size_t source_index = std::min<std::size_t>(
        static_cast<std::size_t>(std::upper_bound(source_cdf.begin(), source_cdf.end(), pick) - source_cdf.begin()),
        sources.size() - 1);
    const PhotonSource& source = sources[source_index];
    path.source = static_cast<std::uint32_t>(source_index);
    const float probability = static_cast<float>(source.selection_weight / total_weight);
    const float per_photon = 1.0f / (probability * static_cast<float>(photon_count));
    const float p1 = halton.sample(kPositionDimension, index), p2 = halton.sample(kPositionDimension + 1, index);
    const float e1 = halton.sample(kEmissionDimension, index), e2 = halton.sample(kEmissionDimension + 1, index);
    glm::vec3 origin, direction, flux;
    switch (source.kind) {
      case SourceKind::triangle: {
        const float s = std::sqrt(p1);
        origin = (1.0f - s) * source.corner0 + s * (1.0f - p2) * source.corner1 + s * p2 * source.corner2 +
                 source.direction * options.ray_offset;
        direction = cosine_direction(source.direction, e1, e2);
        flux = source.power * per_photon;
        break;
      }
      case SourceKind::point:
        origin = source.position;
        direction = cone_direction(glm::vec3(0.0f, 0.0f, 1.0f), -1.0f, e1, e2);
        flux = source.power * per_photon;
        break;
      case SourceKind::spot:
        origin = source.position;
        direction = cone_direction(source.direction, source.spot.cos_outer, e1, e2);
        flux = source.intensity * (source.spot.spot_factor(direction) * source.cone_solid_angle * per_photon);
        break;
      case SourceKind::directional: {
        glm::vec3 tangent, bitangent;
        basis(source.direction, tangent, bitangent);
        const float r = source.disk_radius * std::sqrt(p1), phi = 2.0f * kPi * p2;
        origin = source.position + tangent * (r * std::cos(phi)) + bitangent * (r * std::sin(phi));
        direction = source.direction;
        flux = source.power * per_photon;
        break;
      }
    }
    path.origin = origin;
    if (!finite(flux) || !finite(origin) || !finite(direction)) return path;

    for (int bounce = 1; bounce <= bounces; ++bounce) {
      if (!(std::max(flux.x, std::max(flux.y, flux.z)) > 0.0f)) break;
      RTCHit hit;
      float t = 0.0f;
      if (!accel.intersect(origin, direction, 0.0f, std::numeric_limits<float>::infinity(), &hit, &t)) {
        path.escape = direction;
        path.near_dynamic |= meets_dynamic(origin, direction, std::numeric_limits<float>::infinity());
        break;
      }
      const accel::SurfaceHit surface = accel.surface(hit, direction, t, 0.0f);
      PathVertex vertex;
      vertex.position = surface.position;
      vertex.normal = surface.geometric_normal;
      vertex.flux = flux;
      path.near_dynamic |= meets_dynamic(origin, vertex.position - origin, 1.0f);
      if (scene.objects[surface.object].dynamic) {
        vertex.flags = kDynamicVertex;
        path.near_dynamic = true;
        if (photon < dynamic_photons) {
          Vpl vpl;
          vpl.position = surface.position;
          vpl.normal = surface.geometric_normal;
          vpl.intensity = flux * surface.albedo * (dynamic_scale / kPi);
          vpl.kind = EmitterKind::oriented_cosine;
          out.dynamic_vpls.push_back(vpl);
        }
      } else if (!surface.front_face) {
        vertex.flags = kBackFaceVertex;
      }
      account(vertex, 1, out, scratch);
      vertices[path.vertex_count++] = vertex;
      if (bounce == bounces) break;
      // Russian roulette by albedo: survive with the largest channel's albedo and carry
      // flux * albedo / survival, so the expected flux is flux * albedo per channel.
      const glm::vec3 albedo = glm::clamp(surface.albedo, glm::vec3(0.0f), glm::vec3(1.0f));
      const float survival = std::max(albedo.x, std::max(albedo.y, albedo.z));
      const int dimension = kFirstBounceDimension + kDimensionsPerBounce * (bounce - 1);
      if (!(survival > 0.0f) || halton.sample(dimension, index) >= survival) break;
      flux *= albedo / survival;
      origin = surface.position + surface.geometric_normal * options.ray_offset;
      direction = cosine_direction(surface.geometric_normal, halton.sample(dimension + 1, index),
                                   halton.sample(dimension + 2, index));
    }
    return path;
  };

  // Whether a path traced at another state of the dynamic objects and lights may differ at this one.
  const auto stale = [&](const StoredPath& path, const std::vector<PathVertex>& vertices) {
    if (path.near_dynamic || source_changed[path.source]) return true;
    glm::vec3 origin = path.origin;
    for (std::uint32_t v = path.first_vertex; v < path.first_vertex + path.vertex_count; ++v) {
      if (meets_dynamic(origin, vertices[v].position - origin, 1.0f)) return true;
      origin = vertices[v].position + vertices[v].normal * options.ray_offset;
    }
    return path.escape != glm::vec3(0.0f) && meets_dynamic(origin, path.escape, std::numeric_limits<float>::infinity());
  };

  // With reusable paths, first take back the deposits of those that went stale, then trace
  // them again: the running sums never hold more than one trace's worth, as without a cache.
  std::vector<std::uint8_t> retrace;
  std::vector<std::uint8_t> chunk_changed;
  if (reuse) {
    retrace.assign(photon_count, 0);
    chunk_changed.assign(chunk_count, 0);
    oneapi::tbb::parallel_for(oneapi::tbb::blocked_range<std::uint64_t>(0, chunk_count), [&](const auto& range) {
      SplatScratch scratch;
      for (std::uint64_t chunk = range.begin(); chunk != range.end(); ++chunk) {
        const ChunkPaths& old = state->chunks[chunk];
        for (std::uint64_t p = 0; p < old.paths.size(); ++p) {
          const StoredPath& path = old.paths[p];
          if (!stale(path, old.vertices)) continue;
          retrace[chunk * kChunk + p] = 1;
          chunk_changed[chunk] = 1;
          for (std::uint32_t v = path.first_vertex; v < path.first_vertex + path.vertex_count; ++v)
            account(old.vertices[v], -1, chunks[chunk], scratch);
        }
      }
    });
  }

  oneapi::tbb::parallel_for(oneapi::tbb::blocked_range<std::uint64_t>(0, chunk_count), [&](const auto& range) {
    SplatScratch scratch;
    PathVertex vertices[kMaxBounces];
    ChunkPaths untracked;
    for (std::uint64_t chunk = range.begin(); chunk != range.end(); ++chunk) {
      ChunkResult& out = chunks[chunk];
      const std::uint64_t first = chunk * kChunk, end = std::min(photon_count, (chunk + 1) * kChunk);
      if (!reuse) {
        ChunkPaths& paths = state ? state->chunks[chunk] : untracked;
        paths = ChunkPaths{};
        paths.paths.resize(end - first);
        for (std::uint64_t photon = first; photon < end; ++photon)
          paths.place(paths.paths[photon - first], trace_path(photon, vertices, out, scratch), vertices);
        out.retraced = end - first;
        continue;
      }
      if (!chunk_changed[chunk]) continue;
      ChunkPaths& paths = state->chunks[chunk];
      for (std::uint64_t photon = first; photon < end; ++photon) {
        if (!retrace[photon]) continue;
        paths.place(paths.paths[photon - first], trace_path(photon, vertices, out, scratch), vertices);
        ++out.retraced;
      }
      paths.compact_if_sparse();
    }
  });

  std::int64_t hits = state && reuse ? static_cast<std::int64_t>(state->hits) : 0;
  std::int64_t unsplatted_hits = state && reuse ? static_cast<std::int64_t>(state->unsplatted_hits) : 0;
  std::int64_t dynamic_hits = state && reuse ? static_cast<std::int64_t>(state->dynamic_hits) : 0;
  std::int64_t back_face_hits = state && reuse ? static_cast<std::int64_t>(state->back_face_hits) : 0;
  result.photons = photon_count;
  for (ChunkResult& chunk : chunks) {
    hits += chunk.hits;
    unsplatted_hits += chunk.unsplatted_hits;
    dynamic_hits += chunk.dynamic_hits;
    back_face_hits += chunk.back_face_hits;
    result.retraced_paths += chunk.retraced;
    result.dynamic_vpls.insert(result.dynamic_vpls.end(), chunk.dynamic_vpls.begin(), chunk.dynamic_vpls.end());
  }
  result.hits = static_cast<std::uint64_t>(hits);
  result.unsplatted_hits = static_cast<std::uint64_t>(unsplatted_hits);
  result.dynamic_hits = static_cast<std::uint64_t>(dynamic_hits);
  result.back_face_hits = static_cast<std::uint64_t>(back_face_hits);
  if (state) {
    state->hits = result.hits;
    state->unsplatted_hits = result.unsplatted_hits;
    state->dynamic_hits = result.dynamic_hits;
    state->back_face_hits = result.back_face_hits;
  }
  const double watts_per_unit = 1.0 / units_per_watt;
  for (std::size_t a = 0; a < anchors.anchors.size(); ++a)
    for (int channel = 0; channel < 3; ++channel)
      result.anchor_flux[a][channel] =
          static_cast<float>(static_cast<double>(deposits[3 * a + channel].load(std::memory_order_relaxed)) * watts_per_unit);
  return result;
}

std::vector<Vpl> anchor_lights(const AnchorSet& anchors, const std::vector<glm::vec3>& anchor_flux) {
  std::vector<Vpl> lights(anchors.anchors.size());
  for (std::size_t i = 0; i < lights.size(); ++i) {
    const Anchor& anchor = anchors.anchors[i];
    lights[i].position = anchor.position;
    lights[i].normal = anchor.normal;
    lights[i].kind = EmitterKind::oriented_cosine;
    const glm::vec3 intensity = i < anchor_flux.size() ? anchor_flux[i] * anchor.albedo / kPi : glm::vec3(0.0f);
    lights[i].intensity = finite(intensity) ? glm::max(intensity, glm::vec3(0.0f)) : glm::vec3(0.0f);
  }
  return lights;
}

}  // namespace r2m::light
