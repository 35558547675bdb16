#include "nodes/shade/path_tracing.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <oneapi/tbb/parallel_for.h>

#include "nodes/light/vpl.h"

namespace r2m::shade {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;

std::uint64_t mix(std::uint64_t z) {
  // splitmix64's finaliser: neighbouring pixels and samples get unrelated streams.
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

// An orthonormal basis around unit `n` (Duff et al. 2017), as photon tracing builds it.
void basis(const glm::vec3& n, glm::vec3& tangent, glm::vec3& bitangent) {
  const float sign = std::copysign(1.0f, n.z);
  const float a = -1.0f / (sign + n.z);
  const float b = n.x * n.y * a;
  tangent = glm::vec3(1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x);
  bitangent = glm::vec3(b, sign + n.y * n.y * a, -n.y);
}

// The power heuristic (Veach 1997) for the strategy of pdf `a` against the other's `b`.
float power_heuristic(float a, float b) {
  if (!(a < std::numeric_limits<float>::infinity())) return 1.0f;
  const float a2 = a * a, b2 = b * b;
  return a2 + b2 > 0.0f ? a2 / (a2 + b2) : 0.0f;
}

float largest(const glm::vec3& v) { return std::max(v.x, std::max(v.y, v.z)); }

}  // namespace

SampleStream::SampleStream(std::uint64_t pixel, std::uint64_t sample, std::uint64_t seed) {
  // PCG32's seeding: the stream selector must be odd; two steps stir the initial state in.
  increment_ = (mix(sample ^ mix(seed)) << 1) | 1u;
  state_ = 0;
  next();
  state_ += mix(pixel + mix(seed + 0x5851f42d4c957f2dull));
  next();
}

float SampleStream::next() {
  const std::uint64_t old = state_;
  state_ = old * 6364136223846793005ull + increment_;
  const auto shifted = static_cast<std::uint32_t>(((old >> 18) ^ old) >> 27);
  const auto rotation = static_cast<std::uint32_t>(old >> 59);
  const std::uint32_t bits = (shifted >> rotation) | (shifted << ((0u - rotation) & 31u));
  return static_cast<float>(bits >> 8) * 0x1p-24f;
}

PathTracer::PathTracer(const accel::AccelState& accel, const PathTraceOptions& options)
    : accel_(accel), options_(options) {
  const scene::Scene& scene = accel.scene();
  light_of_triangle_.resize(scene.objects.size());
  const scene::EmitterTable table = scene.emitters(accel.state());
  if (!(table.total_power > 0.0f)) return;
  float cumulative = 0.0f;
  for (std::size_t i = 0; i < table.triangles.size(); ++i) {
    const scene::EmissiveTriangle& emitter = table.triangles[i];
    const glm::uvec3 corners = scene.objects[emitter.object].mesh.triangles[emitter.triangle];
    const std::vector<glm::vec3>& positions = accel.object_positions(emitter.object);
    const glm::mat4& transform = accel.object_transform(emitter.object);
    const glm::vec3 a(transform * glm::vec4(positions[corners.x], 1.0f));
    const glm::vec3 b(transform * glm::vec4(positions[corners.y], 1.0f));
    const glm::vec3 c(transform * glm::vec4(positions[corners.z], 1.0f));
    const glm::vec3 cross = glm::cross(b - a, c - a);
    const float double_area = glm::length(cross);
    const float power = light::luminance(table.power[i]);
    if (!(double_area > 0.0f) || !(power > 0.0f) || !std::isfinite(power)) continue;
    std::vector<std::int32_t>& of_object = light_of_triangle_[emitter.object];
    if (of_object.empty()) of_object.assign(scene.objects[emitter.object].mesh.triangle_count(), -1);
    of_object[emitter.triangle] = static_cast<std::int32_t>(area_lights_.size());
    area_lights_.push_back({a, b - a, c - a, cross / double_area, emitter.radiance, 0.5f * double_area,
                            power / table.total_power});
    cumulative += power / table.total_power;
    area_cdf_.push_back(cumulative);
  }
  // The sum is 1 up to rounding; the last light takes what rounding left.
  if (!area_cdf_.empty()) area_cdf_.back() = 1.0f;
}

int PathTracer::area_light_of(std::uint32_t object, std::uint32_t triangle) const {
  if (object >= light_of_triangle_.size()) return -1;
  const std::vector<std::int32_t>& of_object = light_of_triangle_[object];
  return triangle < of_object.size() ? of_object[triangle] : -1;
}

float PathTracer::light_pdf(int light, float distance, float cos_light) const {
  const AreaLight& area_light = area_lights_[static_cast<std::size_t>(light)];
  if (!(cos_light > 0.0f)) return 0.0f;
  return area_light.probability / area_light.area * distance * distance / cos_light;
}

glm::vec3 PathTracer::next_event(const glm::vec3& position, const glm::vec3& normal, const glm::vec3& geometric_normal,
                                 SampleStream& random, PathCounts& counts) const {
  glm::vec3 sum(0.0f);
  const float offset = options_.ray_offset;
  const glm::vec3 origin = position + geometric_normal * offset;
  for (const scene::LightState& light : accel_.state().lights) {
    if (light.type == scene::LightType::directional) {
      const glm::vec3 direction = -light.direction;
      const float cosine = glm::dot(normal, direction);
      if (!(cosine > 0.0f)) continue;
      ++counts.rays;
      if (!accel_.occluded(origin, direction, 0.0f, std::numeric_limits<float>::infinity()))
        sum += light.intensity * cosine;
      continue;
    }
    const glm::vec3 to_light = light.position - position;
    const float distance_squared = glm::dot(to_light, to_light);
    if (!(distance_squared > 0.0f)) continue;
    const float cosine = glm::dot(normal, to_light) / std::sqrt(distance_squared);
    if (!(cosine > 0.0f)) continue;
    const float falloff = light.type == scene::LightType::spot ? light.spot_factor(-to_light) : 1.0f;
    if (!(falloff > 0.0f)) continue;
    const glm::vec3 ray = light.position - origin;
    const float length = glm::length(ray);
    ++counts.rays;
    if (!accel_.occluded(origin, ray / length, 0.0f, length)) sum += light.intensity * (falloff * cosine / distance_squared);
  }
  if (area_lights_.empty() || !options_.light_sampling) return sum;
  const float pick = random.next(), u1 = random.next(), u2 = random.next();
  const auto chosen = std::min<std::size_t>(
      static_cast<std::size_t>(std::upper_bound(area_cdf_.begin(), area_cdf_.end(), pick) - area_cdf_.begin()),
      area_lights_.size() - 1);
  const AreaLight& area_light = area_lights_[chosen];
  const float s = std::sqrt(u1);
  const glm::vec3 point = area_light.corner0 + (s * (1.0f - u2)) * area_light.edge1 + (s * u2) * area_light.edge2;
  const glm::vec3 to_light = point - position;
  const float distance = glm::length(to_light);
  if (!(distance > 0.0f)) return sum;
  const glm::vec3 direction = to_light / distance;
  const float cos_point = glm::dot(normal, direction);
  const float cos_light = -glm::dot(area_light.normal, direction);
  if (!(cos_point > 0.0f && cos_light > 0.0f)) return sum;
  const float pdf = light_pdf(static_cast<int>(chosen), distance, cos_light);
  const float weight = power_heuristic(pdf, cos_point / kPi);
  const glm::vec3 ray = point - origin;
  const float length = glm::length(ray);
  ++counts.rays;
  // Stop short of the emitter, which would otherwise shadow its own point.
  if (length > 2.0f * offset && accel_.occluded(origin, ray, 0.0f, 1.0f - offset / length)) return sum;
  return sum + area_light.radiance * (cos_point * weight / pdf);
}

glm::vec3 PathTracer::reflected(const PathStart& start, SampleStream& random, PathCounts& counts) const {
  glm::vec3 radiance(0.0f), throughput(1.0f);
  glm::vec3 position = start.position, normal = start.shading_normal, geometric = start.geometric_normal;
  glm::vec3 albedo = start.albedo;
  for (int bounce = 0;; ++bounce) {
    if (!(largest(albedo) > 0.0f)) break;
    radiance += throughput * albedo * (1.0f / kPi) * next_event(position, normal, geometric, random, counts);
    if (bounce >= options_.roulette_after) {
      const float survival = std::min(1.0f, largest(albedo));
      if (random.next() >= survival) break;
      throughput /= survival;
    }
    glm::vec3 tangent, bitangent;
    basis(normal, tangent, bitangent);
    const float u1 = random.next(), u2 = random.next();
    const float r = std::sqrt(u1), phi = 2.0f * kPi * u2;
    const float cos_theta = std::sqrt(std::max(0.0f, 1.0f - u1));
    const glm::vec3 direction =
        glm::normalize(tangent * (r * std::cos(phi)) + bitangent * (r * std::sin(phi)) + normal * cos_theta);
    // A shading normal may lean past the surface: a direction below it goes into the surface.
    if (!(glm::dot(direction, geometric) > 0.0f)) break;
    // Cosine sampling of a diffuse reflector: f · cos θ / pdf = (ρ/π) cos θ / (cos θ/π) = ρ.
    throughput *= albedo;
    RTCHit hit;
    float t = 0.0f;
    ++counts.rays;
    if (!accel_.intersect(position + geometric * options_.ray_offset, direction, 0.0f,
                          std::numeric_limits<float>::infinity(), &hit, &t))
      break;
    const accel::SurfaceHit surface = accel_.surface(hit, direction, t, 0.0f);
    if (largest(surface.emission) > 0.0f) {
      const int light = area_light_of(surface.object, surface.triangle);
      // The light sample at this vertex could have found the same point: weigh the two.
      const float weight =
          light < 0 || !options_.light_sampling ? 1.0f
                    : power_heuristic(cos_theta / kPi, light_pdf(light, t, -glm::dot(area_lights_[light].normal, direction)));
      radiance += throughput * surface.emission * weight;
    }
    // The last vertex's bounce ray only finds the emission that its light sample is weighed
    // against: the path ends here.
    if (bounce >= options_.max_bounces) break;
    position = surface.position;
    normal = surface.shading_normal;
    geometric = surface.geometric_normal;
    albedo = surface.albedo;
  }
  return radiance;
}

void PathEstimates::reset(std::size_t pixels) {
  sum.assign(pixels, glm::dvec3(0.0));
  luminance_squares.assign(pixels, 0.0);
  samples = 0;
}

glm::vec3 PathEstimates::mean(std::size_t pixel) const {
  return samples ? glm::vec3(sum[pixel] / static_cast<double>(samples)) : glm::vec3(0.0f);
}

double PathEstimates::variance_of_mean(std::size_t pixel) const {
  if (samples < 2) return std::numeric_limits<double>::infinity();
  const double n = static_cast<double>(samples);
  const glm::dvec3 mean = sum[pixel] / n;
  const double y = 0.2126 * mean.x + 0.7152 * mean.y + 0.0722 * mean.z;
  return std::max(0.0, (luminance_squares[pixel] - n * y * y) / (n - 1.0)) / n;
}

PathCounts add_paths(const PathTracer& tracer, const camera::GBuffer& gbuffer, std::uint64_t count,
                     PathEstimates& estimates) {
  if (estimates.sum.size() != gbuffer.pixel_count()) estimates.reset(gbuffer.pixel_count());
  const std::uint64_t first = estimates.samples, end = first + count;
  const int macroblocks_x = (gbuffer.width + 15) / 16, macroblocks_y = (gbuffer.height + 15) / 16;
  std::vector<PathCounts> per_macroblock(static_cast<std::size_t>(macroblocks_x) * macroblocks_y);
  oneapi::tbb::parallel_for(0, macroblocks_x * macroblocks_y, [&](int macroblock) {
    const int x0 = (macroblock % macroblocks_x) * 16, y0 = (macroblock / macroblocks_x) * 16;
    PathCounts& counts = per_macroblock[static_cast<std::size_t>(macroblock)];
    for (int y = y0; y < std::min(y0 + 16, gbuffer.height); ++y)
      for (int x = x0; x < std::min(x0 + 16, gbuffer.width); ++x) {
        const std::size_t pixel = static_cast<std::size_t>(y) * gbuffer.width + x;
        if (!gbuffer.hit(pixel)) continue;
        const PathStart start{gbuffer.position[pixel], gbuffer.shading_normal[pixel], gbuffer.geometric_normal[pixel],
                              gbuffer.albedo[pixel]};
        const glm::vec3 emission = gbuffer.emission[pixel];
        glm::dvec3 sum = estimates.sum[pixel];
        double squares = estimates.luminance_squares[pixel];
        for (std::uint64_t sample = first; sample < end; ++sample) {
          SampleStream random(pixel, sample, tracer.options().seed);
          const glm::vec3 value = emission + tracer.reflected(start, random, counts);
          // A non-finite path would poison every later frame of an accumulation: it counts as
          // black (and shows in the pixel's variance).
          const bool finite = std::isfinite(value.x) && std::isfinite(value.y) && std::isfinite(value.z);
          const glm::dvec3 kept = finite ? glm::dvec3(value) : glm::dvec3(0.0);
          const double y = 0.2126 * kept.x + 0.7152 * kept.y + 0.0722 * kept.z;
          sum += kept;
          squares += y * y;
        }
        estimates.sum[pixel] = sum;
        estimates.luminance_squares[pixel] = squares;
      }
  });
  estimates.samples = end;
  PathCounts total;
  for (const PathCounts& counts : per_macroblock) total.rays += counts.rays;
  return total;
}

}  // namespace r2m::shade
