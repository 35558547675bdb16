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
      (!thresholds.empty() && thresholds.size() != gbuffer.pixel_count()) || thresholds_.size() != gbuffer.pixel_count())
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
    const float now = thresholds.empty() ? -1.0f : thresholds[i];
    const float then = thresholds_[i];
    const bool relative_both = !(now >= 0.0f) && !(then >= 0.0f);
    if (relative_both || (now >= 0.0f && then >= 0.0f && now >= then)) {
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
                      std::uint64_t geometry_version, std::span<const float> thresholds,
                      std::span<const std::uint8_t> reused, std::vector<glm::vec3> added,
                      std::span<const float> cut_sizes, graph::RowBand rows) {
  rows_ = rows.clamped(gbuffer->height);
  gbuffer_ = std::move(gbuffer);
  light_version_ = light_version;
  geometry_version_ = geometry_version;
  std::vector<float> kept(thresholds.begin(), thresholds.end());
  if (!reused.empty() && thresholds_.size() == kept.size())
    for (std::size_t i = 0; i < kept.size(); ++i)
      if (reused[i]) kept[i] = thresholds_[i];
  thresholds_ = std::move(kept);
  added_ = std::move(added);
  cut_sizes_.assign(cut_sizes.begin(), cut_sizes.end());
}

}  // namespace r2m::shade
