#include "nodes/shade/pixel_reuse.h"

#include <algorithm>
#include <cstring>

namespace r2m::shade {
namespace {

bool same_bits(const glm::vec3& a, const glm::vec3& b) { return std::memcmp(&a, &b, sizeof a) == 0; }

}  // namespace

std::vector<std::uint8_t> PixelReuse::reusable(const camera::GBuffer& gbuffer, std::uint64_t light_version,
                                               std::uint64_t geometry_version, std::span<const float> thresholds,
                                               graph::RowBand rows) const {
  std::vector<std::uint8_t> result;
  if (!gbuffer_ || light_version != light_version_ || geometry_version != geometry_version_ ||
      gbuffer_->width != gbuffer.width || gbuffer_->height != gbuffer.height || gbuffer_->scene != gbuffer.scene ||
      (!thresholds.empty() && thresholds.size() != gbuffer.pixel_count()) || thresholds_.size() != gbuffer.pixel_count() ||
      kept_relative_.size() != gbuffer.pixel_count())
    return result;
  result.assign(gbuffer.pixel_count(), 0);
  bool any = false;
  const graph::RowBand now = rows.clamped(gbuffer.height);
  const std::size_t first = static_cast<std::size_t>(std::max(rows_.begin, now.begin)) * gbuffer.width;
  const std::size_t last = static_cast<std::size_t>(std::min(rows_.end, now.end)) * gbuffer.width;
  for (std::size_t i = first; i < last && i < result.size(); ++i) {
    if (!gbuffer.hit(i) || gbuffer_->object_id[i] != gbuffer.object_id[i] ||
        !same_bits(gbuffer_->position[i], gbuffer.position[i]) ||
        !same_bits(gbuffer_->shading_normal[i], gbuffer.shading_normal[i]) ||
        !same_bits(gbuffer_->albedo[i], gbuffer.albedo[i]))
      continue;
    // Under the relative rule the result is kept only while the rule stays relative (it does not
    // depend on ΔY); under a map, any kept cut that meets the new ΔY serves, whichever rule chose it.
    const float now = thresholds.empty() ? -1.0f : thresholds[i];
    const bool reuse = now >= 0.0f ? thresholds_[i] >= 0.0f && now >= thresholds_[i] : kept_relative_[i] != 0;
    if (reuse) {
      result[i] = 1;
      any = true;
    }
  }
  if (!any) result.clear();
  return result;
}

void PixelReuse::apply(std::span<const std::uint8_t> reusable, std::span<glm::vec3> radiance,
                       std::span<float> cut_sizes) const {
  for (std::size_t i = 0; i < reusable.size(); ++i)
    if (reusable[i]) {
      radiance[i] += added_[i];
      cut_sizes[i] = cut_sizes_[i];
    }
}

void PixelReuse::keep(std::shared_ptr<const camera::GBuffer> gbuffer, std::uint64_t light_version,
                      std::uint64_t geometry_version, std::span<const float> steering,
                      std::span<const float> meets, std::span<const std::uint8_t> reused,
                      std::vector<glm::vec3> added, std::span<const float> cut_sizes, graph::RowBand rows) {
  rows_ = rows.clamped(gbuffer->height);
  gbuffer_ = std::move(gbuffer);
  light_version_ = light_version;
  geometry_version_ = geometry_version;
  const bool had = thresholds_.size() == meets.size() && kept_relative_.size() == meets.size() && !reused.empty();
  std::vector<float> kept(meets.begin(), meets.end());
  std::vector<std::uint8_t> relative(meets.size(), 0);
  for (std::size_t i = 0; i < kept.size(); ++i) {
    if (had && reused[i]) {
      kept[i] = thresholds_[i];
      relative[i] = kept_relative_[i];
    } else {
      relative[i] = steering.empty() || !(steering[i] >= 0.0f);
    }
  }
  thresholds_ = std::move(kept);
  kept_relative_ = std::move(relative);
  added_ = std::move(added);
  cut_sizes_.assign(cut_sizes.begin(), cut_sizes.end());
}

}  // namespace r2m::shade
