#include "nodes/shade/irradiance_cache.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>

#include "nodes/light/halton.h"
#include "nodes/light/vpl.h"
#include "nodes/shade/tile_lightcut.h"

namespace r2m::shade {

struct IrradianceCache::View {
  const camera::GBuffer* gbuffer;
  int tiles_x;
  int tiles_y;
};

namespace {

// Harmonic mean distance to the surfaces seen from a point (Ward's R_i), from `ray_count`
// cosine-distributed rays of a fixed Hammersley pattern in the geometric normal's frame.
// Returns +inf when every ray escapes.
float harmonic_mean_distance(const accel::AccelState& accel, const glm::vec3& position,
                             const glm::vec3& geometric_normal, int ray_count, float offset) {
  const light::Frame frame(geometric_normal);
  const glm::vec3 origin = position + geometric_normal * offset;
  alignas(64) int valid[16];
  alignas(64) RTCRayHit16 packet;
  double inverse_sum = 0.0;
  for (int start = 0; start < ray_count; start += 16) {
    for (int lane = 0; lane < 16; ++lane) {
      const int i = start + lane;
      const float u = (static_cast<float>(i) + 0.5f) / static_cast<float>(ray_count);
      const float v = light::radical_inverse_base2(static_cast<std::uint32_t>(i));
      const float radius = std::sqrt(u);
      const float angle = 2.0f * std::numbers::pi_v<float> * v;
      const glm::vec3 direction = frame.tangent * (radius * std::cos(angle)) +
                                  frame.bitangent * (radius * std::sin(angle)) +
                                  frame.axis * std::sqrt(std::max(0.0f, 1.0f - u));
      valid[lane] = -1;
      packet.ray.org_x[lane] = origin.x;
      packet.ray.org_y[lane] = origin.y;
      packet.ray.org_z[lane] = origin.z;
      packet.ray.dir_x[lane] = direction.x;
      packet.ray.dir_y[lane] = direction.y;
      packet.ray.dir_z[lane] = direction.z;
      packet.ray.tnear[lane] = 0.0f;
      packet.ray.tfar[lane] = std::numeric_limits<float>::infinity();
      packet.ray.time[lane] = 0.0f;
      packet.ray.mask[lane] = 0xFFFFFFFFu;
      packet.ray.id[lane] = static_cast<unsigned>(lane);
      packet.ray.flags[lane] = 0;
      packet.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
      packet.hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
    }
    accel.intersect16(valid, packet, false);
    for (int lane = 0; lane < 16; ++lane)
      if (packet.hit.geomID[lane] != RTC_INVALID_GEOMETRY_ID)
        inverse_sum += 1.0 / std::max(static_cast<double>(packet.ray.tfar[lane]) + offset, 1e-30);
  }
  if (!(inverse_sum > 0.0)) return std::numeric_limits<float>::infinity();
  return static_cast<float>(static_cast<double>(ray_count) / inverse_sum);
}

}  // namespace

float IrradianceCache::weight(const CacheRecord& record, const glm::vec3& position, const glm::vec3& normal) const {
  const float accuracy = options_.accuracy;
  const glm::vec3 offset = position - record.position;
  const float distance = glm::length(offset);
  const float normal_term = std::sqrt(std::max(0.0f, 1.0f - glm::dot(normal, record.normal)));
  const float error = distance / record.harmonic_distance + normal_term;
  if (!(error < accuracy)) return 0.0f;
  // Ward's d_i: a record lying in front of the point sees a different neighbourhood.
  if (glm::dot(offset, record.normal + normal) < -0.02f * record.harmonic_distance) return 0.0f;
  return 1.0f / std::max(error, 1e-3f * accuracy) - 1.0f / accuracy;
}

bool IrradianceCache::covered(const View& view, std::uint32_t pixel) const {
  const camera::GBuffer& gbuffer = *view.gbuffer;
  const int x = static_cast<int>(pixel % gbuffer.width), y = static_cast<int>(pixel / gbuffer.width);
  for (std::uint32_t r : tiles_[static_cast<std::size_t>(y / kTileSize) * view.tiles_x + x / kTileSize])
    if (weight(records_[r], gbuffer.position[pixel], gbuffer.shading_normal[pixel]) > 0.0f) return true;
  return false;
}

float IrradianceCache::record_threshold(const camera::GBuffer& gbuffer, const CacheRecord& record,
                                        std::span<const float> pixel_thresholds) const {
  if (pixel_thresholds.empty()) return light::kRelativeThreshold;
  const int px = static_cast<int>(record.pixel % gbuffer.width), py = static_cast<int>(record.pixel / gbuffer.width);
  const float pixel_size = pixel_size_at(gbuffer, gbuffer.view_depth[record.pixel]);
  const float radius = std::max(1.0f, options_.accuracy * record.harmonic_distance / pixel_size);
  const int reach = static_cast<int>(radius);
  const int step = std::max(1, reach / 8);
  const float inverse_two_sigma_squared = 2.0f / (radius * radius);  // σ = radius / 2
  double total_weight = 0.0, held_weight = 0.0, threshold_sum = 0.0, albedo_sum = 0.0;
  for (int dy = -reach / step * step; dy <= reach; dy += step)
    for (int dx = -reach / step * step; dx <= reach; dx += step) {
      const int x = px + dx, y = py + dy;
      if (x < 0 || y < 0 || x >= gbuffer.width || y >= gbuffer.height) continue;
      const float squared = static_cast<float>(dx * dx + dy * dy);
      if (squared > radius * radius) continue;
      const std::size_t pixel = static_cast<std::size_t>(y) * gbuffer.width + x;
      if (!gbuffer.hit(pixel)) continue;
      const double w = std::exp(-squared * inverse_two_sigma_squared);
      total_weight += w;
      if (pixel_thresholds[pixel] >= 0.0f) {
        held_weight += w;
        threshold_sum += w * pixel_thresholds[pixel];
        albedo_sum += w * light::luminance(gbuffer.albedo[pixel]);
      }
    }
  if (!(held_weight > 0.0 && held_weight >= 0.5 * total_weight)) return light::kRelativeThreshold;
  // The footprint's ΔY, converted to irradiance by π/albedo.
  return albedo_sum > 0.0 ? static_cast<float>(std::numbers::pi * threshold_sum / albedo_sum)
                          : std::numeric_limits<float>::max();
}

void IrradianceCache::bin_records(const View& view, std::size_t first_record) {
  const camera::GBuffer& gbuffer = *view.gbuffer;
  record_seen_.resize(records_.size(), 0);
  for (std::size_t r = first_record; r < records_.size(); ++r) {
    const CacheRecord& record = records_[r];
    // The validity sphere's bounding cube projects inside the hull of its corners' images,
    // as long as every corner is in front of the camera.
    const float radius = options_.accuracy * record.harmonic_distance;
    glm::vec2 lower(std::numeric_limits<float>::infinity()), upper(-std::numeric_limits<float>::infinity());
    int behind = 0;
    for (int corner = 0; corner < 8; ++corner) {
      const glm::vec3 sign((corner & 1) ? 1.0f : -1.0f, (corner & 2) ? 1.0f : -1.0f, (corner & 4) ? 1.0f : -1.0f);
      float depth = 0.0f;
      const glm::vec2 image = gbuffer.camera.project(record.position + radius * sign, gbuffer.width, gbuffer.height, &depth);
      if (!(depth > 1e-6f)) {
        ++behind;
        continue;
      }
      lower = glm::min(lower, image);
      upper = glm::max(upper, image);
    }
    if (behind == 8) continue;
    int tx0 = 0, ty0 = 0, tx1 = view.tiles_x - 1, ty1 = view.tiles_y - 1;
    if (behind == 0) {
      if (upper.x < 0.0f || upper.y < 0.0f || lower.x > static_cast<float>(gbuffer.width) ||
          lower.y > static_cast<float>(gbuffer.height))
        continue;
      tx0 = std::clamp(static_cast<int>(std::floor(lower.x)) / kTileSize, 0, view.tiles_x - 1);
      ty0 = std::clamp(static_cast<int>(std::floor(lower.y)) / kTileSize, 0, view.tiles_y - 1);
      tx1 = std::clamp(static_cast<int>(std::floor(upper.x)) / kTileSize, 0, view.tiles_x - 1);
      ty1 = std::clamp(static_cast<int>(std::floor(upper.y)) / kTileSize, 0, view.tiles_y - 1);
    }
    for (int ty = ty0; ty <= ty1; ++ty)
      for (int tx = tx0; tx <= tx1; ++tx)
        tiles_[static_cast<std::size_t>(ty) * view.tiles_x + tx].push_back(static_cast<std::uint32_t>(r));
    record_seen_[r] = 1;
  }
}

CacheFrameStatistics IrradianceCache::shade(const accel::AccelState& accel, const camera::GBuffer& gbuffer,
                                            const light::LightTree& tree, std::span<const float> pixel_thresholds,
                                            bool keep_records, std::span<glm::vec3> irradiance,
                                            std::span<float> cut_sizes) {
  CacheFrameStatistics statistics;
  const View view{&gbuffer, (gbuffer.width + kTileSize - 1) / kTileSize, (gbuffer.height + kTileSize - 1) / kTileSize};
  const auto rebin_all = [&] {
    tiles_.resize(static_cast<std::size_t>(view.tiles_x) * view.tiles_y);
    for (auto& tile : tiles_) tile.clear();
    record_seen_.assign(records_.size(), 0);
    bin_records(view, 0);
  };
  if (!keep_records) records_.clear();
  rebin_all();
  // A long walkthrough would grow the cache without end: drop what is out of view once it
  // outnumbers what is in view (records are cheap to remake, and this keeps lookups short).
  std::size_t seen = static_cast<std::size_t>(std::count(record_seen_.begin(), record_seen_.end(), 1));
  if (records_.size() > 4 * seen + 4096) {
    std::size_t kept = 0;
    for (std::size_t r = 0; r < records_.size(); ++r)
      if (record_seen_[r]) records_[kept++] = records_[r];
    records_.resize(kept);
    rebin_all();
  }
  statistics.records_reused = seen;
  const std::size_t first_new = records_.size();

  // Placement, coarse to fine; each level's records are evaluated as they are placed.
  const float accuracy = options_.accuracy;
  int top_stride = 1;
  while (top_stride * 2 <= static_cast<int>(options_.max_spacing)) top_stride *= 2;
  const int ray_count = std::max(16, (options_.hemisphere_rays + 15) / 16 * 16);
  std::vector<std::uint32_t> candidates;
  std::vector<std::uint8_t> uncovered;
  oneapi::tbb::enumerable_thread_specific<TileLightcut> cutters;
  std::vector<ShadingStatistics> batch_statistics;
  for (int stride = top_stride; stride >= 1; stride /= 2) {
    candidates.clear();
    for (int y = 0; y < gbuffer.height; y += stride)
      for (int x = 0; x < gbuffer.width; x += stride) {
        if (stride != top_stride && x % (2 * stride) == 0 && y % (2 * stride) == 0) continue;
        const std::size_t pixel = static_cast<std::size_t>(y) * gbuffer.width + x;
        if (gbuffer.hit(pixel)) candidates.push_back(static_cast<std::uint32_t>(pixel));
      }
    uncovered.assign(candidates.size(), 0);
    oneapi::tbb::parallel_for(std::size_t{0}, candidates.size(), [&](std::size_t c) {
      const std::uint32_t pixel = candidates[c];
      uncovered[c] = !covered(view, pixel);
    });
    const std::size_t level_first = records_.size();
    for (std::size_t c = 0; c < candidates.size(); ++c) {
      if (!uncovered[c]) continue;
      const std::uint32_t pixel = candidates[c];
      CacheRecord record;
      record.position = gbuffer.position[pixel];
      record.normal = gbuffer.shading_normal[pixel];
      record.geometric_normal = gbuffer.geometric_normal[pixel];
      record.pixel = pixel;
      records_.push_back(record);
    }
    oneapi::tbb::parallel_for(level_first, records_.size(), [&](std::size_t r) {
      CacheRecord& record = records_[r];
      const float distance = harmonic_mean_distance(accel, record.position, record.geometric_normal, ray_count,
                                                    options_.ray_offset);
      const float pixel_size = pixel_size_at(gbuffer, gbuffer.view_depth[record.pixel]);
      record.harmonic_distance = std::clamp(distance, options_.min_spacing * pixel_size / accuracy,
                                            options_.max_spacing * pixel_size / accuracy);
      record.threshold = record_threshold(gbuffer, record, pixel_thresholds);
    });
    statistics.hemisphere_rays += static_cast<std::uint64_t>(records_.size() - level_first) * ray_count;
    // Lightcuts of this level's records, in batches of one vector's width in placement order
    // (a batch's cuts are each its own: the grouping changes nothing but speed).
    const std::size_t batches = (records_.size() - level_first + kTileLanes - 1) / kTileLanes;
    const std::size_t statistics_first = batch_statistics.size();
    batch_statistics.resize(statistics_first + batches);
    oneapi::tbb::parallel_for(std::size_t{0}, batches, [&](std::size_t batch) {
      const std::size_t first = level_first + batch * kTileLanes;
      const std::size_t last = std::min(records_.size(), first + kTileLanes);
      TilePoints points;
      points.count = static_cast<int>(last - first);
      for (std::size_t r = first; r < last; ++r) {
        const CacheRecord& record = records_[r];
        const std::size_t lane = r - first;
        points.position[lane] = record.position;
        points.shading_normal[lane] = record.normal;
        points.geometric_normal[lane] = record.geometric_normal;
        // Albedo π makes the lightcut's ρ/π factor 1: it returns irradiance, and its bounds are
        // luminances of irradiance, the units the threshold was converted to.
        points.albedo[lane] = glm::vec3(std::numbers::pi_v<float>);
        points.threshold[lane] = record.threshold;
        points.outside[lane] = 0.0f;
        points.guess[lane] = 0.0f;
      }
      TileCuts cuts;
      cutters.local().evaluate(accel, tree, options_.lightcut, options_.ray_offset, points, cuts);
      ShadingStatistics& s = batch_statistics[statistics_first + batch];
      for (std::size_t r = first; r < last; ++r) {
        CacheRecord& record = records_[r];
        record.irradiance = cuts.radiance[r - first];
        record.cut_size = cuts.cut_size[r - first];
        ++s.shading_points;
        s.cut_size_sum += record.cut_size;
        s.max_cut_size = std::max(s.max_cut_size, record.cut_size);
      }
      s.shadow_rays += cuts.shadow_rays;
      s.walks += cuts.walks;
    });
    bin_records(view, level_first);
  }
  statistics.records_new = records_.size() - first_new;
  statistics.records_total = records_.size();
  for (const ShadingStatistics& s : batch_statistics) statistics.lightcuts.add(s);
  for (std::size_t r = 0; r < records_.size(); ++r) {
    if (!record_seen_[r]) continue;
    ++statistics.in_view.shading_points;
    statistics.in_view.cut_size_sum += records_[r].cut_size;
    statistics.in_view.max_cut_size = std::max(statistics.in_view.max_cut_size, records_[r].cut_size);
  }

  // Interpolation.
  oneapi::tbb::parallel_for(0, gbuffer.height, [&](int y) {
    for (int x = 0; x < gbuffer.width; ++x) {
      const std::size_t pixel = static_cast<std::size_t>(y) * gbuffer.width + x;
      irradiance[pixel] = glm::vec3(0.0f);
      cut_sizes[pixel] = 0.0f;
      if (!gbuffer.hit(pixel)) continue;
      const glm::vec3& position = gbuffer.position[pixel];
      const glm::vec3& normal = gbuffer.shading_normal[pixel];
      float weight_sum = 0.0f, cut_sum = 0.0f;
      glm::vec3 sum(0.0f);
      for (std::uint32_t r : tiles_[static_cast<std::size_t>(y / kTileSize) * view.tiles_x + x / kTileSize]) {
        const CacheRecord& record = records_[r];
        const float w = weight(record, position, normal);
        if (!(w > 0.0f)) continue;
        weight_sum += w;
        sum += w * record.irradiance;
        cut_sum += w * static_cast<float>(record.cut_size);
      }
      if (weight_sum > 0.0f) {
        irradiance[pixel] = sum / weight_sum;
        cut_sizes[pixel] = cut_sum / weight_sum;
      }
    }
  });
  return statistics;
}

}  // namespace r2m::shade
