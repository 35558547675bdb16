#include "nodes/shade/shading_outputs.h"

#include <algorithm>

#include "nodes/perceptual/threshold_maps.h"

namespace r2m::shade {

std::vector<float> pixel_thresholds_from(const perceptual::ThresholdMap* map, const camera::GBuffer& gbuffer) {
  if (!map || map->threshold.empty()) return {};
  if (map->width != gbuffer.width || map->height != gbuffer.height)
    throw graph::NodeError("threshold map is " + std::to_string(map->width) + "x" + std::to_string(map->height) +
                           ", the G-buffer " + std::to_string(gbuffer.width) + "x" + std::to_string(gbuffer.height));
  std::vector<float> thresholds(gbuffer.pixel_count(), light::kRelativeThreshold);
  for (std::size_t i = 0; i < thresholds.size(); ++i) {
    const float value = map->threshold[i];
    // A NaN or negative ΔY says nothing usable: that pixel falls back to the relative rule.
    if (map->holds(i) && value >= 0.0f) thresholds[i] = value;
  }
  return thresholds;
}

std::vector<float> steering_thresholds(std::span<const float> pixel_thresholds, std::span<const glm::vec3> radiance,
                                       std::span<const glm::vec3> direct_radiance, float relative_threshold) {
  std::vector<float> result(radiance.size());
  for (std::size_t i = 0; i < radiance.size(); ++i) {
    const bool absolute = !pixel_thresholds.empty() && pixel_thresholds[i] >= 0.0f;
    const float pixel = light::luminance(radiance[i]) + (direct_radiance.empty() ? 0.0f : light::luminance(direct_radiance[i]));
    result[i] = absolute ? pixel_thresholds[i] : relative_threshold * pixel;
  }
  return result;
}

std::span<const glm::vec3> direct_radiance_of(const image::RadianceImage* direct, const camera::GBuffer& gbuffer) {
  if (!direct) return {};
  if (direct->width != gbuffer.width || direct->height != gbuffer.height)
    throw graph::NodeError("direct radiance is " + std::to_string(direct->width) + "x" +
                             std::to_string(direct->height) + ", the G-buffer " + std::to_string(gbuffer.width) + "x" +
                             std::to_string(gbuffer.height));
  return direct->pixels;
}

void publish_cut_statistics(graph::Context& context, const ShadingStatistics& statistics,
                            std::uint64_t extra_shadow_rays, const camera::GBuffer& gbuffer,
                            std::span<const float> cut_sizes, std::span<const float> thresholds, float cut_scale) {
  context.counter("mean_cut_size", statistics.mean_cut_size());
  context.counter("max_cut_size", statistics.max_cut_size);
  context.counter("shadow_rays", static_cast<double>(statistics.shadow_rays + extra_shadow_rays));
  if (statistics.walks) context.counter("tree_walks", static_cast<double>(statistics.walks));
  context.frame_stat("mean_cut_size", statistics.mean_cut_size());
  if (context.dump_wanted(graph::DumpKind::aux, "cutsize"))
    context.dump(graph::DumpKind::aux, "cutsize", gbuffer.width, gbuffer.height, 1,
                 std::vector<float>(cut_sizes.begin(), cut_sizes.end()));
  if (!thresholds.empty() && context.dump_wanted(graph::DumpKind::aux, "threshold"))
    context.dump(graph::DumpKind::aux, "threshold", gbuffer.width, gbuffer.height, 1,
                 std::vector<float>(thresholds.begin(), thresholds.end()));
  if (context.dump_wanted(graph::DumpKind::map, "cutsize"))
    context.dump(graph::DumpKind::map, "cutsize", gbuffer.width, gbuffer.height,
                 perceptual::false_colour(cut_sizes, perceptual::ColourRange{1.0f, std::max(2.0f, cut_scale), true}));
}

std::vector<graph::DumpSpec> cut_dumps() {
  return {{"cutsize", graph::DumpKind::aux, "each pixel's cut size"},
          {"threshold", graph::DumpKind::aux, "the ΔY that steered each pixel's cut, the relative fallback applied"},
          {"cutsize", graph::DumpKind::map, "cut sizes in false colour, logarithmic from 1 to max_cut"}};
}

std::uint64_t add_dynamic_vpls(const accel::AccelState& accel, const camera::GBuffer& gbuffer,
                               const light::DynamicVpls* dynamic, float min_distance, float ray_offset,
                               std::span<glm::vec3> radiance, graph::RowBand rows) {
  if (!dynamic || dynamic->lights.empty()) return 0;
  return all_lights_pixels(accel, gbuffer, light_arrays_of(dynamic->lights), min_distance, ray_offset, radiance, rows)
      .shadow_rays;
}

float scene_diagonal(const accel::AccelState& accel) {
  return std::max(1e-6f, accel.scene().bounds(accel.state()).diagonal());
}

graph::ParamSpec stopping_rule_parameter() {
  return {.name = "stopping", .kind = graph::ParamKind::choice, .default_value = "cut_error",
          .choices = {"cut_error", "worst_cluster"},
          .doc = "cut_error: the bounds' root-sum-square below ΔY; worst_cluster: Walter's, each bound below ΔY"};
}

graph::ParamSpec tile_parameter() {
  return {.name = "tile", .kind = graph::ParamKind::choice, .default_value = "4x4",
          .choices = {"4x4", "8x2", "16x1", "1x1"},
          .doc = "pixels whose cuts are refined together (speed only: the image is the same)"};
}

PixelLightcutInputs::Tile tile_named(const std::string& name) {
  const auto x = name.find('x');
  return {std::stoi(name.substr(0, x)), std::stoi(name.substr(x + 1))};
}

// The defaults were chosen by bench/lightcut_budget_bench (the closing notes give the runs):
// with them the per-pixel cuts' p99 of actual error / ΔY lies between 0.7 and 1.0 with at most
// 1 % of pixels over ΔY on the Cornell box and Sponza at qscale 2 to 48 and under the 2 % rule.
graph::ParamSpec error_scale_parameter() {
  return {.name = "error_scale", .kind = graph::ParamKind::real, .default_value = "1.3", .min = 0.1, .max = 100,
          .doc = "the cut stops once its bound-based error is below error_scale x ΔY (the bounds overestimate)"};
}

graph::ParamSpec looseness_parameter() {
  return {.name = "looseness", .kind = graph::ParamKind::real, .default_value = "0.5", .min = 0, .max = 1,
          .doc = "ΔY grows by (sum of bounds / unshadowed estimate) to this power where bounds are loose"};
}

light::StoppingRule stopping_rule_named(const std::string& name) {
  return name == "worst_cluster" ? light::StoppingRule::worst_cluster : light::StoppingRule::cut_error;
}

}  // namespace r2m::shade
