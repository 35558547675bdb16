#include "nodes/shade/indirect_lighting.h"

#include <algorithm>

#include <numbers>

#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>

#include "nodes/image/image_payloads.h"
#include "nodes/shade/direct_lighting.h"
#include "nodes/shade/path_tracing.h"
#include "nodes/shade/tile_lightcut.h"

namespace r2m::shade {

LightArrays light_arrays_of(const light::LightTree& tree) {
  LightArrays arrays;
  arrays.emitters.assign(tree.emitters().begin(), tree.emitters().end());
  arrays.intensities.resize(tree.light_count());
  for (std::uint32_t i = 0; i < tree.light_count(); ++i) arrays.intensities[i] = tree.node(i).intensity;
  return arrays;
}

LightArrays light_arrays_of(std::span<const light::Vpl> lights) {
  LightArrays arrays;
  arrays.emitters.reserve(lights.size());
  arrays.intensities.reserve(lights.size());
  for (const light::Vpl& vpl : lights) {
    // The same normalisation as the tree and light::evaluate_vpls: no usable normal, omni.
    const float normal_length_squared = glm::dot(vpl.normal, vpl.normal);
    const bool oriented = vpl.kind == light::EmitterKind::oriented_cosine && std::isfinite(normal_length_squared) &&
                          normal_length_squared > 1e-12f;
    arrays.emitters.push_back({vpl.position, oriented ? light::EmitterKind::oriented_cosine : light::EmitterKind::omni,
                               oriented ? glm::normalize(vpl.normal) : glm::vec3(0, 0, 1)});
    arrays.intensities.push_back(vpl.intensity);
  }
  return arrays;
}

std::uint32_t sum_lights(const accel::AccelState& accel, std::span<const light::EmitterGeometry> emitters,
                         std::span<const glm::vec3> intensities, const glm::vec3& position,
                         const glm::vec3& shading_normal, const glm::vec3& geometric_normal,
                         float min_distance_squared, float offset, glm::dvec3& total) {
  std::uint32_t rays = 0;
  const glm::vec3 origin = position + geometric_normal * offset;
  alignas(64) int valid[16];
  alignas(64) RTCRay16 packet;
  float geometry[16];
  std::uint32_t light_of_lane[16];
  const std::size_t count = emitters.size();
  std::size_t next = 0;
  while (next < count) {
    // Fill a packet with the next lights that face the point; lights behind it need no ray.
    int lanes = 0;
    while (lanes < 16 && next < count) {
      const std::size_t index = next++;
      const light::EmitterGeometry& emitter = emitters[index];
      const float g = light::unshadowed_geometry(position, shading_normal, emitter, min_distance_squared);
      if (!(g > 0.0f)) continue;
      const glm::vec3 ray = emitter.position - origin;
      const float length = glm::length(ray);
      if (!(length > 2.0f * offset)) {
        total += static_cast<double>(g) * glm::dvec3(intensities[index]);
        continue;
      }
      valid[lanes] = -1;
      geometry[lanes] = g;
      light_of_lane[lanes] = static_cast<std::uint32_t>(index);
      packet.org_x[lanes] = origin.x;
      packet.org_y[lanes] = origin.y;
      packet.org_z[lanes] = origin.z;
      packet.dir_x[lanes] = ray.x;
      packet.dir_y[lanes] = ray.y;
      packet.dir_z[lanes] = ray.z;
      packet.tnear[lanes] = 0.0f;
      packet.tfar[lanes] = 1.0f - offset / length;
      packet.time[lanes] = 0.0f;
      packet.mask[lanes] = 0xFFFFFFFFu;
      packet.id[lanes] = static_cast<unsigned>(lanes);
      packet.flags[lanes] = 0;
      ++lanes;
    }
    if (lanes == 0) break;
    for (int lane = lanes; lane < 16; ++lane) valid[lane] = 0;
    accel.occluded16(valid, packet);
    rays += static_cast<std::uint32_t>(lanes);
    // Lanes hold lights in increasing order, so adding them lane by lane keeps light order.
    for (int lane = 0; lane < lanes; ++lane)
      if (packet.tfar[lane] >= 0.0f)
        total += static_cast<double>(geometry[lane]) * glm::dvec3(intensities[light_of_lane[lane]]);
  }
  return rays;
}

light::LightcutResult surface_lightcut(const accel::AccelState& accel, const light::LightTree& tree,
                                       const light::ShadingPoint& point, const glm::vec3& geometric_normal,
                                       const light::LightcutOptions& options, float threshold, float ray_offset,
                                       float luminance_outside_tree, LightcutWorkspace& workspace) {
  if (!(threshold >= 0.0f)) {
    const SurfaceVisibility visible(accel, geometric_normal, ray_offset);
    return light::evaluate_lightcut(tree, point, options, threshold, visible, workspace.scratch,
                                    luminance_outside_tree);
  }
  light::LightcutResult result;
  result.cut_size = light::select_cut(tree, point, options, threshold, workspace.scratch);
  workspace.cut_emitters.clear();
  workspace.cut_intensities.clear();
  for (const std::uint32_t node : workspace.scratch.cut) {
    workspace.cut_emitters.push_back(tree.emitter(tree.node(node).representative));
    workspace.cut_intensities.push_back(tree.node(node).intensity);
  }
  glm::dvec3 total(0.0);
  result.shadow_rays = sum_lights(accel, workspace.cut_emitters, workspace.cut_intensities, point.position,
                                  point.normal, geometric_normal,
                                  light::clamp_distance_squared(options.min_distance), ray_offset, total);
  result.radiance = point.albedo * std::numbers::inv_pi_v<float> * glm::vec3(total);
  return result;
}

namespace {

template <class ShadePixel>
ShadingStatistics for_each_macroblock(const camera::GBuffer& gbuffer, graph::RowBand rows, ShadePixel&& shade_pixel) {
  rows = rows.clamped(gbuffer.height);
  const int macroblocks_x = (gbuffer.width + 15) / 16;
  const int first_row = rows.begin / 16;
  const int macroblocks_y = (rows.end + 15) / 16 - first_row;
  if (macroblocks_y <= 0) return {};
  std::vector<ShadingStatistics> per_macroblock(static_cast<std::size_t>(macroblocks_x) * macroblocks_y);
  oneapi::tbb::parallel_for(0, macroblocks_x * macroblocks_y, [&](int macroblock) {
    const int x0 = (macroblock % macroblocks_x) * 16, y0 = (first_row + macroblock / macroblocks_x) * 16;
    ShadingStatistics& statistics = per_macroblock[static_cast<std::size_t>(macroblock)];
    for (int y = y0; y < std::min(y0 + 16, gbuffer.height); ++y)
      for (int x = x0; x < std::min(x0 + 16, gbuffer.width); ++x) {
        const std::size_t pixel = static_cast<std::size_t>(y) * gbuffer.width + x;
        if (gbuffer.hit(pixel)) shade_pixel(pixel, statistics);
      }
  });
  ShadingStatistics total;
  for (const ShadingStatistics& s : per_macroblock) total.add(s);
  return total;
}

}  // namespace

ShadingStatistics lightcut_pixels(const PixelLightcutInputs& inputs, std::span<glm::vec3> radiance,
                                  std::span<float> cut_sizes) {
  const camera::GBuffer& gbuffer = *inputs.gbuffer;
  const graph::RowBand rows = inputs.rows.clamped(gbuffer.height);
  const int tile_width = std::clamp(inputs.tile.width, 1, 16);
  const int tile_height = std::clamp(inputs.tile.height, 1, 16 / tile_width);
  const int macroblocks_x = (gbuffer.width + 15) / 16;
  const int first_row = rows.begin / 16;
  const int macroblocks_y = (rows.end + 15) / 16 - first_row;
  if (macroblocks_y <= 0) return {};
  oneapi::tbb::enumerable_thread_specific<TileLightcut> workspaces;
  std::vector<ShadingStatistics> per_macroblock(static_cast<std::size_t>(macroblocks_x) * macroblocks_y);
  oneapi::tbb::parallel_for(0, macroblocks_x * macroblocks_y, [&](int macroblock) {
    TileLightcut& cutter = workspaces.local();
    ShadingStatistics& statistics = per_macroblock[static_cast<std::size_t>(macroblock)];
    const int x0 = (macroblock % macroblocks_x) * 16, y0 = (first_row + macroblock / macroblocks_x) * 16;
    const int x1 = std::min(x0 + 16, gbuffer.width), y1 = std::min({y0 + 16, gbuffer.height, rows.end});
    TilePoints points;
    TileCuts cuts;
    std::array<std::size_t, kTileLanes> pixel_of_lane{};
    // Where the previous tile's cuts ended: where to start this one's search (only its speed
    // depends on it).
    std::array<float, kTileLanes> neighbour{};
    int count = 0;
    // Cuts the points gathered so far (a tile, or as much of it as one vector holds).
    const auto cut = [&] {
      if (count == 0) return;
      points.count = count;
      cutter.evaluate(*inputs.accel, *inputs.tree, inputs.options, inputs.ray_offset, points, cuts);
      for (int lane = 0; lane < count; ++lane) {
        const std::size_t pixel = pixel_of_lane[lane];
        radiance[pixel] += cuts.radiance[lane];
        cut_sizes[pixel] = static_cast<float>(cuts.cut_size[lane]);
        if (!inputs.frontiers.empty()) inputs.frontiers[pixel] = cuts.frontier_ratio[lane];
        if (!inputs.meets.empty()) inputs.meets[pixel] = cuts.meets[lane];
        statistics.cut_size_sum += cuts.cut_size[lane];
        statistics.max_cut_size = std::max(statistics.max_cut_size, cuts.cut_size[lane]);
        neighbour[lane] = cuts.frontier_ratio[lane];
      }
      statistics.shading_points += static_cast<std::uint64_t>(count);
      statistics.shadow_rays += cuts.shadow_rays;
      statistics.walks += cuts.walks;
      count = 0;
    };
    for (int ty = std::max(y0, rows.begin); ty < y1; ty += tile_height)
      for (int tx = x0; tx < x1; tx += tile_width) {
        for (int y = ty; y < std::min(ty + tile_height, y1); ++y)
          for (int x = tx; x < std::min(tx + tile_width, x1); ++x) {
            const std::size_t pixel = static_cast<std::size_t>(y) * gbuffer.width + x;
            if (!gbuffer.hit(pixel) || (!inputs.skip.empty() && inputs.skip[pixel])) continue;
            float outside = image::luminance(radiance[pixel]);
            if (!inputs.direct_radiance.empty()) outside += image::luminance(inputs.direct_radiance[pixel]);
            points.position[count] = gbuffer.position[pixel];
            points.shading_normal[count] = gbuffer.shading_normal[pixel];
            points.geometric_normal[count] = gbuffer.geometric_normal[pixel];
            points.albedo[count] = gbuffer.albedo[pixel];
            points.threshold[count] =
                inputs.pixel_thresholds.empty() ? light::kRelativeThreshold : inputs.pixel_thresholds[pixel];
            points.outside[count] = std::max(outside, 0.0f);
            const float previous = inputs.guesses.empty() ? 0.0f : inputs.guesses[pixel];
            points.guess[count] = previous > 0.0f ? previous : neighbour[count];
            pixel_of_lane[count++] = pixel;
            if (count == kTileLanes) cut();
          }
        // Where pixels are skipped, a tile's few left would fill one lane or two of a vector
        // that costs as much as a full one: they wait for the next tiles' (the result does not
        // depend on which points share a vector, only the packets' coherence does).
        if (inputs.skip.empty()) cut();
      }
    cut();
  });
  ShadingStatistics total;
  for (const ShadingStatistics& s : per_macroblock) total.add(s);
  return total;
}

ShadingStatistics all_lights_pixels(const accel::AccelState& accel, const camera::GBuffer& gbuffer,
                                    const LightArrays& lights, float min_distance, float ray_offset,
                                    std::span<glm::vec3> radiance, graph::RowBand rows) {
  if (lights.empty()) return {};
  const float min_distance_squared = light::clamp_distance_squared(min_distance);
  const auto light_count = static_cast<std::uint32_t>(lights.size());
  return for_each_macroblock(gbuffer, rows, [&](std::size_t pixel, ShadingStatistics& statistics) {
    glm::dvec3 total(0.0);
    statistics.shadow_rays += sum_lights(accel, lights, gbuffer.position[pixel], gbuffer.shading_normal[pixel],
                                         gbuffer.geometric_normal[pixel], min_distance_squared, ray_offset, total);
    radiance[pixel] += gbuffer.albedo[pixel] * std::numbers::inv_pi_v<float> * glm::vec3(total);
    ++statistics.shading_points;
    statistics.cut_size_sum += light_count;
    statistics.max_cut_size = std::max(statistics.max_cut_size, light_count);
  });
}

std::uint64_t compensate_clamp(const ClampCompensation& inputs, std::span<glm::vec3> radiance) {
  const accel::AccelState& accel = *inputs.accel;
  const camera::GBuffer& gbuffer = *inputs.gbuffer;
  const float min_distance = inputs.min_distance, offset = inputs.ray_offset;
  const int rays = inputs.rays;
  const std::span<const light::Vpl> emitter_samples = inputs.emitter_samples;
  const graph::RowBand band = inputs.rows.clamped(gbuffer.height);
  if (rays <= 0 || band.rows() == 0 || !(min_distance > 0.0f)) return 0;
  const float min_distance_squared = light::clamp_distance_squared(min_distance);
  const DirectLightingOptions direct_options{.area_samples = static_cast<int>(emitter_samples.size()),
                                             .min_distance = min_distance};
  std::vector<std::uint64_t> per_row(static_cast<std::size_t>(band.rows()), 0);
  oneapi::tbb::parallel_for(band.begin, band.end, [&](int row) {
    std::uint64_t& cast = per_row[static_cast<std::size_t>(row - band.begin)];
    LightcutWorkspace workspace;
    for (int x = 0; x < gbuffer.width; ++x) {
      const std::size_t pixel = static_cast<std::size_t>(row) * gbuffer.width + x;
      if (!gbuffer.hit(pixel)) continue;
      const glm::vec3 normal = gbuffer.shading_normal[pixel], geometric = gbuffer.geometric_normal[pixel];
      const glm::vec3 origin = gbuffer.position[pixel] + geometric * offset;
      const float sign = std::copysign(1.0f, normal.z);
      const float a = -1.0f / (sign + normal.z), b = normal.x * normal.y * a;
      const glm::vec3 tangent(1.0f + sign * normal.x * normal.x * a, sign * b, -sign * normal.x);
      const glm::vec3 bitangent(b, sign + normal.y * normal.y * a, -normal.y);
      glm::dvec3 sum(0.0);
      for (int r = 0; r < rays; ++r) {
        // The same streams as path_trace's, with their own seed: deterministic per pixel.
        SampleStream random(pixel, static_cast<std::uint64_t>(r), 0x6b6b0204ull);
        const float u1 = random.next(), u2 = random.next();
        const float radius = std::sqrt(u1), phi = 2.0f * std::numbers::pi_v<float> * u2;
        const glm::vec3 direction = glm::normalize(tangent * (radius * std::cos(phi)) +
                                                   bitangent * (radius * std::sin(phi)) +
                                                   normal * std::sqrt(std::max(0.0f, 1.0f - u1)));
        if (!(glm::dot(direction, geometric) > 0.0f)) continue;
        RTCHit hit;
        float t = 0.0f;
        ++cast;
        if (!accel.intersect(origin, direction, 0.0f, min_distance, &hit, &t)) continue;
        const accel::SurfaceHit surface = accel.surface(hit, direction, t, 0.0f);
        if (!(std::max(surface.albedo.x, std::max(surface.albedo.y, surface.albedo.z)) > 0.0f)) continue;
        const float share = 1.0f - t * t / min_distance_squared;
        if (!(share > 0.0f)) continue;
        glm::vec3 direct(0.0f);
        cast += direct_radiance(accel, emitter_samples,
                                {surface.position, surface.shading_normal, surface.albedo}, direct_options, offset,
                                direct);
        glm::dvec3 indirect(0.0);
        if (inputs.lights && !inputs.lights->empty())
          cast += sum_lights(accel, *inputs.lights, surface.position, surface.shading_normal,
                             surface.geometric_normal, min_distance_squared, offset, indirect);
        glm::vec3 reflected = direct + surface.albedo * std::numbers::inv_pi_v<float> * glm::vec3(indirect);
        if (inputs.tree && !inputs.tree->empty()) {
          // The relative rule at y, counting what y reflects besides the tree's light.
          const light::LightcutResult cut = surface_lightcut(
              accel, *inputs.tree, {surface.position, surface.shading_normal, surface.albedo},
              surface.geometric_normal, inputs.lightcut, light::kRelativeThreshold, offset,
              static_cast<float>(image::luminance(reflected)), workspace);
          cast += cut.shadow_rays;
          reflected += cut.radiance;
        }
        sum += glm::dvec3(reflected) * static_cast<double>(share);
      }
      // Cosine sampling of a diffuse reflector: (ρ/π) cos θ / (cos θ / π) = ρ per ray.
      radiance[pixel] += gbuffer.albedo[pixel] * glm::vec3(sum / static_cast<double>(rays));
    }
  });
  std::uint64_t total = 0;
  for (std::uint64_t n : per_row) total += n;
  return total;
}

}  // namespace r2m::shade
