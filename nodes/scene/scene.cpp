#include "nodes/scene/scene.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <fmt/format.h>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtx/quaternion.hpp>

namespace r2m::scene {

namespace {

std::string error_prefix(const std::string& file, int line, int column) {
  if (line > 0 && column > 0) return fmt::format("{}:{}:{}: ", file, line, column);
  if (line > 0) return fmt::format("{}:{}: ", file, line);
  return file.empty() ? std::string() : file + ": ";
}

float luminance(const glm::vec3& rgb) { return 0.2126f * rgb.r + 0.7152f * rgb.g + 0.0722f * rgb.b; }

// Maps a time onto the key range [first, last] as the wrap mode says.
double wrap_time(double time, double first, double last, TimeWrap wrap) {
  const double span = last - first;
  if (span <= 0.0) return first;
  switch (wrap) {
    case TimeWrap::clamp:
      return std::clamp(time, first, last);
    case TimeWrap::loop: {
      double phase = std::fmod(time - first, span);
      if (phase < 0.0) phase += span;
      return first + phase;
    }
    case TimeWrap::ping_pong: {
      double phase = std::fmod(time - first, 2.0 * span);
      if (phase < 0.0) phase += 2.0 * span;
      return first + (phase <= span ? phase : 2.0 * span - phase);
    }
  }
  return time;
}

// The segment [index, index + 1] of sorted key times holding `time`, and the fraction in it.
template <class Keys>
std::pair<std::size_t, float> find_segment(const Keys& keys, double time) {
  if (keys.size() < 2 || time <= keys.front().time) return {0, 0.0f};
  if (time >= keys.back().time) return {keys.size() - 2, 1.0f};
  auto after = std::upper_bound(keys.begin(), keys.end(), time,
                                [](double t, const auto& key) { return t < key.time; });
  const std::size_t index = static_cast<std::size_t>(after - keys.begin()) - 1;
  const double span = keys[index + 1].time - keys[index].time;
  const float fraction = span > 0.0 ? static_cast<float>((time - keys[index].time) / span) : 0.0f;
  return {index, fraction};
}

template <class Key>
double keys_first(const std::vector<Key>& keys, double current) {
  return keys.empty() ? current : std::min(current, keys.front().time);
}
template <class Key>
double keys_last(const std::vector<Key>& keys, double current) {
  return keys.empty() ? current : std::max(current, keys.back().time);
}

// glTF's cubic Hermite spline on one segment: values v0, v1, out-tangent of the first key b0,
// in-tangent of the second a1, segment length `span` seconds, fraction s.
template <class Value>
Value hermite(const Value& v0, const Value& b0, const Value& v1, const Value& a1, float span, float s) {
  const float s2 = s * s, s3 = s2 * s;
  return (2.0f * s3 - 3.0f * s2 + 1.0f) * v0 + span * (s3 - 2.0f * s2 + s) * b0 + (-2.0f * s3 + 3.0f * s2) * v1 +
         span * (s3 - s2) * a1;
}

glm::vec3 interpolate_vec3(const std::vector<TransformTrack::Key<glm::vec3>>& keys, KeyInterpolation mode,
                           double time) {
  if (keys.size() == 1) return keys[0].value;
  auto [index, fraction] = find_segment(keys, time);
  const auto& k0 = keys[index];
  const auto& k1 = keys[index + 1];
  switch (mode) {
    case KeyInterpolation::step:
      return fraction >= 1.0f ? k1.value : k0.value;
    case KeyInterpolation::cubic_spline:
      return hermite(k0.value, k0.out_tangent, k1.value, k1.in_tangent, static_cast<float>(k1.time - k0.time),
                     fraction);
    case KeyInterpolation::linear:
      break;
  }
  return glm::mix(k0.value, k1.value, fraction);
}

glm::quat interpolate_quat(const std::vector<TransformTrack::Key<glm::quat>>& keys, KeyInterpolation mode,
                           double time) {
  if (keys.size() == 1) return keys[0].value;
  auto [index, fraction] = find_segment(keys, time);
  const auto& k0 = keys[index];
  const auto& k1 = keys[index + 1];
  switch (mode) {
    case KeyInterpolation::step:
      return fraction >= 1.0f ? k1.value : k0.value;
    case KeyInterpolation::cubic_spline: {
      // The spline runs on the four components; glTF then normalises the result.
      const glm::vec4 v = hermite(glm::vec4(k0.value.x, k0.value.y, k0.value.z, k0.value.w),
                                  glm::vec4(k0.out_tangent.x, k0.out_tangent.y, k0.out_tangent.z, k0.out_tangent.w),
                                  glm::vec4(k1.value.x, k1.value.y, k1.value.z, k1.value.w),
                                  glm::vec4(k1.in_tangent.x, k1.in_tangent.y, k1.in_tangent.z, k1.in_tangent.w),
                                  static_cast<float>(k1.time - k0.time), fraction);
      const float length = glm::length(v);
      return length > 0.0f ? glm::quat(v.w / length, v.x / length, v.y / length, v.z / length) : k0.value;
    }
    case KeyInterpolation::linear:
      break;
  }
  return glm::normalize(glm::slerp(k0.value, k1.value, fraction));
}

// 64-bit FNV-1a over raw bytes: the versions only need equal content -> equal hash, and
// floats that compare equal bit for bit are what a clamped or static animation produces.
class ContentHash {
 public:
  void add_bytes(const void* data, std::size_t size) {
    const auto* bytes = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < size; ++i) {
      value_ ^= bytes[i];
      value_ *= 0x100000001b3ull;
    }
  }
  template <class T>
  void add(const T& value) {
    add_bytes(&value, sizeof(T));
  }
  std::uint64_t value() const { return value_; }

 private:
  std::uint64_t value_ = 0xcbf29ce484222325ull;
};

std::uint32_t hash_lattice(std::int32_t x, std::int32_t y, std::uint32_t seed) {
  std::uint32_t h = static_cast<std::uint32_t>(x) * 0x8da6b343u ^ static_cast<std::uint32_t>(y) * 0xd8163841u ^
                    seed * 0xcb1ab31fu;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return h;
}

float lattice_value(std::int32_t x, std::int32_t y, std::uint32_t seed) {
  return static_cast<float>(hash_lattice(x, y, seed) & 0xffffffu) / static_cast<float>(0xffffff);
}

float smooth(float t) { return t * t * (3.0f - 2.0f * t); }

float value_noise(glm::vec2 p, std::uint32_t seed) {
  const glm::vec2 cell = glm::floor(p);
  const glm::vec2 f = p - cell;
  const auto x = static_cast<std::int32_t>(cell.x);
  const auto y = static_cast<std::int32_t>(cell.y);
  const float a = lattice_value(x, y, seed), b = lattice_value(x + 1, y, seed);
  const float c = lattice_value(x, y + 1, seed), d = lattice_value(x + 1, y + 1, seed);
  const float sx = smooth(f.x), sy = smooth(f.y);
  return glm::mix(glm::mix(a, b, sx), glm::mix(c, d, sx), sy);
}

// Fraction of a box of width `width` centred at p (in checker cells) that lies in "odd"
// cells: the integral of the square wave, so the checker is antialiased for its footprint.
glm::vec2 checker_integral(glm::vec2 p, glm::vec2 width) {
  auto integral = [](glm::vec2 x) { return glm::floor(x * 0.5f) + 2.0f * glm::max(x * 0.5f - glm::floor(x * 0.5f) - 0.5f, 0.0f); };
  return (integral(p + 0.5f * width) - integral(p - 0.5f * width)) / width;
}

}  // namespace

SceneError::SceneError(std::string file, int line, int column, const std::string& message)
    : std::runtime_error(error_prefix(file, line, column) + message),
      file_(std::move(file)),
      line_(line),
      column_(column),
      message_(message) {}

std::string MaterialSource::where() const { return line > 0 ? fmt::format("{}:{}", file, line) : file; }

Bounds Bounds::transformed(const glm::mat4& m) const {
  Bounds result;
  if (empty()) return result;
  for (int corner = 0; corner < 8; ++corner) {
    const glm::vec3 p((corner & 1) ? max.x : min.x, (corner & 2) ? max.y : min.y, (corner & 4) ? max.z : min.z);
    result.extend(glm::vec3(m * glm::vec4(p, 1.0f)));
  }
  return result;
}

// ---------------------------------------------------------------------------------------------
// Texture

Texture::Texture(std::string name, int width, int height, std::vector<glm::vec3> linear_rgb)
    : name_(std::move(name)) {
  levels_.push_back(Level{width, height, std::move(linear_rgb)});
  // Box-filtered mip chain down to 1x1; odd sizes fold their last row/column into the previous
  // texel pair, which keeps the average exact enough for footprint filtering.
  while (levels_.back().width > 1 || levels_.back().height > 1) {
    const Level& fine = levels_.back();
    Level coarse;
    coarse.width = std::max(1, fine.width / 2);
    coarse.height = std::max(1, fine.height / 2);
    coarse.texels.resize(static_cast<std::size_t>(coarse.width) * coarse.height);
    for (int y = 0; y < coarse.height; ++y) {
      for (int x = 0; x < coarse.width; ++x) {
        glm::vec3 sum(0.0f);
        int count = 0;
        const int x_end = (x == coarse.width - 1) ? fine.width : std::min(fine.width, 2 * x + 2);
        const int y_end = (y == coarse.height - 1) ? fine.height : std::min(fine.height, 2 * y + 2);
        for (int fy = 2 * y; fy < y_end; ++fy) {
          for (int fx = 2 * x; fx < x_end; ++fx) {
            sum += fine.texels[static_cast<std::size_t>(fy) * fine.width + fx];
            ++count;
          }
        }
        coarse.texels[static_cast<std::size_t>(y) * coarse.width + x] = sum / static_cast<float>(count);
      }
    }
    levels_.push_back(std::move(coarse));
  }
}

Texture Texture::missing(std::string name) {
  const glm::vec3 magenta(1.0f, 0.0f, 1.0f), black(0.0f);
  Texture texture(std::move(name), 2, 2, {magenta, black, black, magenta});
  texture.missing_ = true;
  return texture;
}

glm::vec3 Texture::bilinear(const Level& level, glm::vec2 uv) const {
  // Row 0 is the top of the image and v grows upwards, hence 1 - v.
  const float x = uv.x * static_cast<float>(level.width) - 0.5f;
  const float y = (1.0f - uv.y) * static_cast<float>(level.height) - 0.5f;
  const float x_floor = std::floor(x), y_floor = std::floor(y);
  const float fx = x - x_floor, fy = y - y_floor;
  // uv is in [0, 1) (sample() wraps it), so a texel index is at most one step outside
  // [0, n): wrap with compares instead of divisions.
  auto wrap = [](int i, int n) { return i < 0 ? i + n : (i >= n ? i - n : i); };
  const int x0 = wrap(static_cast<int>(x_floor), level.width);
  const int x1 = wrap(static_cast<int>(x_floor) + 1, level.width);
  const int y0 = wrap(static_cast<int>(y_floor), level.height);
  const int y1 = wrap(static_cast<int>(y_floor) + 1, level.height);
  auto texel = [&](int tx, int ty) { return level.texels[static_cast<std::size_t>(ty) * level.width + tx]; };
  return glm::mix(glm::mix(texel(x0, y0), texel(x1, y0), fx), glm::mix(texel(x0, y1), texel(x1, y1), fx), fy);
}

glm::vec3 Texture::sample(glm::vec2 uv, float footprint) const {
  if (levels_.empty()) return glm::vec3(1.0f, 0.0f, 1.0f);
  if (!std::isfinite(uv.x) || !std::isfinite(uv.y)) uv = glm::vec2(0.0f);
  // Into [0, 1): keeps texel positions precise for far-tiled UVs, and bilinear() relies on it.
  uv -= glm::floor(uv);
  uv = glm::min(uv, glm::vec2(std::nextafter(1.0f, 0.0f)));
  const float texels_per_footprint = footprint * static_cast<float>(std::max(width(), height()));
  if (!(texels_per_footprint > 1.0f)) return bilinear(levels_[0], uv);
  const float lod = std::min(std::log2(texels_per_footprint), static_cast<float>(levels_.size() - 1));
  const int fine = static_cast<int>(std::floor(lod));
  const int coarse = std::min(fine + 1, static_cast<int>(levels_.size()) - 1);
  const float blend = lod - static_cast<float>(fine);
  return glm::mix(bilinear(levels_[fine], uv), bilinear(levels_[coarse], uv), blend);
}

glm::vec3 Texture::average() const { return levels_.empty() ? glm::vec3(0.0f) : levels_.back().texels[0]; }

// ---------------------------------------------------------------------------------------------
// Material

glm::vec3 Material::albedo_at(glm::vec2 uv, float footprint, const std::vector<Texture>& textures) const {
  switch (pattern) {
    case AlbedoPattern::constant:
      return albedo;
    case AlbedoPattern::image:
      if (texture < 0 || static_cast<std::size_t>(texture) >= textures.size()) return albedo;
      return albedo * textures[static_cast<std::size_t>(texture)].sample(uv, footprint);
    case AlbedoPattern::checker: {
      const glm::vec2 p = uv * pattern_scale;
      const glm::vec2 width = glm::max(glm::vec2(footprint) * pattern_scale, glm::vec2(1e-3f));
      float odd;
      if (width.x <= 1e-3f && width.y <= 1e-3f) {
        const glm::vec2 cell = glm::floor(p);
        odd = (static_cast<std::int64_t>(cell.x) + static_cast<std::int64_t>(cell.y)) & 1 ? 1.0f : 0.0f;
      } else {
        // A cell is odd when exactly one axis is odd: a XOR b = a + b - 2ab on the fractions.
        const glm::vec2 fraction = glm::clamp(checker_integral(p, width), 0.0f, 1.0f);
        odd = fraction.x + fraction.y - 2.0f * fraction.x * fraction.y;
      }
      return albedo * glm::mix(pattern_colors[0], pattern_colors[1], odd);
    }
    case AlbedoPattern::noise: {
      float sum = 0.0f, weight_sum = 0.0f, amplitude = 1.0f;
      glm::vec2 frequency = pattern_scale;
      for (int octave = 0; octave < std::max(1, noise_octaves); ++octave) {
        // Octaves finer than the footprint would alias: fade them towards their mean (0.5).
        const float cell_size = 1.0f / std::max(frequency.x, frequency.y);
        const float keep = octave == 0 ? 1.0f : glm::clamp(2.0f - footprint / cell_size, 0.0f, 1.0f);
        const float n = value_noise(uv * frequency, noise_seed + static_cast<std::uint32_t>(octave) * 1013u);
        sum += amplitude * glm::mix(0.5f, n, keep);
        weight_sum += amplitude;
        amplitude *= 0.5f;
        frequency *= 2.0f;
      }
      return albedo * glm::mix(pattern_colors[0], pattern_colors[1], sum / weight_sum);
    }
  }
  return albedo;
}

// ---------------------------------------------------------------------------------------------
// Geometry

Bounds TriangleMesh::bounds() const {
  if (pose_bounds) return *pose_bounds;
  Bounds b;
  for (const auto& p : positions) b.extend(p);
  return b;
}

float TriangleMesh::triangle_area(std::size_t triangle) const {
  const glm::uvec3 t = triangles[triangle];
  return 0.5f * glm::length(glm::cross(positions[t.y] - positions[t.x], positions[t.z] - positions[t.x]));
}

glm::vec3 TriangleMesh::geometric_normal(std::size_t triangle) const {
  const glm::uvec3 t = triangles[triangle];
  return glm::normalize(glm::cross(positions[t.y] - positions[t.x], positions[t.z] - positions[t.x]));
}

bool TransformTrack::animated() const {
  auto varies = [](const auto& keys) {
    for (std::size_t i = 1; i < keys.size(); ++i)
      if (keys[i].value != keys[0].value) return true;
    return false;
  };
  return varies(translation_keys) || varies(rotation_keys) || varies(scale_keys);
}

double TransformTrack::first_key_time() const {
  double t = std::numeric_limits<double>::infinity();
  t = keys_first(translation_keys, t);
  t = keys_first(rotation_keys, t);
  t = keys_first(scale_keys, t);
  return std::isfinite(t) ? t : 0.0;
}

double TransformTrack::last_key_time() const {
  double t = -std::numeric_limits<double>::infinity();
  t = keys_last(translation_keys, t);
  t = keys_last(rotation_keys, t);
  t = keys_last(scale_keys, t);
  return std::isfinite(t) ? t : 0.0;
}

glm::mat4 TransformTrack::at(double time) const {
  const double local = range ? wrap_time(time, range->first, range->last, wrap)
                             : wrap_time(time, first_key_time(), last_key_time(), wrap);
  const glm::vec3 t =
      translation_keys.empty() ? translation : interpolate_vec3(translation_keys, translation_interpolation, local);
  const glm::quat r = rotation_keys.empty() ? rotation : interpolate_quat(rotation_keys, rotation_interpolation, local);
  const glm::vec3 s = scale_keys.empty() ? scale : interpolate_vec3(scale_keys, scale_interpolation, local);
  return glm::translate(glm::mat4(1.0f), t) * glm::mat4_cast(r) * glm::scale(glm::mat4(1.0f), s);
}

bool Motion::animated() const {
  return std::any_of(tracks.begin(), tracks.end(), [](const TransformTrack& track) { return track.animated(); });
}

glm::mat4 Motion::at(double time) const {
  glm::mat4 m(1.0f);
  for (const auto& track : tracks) m = m * track.at(time);
  return m;
}

// ---------------------------------------------------------------------------------------------
// Deformation

bool WeightTrack::animated() const {
  const std::size_t per_key = interpolation == KeyInterpolation::cubic_spline ? 3 * count : count;
  const std::size_t value_offset = interpolation == KeyInterpolation::cubic_spline ? count : 0;
  for (std::size_t k = 1; k < times.size(); ++k)
    for (std::size_t i = 0; i < count; ++i)
      if (values[k * per_key + value_offset + i] != values[value_offset + i]) return true;
  return false;
}

void WeightTrack::at(double time, std::vector<float>& weights) const {
  weights.assign(count, 0.0f);
  if (times.empty() || count == 0) return;
  const bool cubic = interpolation == KeyInterpolation::cubic_spline;
  const std::size_t per_key = cubic ? 3 * count : count;
  const std::size_t value_offset = cubic ? count : 0;
  auto value = [&](std::size_t key, std::size_t i) { return values[key * per_key + value_offset + i]; };
  if (times.size() == 1) {
    for (std::size_t i = 0; i < count; ++i) weights[i] = value(0, i);
    return;
  }
  const double local = range ? wrap_time(time, range->first, range->last, wrap)
                             : wrap_time(time, times.front(), times.back(), wrap);
  struct Time {
    double time;
  };
  std::vector<Time> keys(times.size());
  for (std::size_t k = 0; k < times.size(); ++k) keys[k].time = times[k];
  auto [index, fraction] = find_segment(keys, local);
  for (std::size_t i = 0; i < count; ++i) {
    const float v0 = value(index, i), v1 = value(index + 1, i);
    switch (interpolation) {
      case KeyInterpolation::step:
        weights[i] = fraction >= 1.0f ? v1 : v0;
        break;
      case KeyInterpolation::cubic_spline: {
        const float b0 = values[index * per_key + 2 * count + i], a1 = values[(index + 1) * per_key + i];
        weights[i] = hermite(v0, b0, v1, a1, static_cast<float>(times[index + 1] - times[index]), fraction);
        break;
      }
      case KeyInterpolation::linear:
        weights[i] = v0 + (v1 - v0) * fraction;
        break;
    }
  }
}

bool Deformation::animated() const {
  if (morph && morph->weights && morph->weights->animated()) return true;
  if (skin)
    for (const Motion& joint : skin->joints)
      if (joint.animated()) return true;
  return false;
}

std::uint64_t Deformation::evaluate(const TriangleMesh& rest, double time, DeformedVertices& pose) const {
  ContentHash hash;
  pose.positions = rest.positions;
  pose.normals = rest.normals;
  if (morph) {
    std::vector<float> weights = morph->default_weights;
    if (morph->weights) morph->weights->at(time, weights);
    for (float w : weights) hash.add(w);
    for (std::size_t target = 0; target < morph->position_deltas.size() && target < weights.size(); ++target) {
      const float w = weights[target];
      if (w == 0.0f) continue;
      const auto& deltas = morph->position_deltas[target];
      for (std::size_t v = 0; v < deltas.size() && v < pose.positions.size(); ++v) pose.positions[v] += w * deltas[v];
      if (target < morph->normal_deltas.size()) {
        const auto& normal_deltas = morph->normal_deltas[target];
        for (std::size_t v = 0; v < normal_deltas.size() && v < pose.normals.size(); ++v)
          pose.normals[v] += w * normal_deltas[v];
      }
    }
  }
  if (skin) {
    std::vector<glm::mat4> joints(skin->joints.size());
    for (std::size_t j = 0; j < joints.size(); ++j) {
      joints[j] = skin->joints[j].at(time) * skin->inverse_bind[j];
      hash.add(joints[j]);
    }
    for (std::size_t v = 0; v < pose.positions.size() && v < skin->vertex_joints.size(); ++v) {
      const glm::uvec4 index = skin->vertex_joints[v];
      const glm::vec4 weight = skin->vertex_weights[v];
      glm::mat4 m(0.0f);
      for (int k = 0; k < 4; ++k)
        if (weight[k] != 0.0f) m += weight[k] * joints[index[k]];
      pose.positions[v] = glm::vec3(m * glm::vec4(pose.positions[v], 1.0f));
      // Normals take the cofactor matrix (the inverse transpose up to its determinant).
      const glm::vec3 c0(m[0]), c1(m[1]), c2(m[2]);
      const glm::mat3 cofactor(glm::cross(c1, c2), glm::cross(c2, c0), glm::cross(c0, c1));
      pose.normals[v] = cofactor * pose.normals[v];
    }
  }
  for (glm::vec3& n : pose.normals) {
    const float length = glm::length(n);
    n = length > 0.0f && std::isfinite(length) ? n / length : glm::vec3(0.0f, 1.0f, 0.0f);
  }
  return hash.value();
}

Bounds Deformation::pose_bounds(const TriangleMesh& rest, double first, double last) const {
  Bounds bounds = rest.bounds();
  // 240 poses per second: a limb swinging at a few radians per second moves a fraction of a
  // percent of its length between two of them, which the padding below covers.
  const double span = std::max(0.0, last - first);
  const int samples = static_cast<int>(std::clamp(std::ceil(span * 240.0), 1.0, 4000.0));
  DeformedVertices pose;
  for (int i = 0; i <= samples; ++i) {
    evaluate(rest, first + span * static_cast<double>(i) / samples, pose);
    for (const glm::vec3& p : pose.positions) bounds.extend(p);
  }
  const glm::vec3 pad(0.02f * bounds.diagonal());
  bounds.min -= pad;
  bounds.max += pad;
  return bounds;
}

// ---------------------------------------------------------------------------------------------
// Lights

float LightState::spot_factor(const glm::vec3& direction_from_light) const {
  if (type != LightType::spot) return 1.0f;
  const float cos_angle = glm::dot(glm::normalize(direction_from_light), direction);
  if (cos_angle >= cos_inner) return 1.0f;
  if (cos_angle <= cos_outer) return 0.0f;
  return smooth((cos_angle - cos_outer) / (cos_inner - cos_outer));
}

std::size_t EmitterTable::sample(float u) const {
  if (power_cdf.empty()) return 0;
  const float target = u * power_cdf.back();
  auto it = std::upper_bound(power_cdf.begin(), power_cdf.end(), target);
  return std::min(static_cast<std::size_t>(it - power_cdf.begin()), power_cdf.size() - 1);
}

// ---------------------------------------------------------------------------------------------
// Camera

CameraState CameraState::look_at(const glm::vec3& position, const glm::vec3& target, const glm::vec3& up,
                                 float fov_y_radians) {
  CameraState camera;
  camera.position = position;
  camera.forward = glm::normalize(target - position);
  glm::vec3 right = glm::cross(camera.forward, up);
  if (glm::length(right) < 1e-6f) right = glm::cross(camera.forward, glm::vec3(0.0f, 0.0f, 1.0f));
  if (glm::length(right) < 1e-6f) right = glm::cross(camera.forward, glm::vec3(1.0f, 0.0f, 0.0f));
  camera.right = glm::normalize(right);
  camera.up = glm::cross(camera.right, camera.forward);
  camera.fov_y = fov_y_radians;
  return camera;
}

float CameraState::pixel_spread(int height) const {
  return 2.0f * std::tan(0.5f * fov_y) / static_cast<float>(height);
}

bool CameraPath::animated() const {
  for (std::size_t i = 1; i < keys.size(); ++i) {
    const CameraKey& a = keys[0];
    const CameraKey& b = keys[i];
    if (a.position != b.position || a.target != b.target || a.up != b.up || a.fov_degrees != b.fov_degrees)
      return true;
  }
  return false;
}

CameraState CameraPath::at(double time) const {
  if (keys.empty()) return {};
  if (keys.size() == 1) {
    const CameraKey& k = keys[0];
    return CameraState::look_at(k.position, k.target, k.up, glm::radians(k.fov_degrees));
  }
  const double local = wrap_time(time, keys.front().time, keys.back().time, wrap);
  auto [index, fraction] = find_segment(keys, local);
  const CameraKey& k1 = keys[index];
  const CameraKey& k2 = keys[index + 1];
  if (interpolation == Interpolation::linear) {
    return CameraState::look_at(glm::mix(k1.position, k2.position, fraction), glm::mix(k1.target, k2.target, fraction),
                                glm::mix(k1.up, k2.up, fraction),
                                glm::radians(glm::mix(k1.fov_degrees, k2.fov_degrees, fraction)));
  }
  // Uniform Catmull-Rom through the keys; the end keys are repeated as their own neighbours.
  const CameraKey& k0 = keys[index == 0 ? 0 : index - 1];
  const CameraKey& k3 = keys[std::min(index + 2, keys.size() - 1)];
  const float t = fraction, t2 = t * t, t3 = t2 * t;
  auto spline = [&](auto p0, auto p1, auto p2, auto p3) {
    return 0.5f * ((2.0f * p1) + (-p0 + p2) * t + (2.0f * p0 - 5.0f * p1 + 4.0f * p2 - p3) * t2 +
                   (-p0 + 3.0f * p1 - 3.0f * p2 + p3) * t3);
  };
  return CameraState::look_at(spline(k0.position, k1.position, k2.position, k3.position),
                              spline(k0.target, k1.target, k2.target, k3.target), spline(k0.up, k1.up, k2.up, k3.up),
                              glm::radians(spline(k0.fov_degrees, k1.fov_degrees, k2.fov_degrees, k3.fov_degrees)));
}

// ---------------------------------------------------------------------------------------------
// Scene

namespace {
bool moves(const Object& object) {
  return object.dynamic && (object.motion.animated() || (object.deformation && object.deformation->animated()));
}
}  // namespace

bool Scene::geometry_changes_over_time() const { return std::any_of(objects.begin(), objects.end(), moves); }

bool Scene::lights_change_over_time() const {
  const bool light_moves =
      std::any_of(lights.begin(), lights.end(), [](const Light& light) { return light.motion.animated(); });
  const bool emitter_moves = std::any_of(objects.begin(), objects.end(), [](const Object& object) {
    return object.emissive && moves(object);
  });
  return light_moves || emitter_moves;
}

bool Scene::camera_changes_over_time() const { return camera.animated(); }

SceneState Scene::state_at(double time) const {
  SceneState state;
  state.time = time;
  state.object_transforms.reserve(objects.size());
  ContentHash geometry, light_hash, camera_hash;
  for (std::size_t o = 0; o < objects.size(); ++o) {
    const Object& object = objects[o];
    const glm::mat4 transform = object.dynamic ? object.motion.at(time) : glm::mat4(1.0f);
    state.object_transforms.push_back(transform);
    geometry.add(transform);
    if (object.emissive) light_hash.add(transform);
    if (object.deformation) {
      if (state.deformed.empty()) state.deformed.resize(objects.size());
      auto pose = std::make_shared<DeformedVertices>();
      const std::uint64_t pose_hash = object.deformation->evaluate(object.mesh, time, *pose);
      geometry.add(pose_hash);
      if (object.emissive) light_hash.add(pose_hash);
      state.deformed[o] = std::move(pose);
    }
  }
  state.lights.reserve(lights.size());
  for (const Light& light : lights) {
    LightState ls;
    ls.type = light.type;
    const glm::mat4 m = light.motion.tracks.empty() ? glm::mat4(1.0f) : light.motion.at(time);
    ls.position = glm::vec3(m * glm::vec4(light.position, 1.0f));
    ls.direction = glm::normalize(glm::mat3(m) * light.direction);
    ls.intensity = light.intensity;
    ls.cos_inner = std::cos(light.inner_cone);
    ls.cos_outer = std::cos(light.outer_cone);
    light_hash.add(ls);
    state.lights.push_back(ls);
  }
  state.camera = camera.at(time);
  camera_hash.add(state.camera);
  state.geometry_version = geometry.value();
  state.lights_version = light_hash.value();
  state.camera_version = camera_hash.value();
  ContentHash all;
  all.add(state.geometry_version);
  all.add(state.lights_version);
  all.add(state.camera_version);
  state.version = all.value();
  return state;
}

EmitterTable Scene::emitters(const SceneState& state) const {
  EmitterTable table;
  table.triangles.reserve(emissive_triangles.size());
  table.power.reserve(emissive_triangles.size());
  table.power_cdf.reserve(emissive_triangles.size());
  float cumulative = 0.0f;
  for (EmissiveTriangle emitter : emissive_triangles) {
    const Object& object = objects[emitter.object];
    if (object.dynamic) {
      const glm::mat4& m = state.object_transforms[emitter.object];
      const glm::uvec3 t = object.mesh.triangles[emitter.triangle];
      const std::vector<glm::vec3>& positions = state.positions(object, emitter.object);
      const glm::vec3 p0(m * glm::vec4(positions[t.x], 1.0f));
      const glm::vec3 p1(m * glm::vec4(positions[t.y], 1.0f));
      const glm::vec3 p2(m * glm::vec4(positions[t.z], 1.0f));
      emitter.area = 0.5f * glm::length(glm::cross(p1 - p0, p2 - p0));
    }
    const glm::vec3 power = glm::pi<float>() * emitter.radiance * emitter.area;
    cumulative += luminance(power);
    table.triangles.push_back(emitter);
    table.power.push_back(power);
    table.power_cdf.push_back(cumulative);
    table.total_area += emitter.area;
  }
  table.total_power = cumulative;
  return table;
}

std::size_t Scene::triangle_count() const {
  std::size_t count = 0;
  for (const Object& object : objects) count += object.mesh.triangle_count();
  return count;
}

Bounds Scene::bounds(const SceneState& state) const {
  Bounds b;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    Bounds local;
    if (const DeformedVertices* pose = state.pose(static_cast<std::uint32_t>(i)))
      for (const glm::vec3& p : pose->positions) local.extend(p);
    else
      local = objects[i].mesh.bounds();
    b.extend(objects[i].dynamic ? local.transformed(state.object_transforms[i]) : local);
  }
  return b;
}

void Scene::index_emitters() {
  emissive_triangles.clear();
  for (std::size_t o = 0; o < objects.size(); ++o) {
    Object& object = objects[o];
    object.emissive = false;
    for (std::size_t t = 0; t < object.mesh.triangles.size(); ++t) {
      const Material& material = materials[object.mesh.triangle_materials[t]];
      if (!material.emits()) continue;
      object.emissive = true;
      emissive_triangles.push_back(EmissiveTriangle{static_cast<std::uint32_t>(o), static_cast<std::uint32_t>(t),
                                                    object.mesh.triangle_area(t), material.emission});
    }
  }
}

}  // namespace r2m::scene
