#include "nodes/scene/yaml_fields.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>
#include <glm/gtc/quaternion.hpp>

namespace r2m::scene::loading {

Place place_of(const Context& ctx, const YAML::Node& node) {
  const YAML::Mark mark = node.Mark();
  return {ctx.file.string(), mark.line >= 0 ? mark.line + 1 : 0, mark.column >= 0 ? mark.column + 1 : 0};
}

void fail_at(const Context& ctx, const YAML::Node& node, const std::string& message) {
  const Place place = place_of(ctx, node);
  throw SceneError(place.file, place.line, place.column, message);
}

void defer_error_at(Context& ctx, const YAML::Node& node, const std::string& message) {
  defer_error(ctx, place_of(ctx, node), message);
}

void check_keys(const Context& ctx, const YAML::Node& node, std::initializer_list<const char*> allowed,
                const char* what) {
  if (!node.IsMap()) fail_at(ctx, node, fmt::format("{} must be a mapping", what));
  for (const auto& entry : node) {
    const std::string key = entry.first.as<std::string>();
    if (std::none_of(allowed.begin(), allowed.end(), [&](const char* a) { return key == a; })) {
      std::string list;
      for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      fail_at(ctx, entry.first, fmt::format("unknown key '{}' in {} (allowed: {})", key, what, list));
    }
  }
}

double read_number(const Context& ctx, const YAML::Node& node, const char* what) {
  try {
    const double value = node.as<double>();
    if (!std::isfinite(value)) fail_at(ctx, node, fmt::format("{} must be finite", what));
    return value;
  } catch (const YAML::Exception&) {
    fail_at(ctx, node, fmt::format("{} must be a number", what));
  }
}

float read_float(const Context& ctx, const YAML::Node& node, const char* what) {
  return static_cast<float>(read_number(ctx, node, what));
}

glm::vec3 read_vec3(const Context& ctx, const YAML::Node& node, const char* what, bool scalar_ok) {
  if (scalar_ok && node.IsScalar()) return glm::vec3(read_float(ctx, node, what));
  if (!node.IsSequence() || node.size() != 3) fail_at(ctx, node, fmt::format("{} must be [x, y, z]", what));
  return {read_float(ctx, node[0], what), read_float(ctx, node[1], what), read_float(ctx, node[2], what)};
}

glm::vec2 read_vec2(const Context& ctx, const YAML::Node& node, const char* what) {
  if (node.IsScalar()) return glm::vec2(read_float(ctx, node, what));
  if (!node.IsSequence() || node.size() != 2) fail_at(ctx, node, fmt::format("{} must be [u, v] or a number", what));
  return {read_float(ctx, node[0], what), read_float(ctx, node[1], what)};
}

std::string read_string(const Context& ctx, const YAML::Node& node, const char* what) {
  if (!node.IsScalar()) fail_at(ctx, node, fmt::format("{} must be a string", what));
  return node.as<std::string>();
}

bool read_bool(const Context& ctx, const YAML::Node& node, const char* what) {
  try {
    return node.as<bool>();
  } catch (const YAML::Exception&) {
    fail_at(ctx, node, fmt::format("{} must be true or false", what));
  }
}

TimeWrap read_wrap(const Context& ctx, const YAML::Node& node) {
  const std::string value = read_string(ctx, node, "wrap");
  if (value == "clamp") return TimeWrap::clamp;
  if (value == "loop") return TimeWrap::loop;
  if (value == "ping_pong") return TimeWrap::ping_pong;
  fail_at(ctx, node, fmt::format("unknown wrap '{}' (clamp, loop, ping_pong)", value));
}

glm::quat read_rotation(const Context& ctx, const YAML::Node& node) {
  check_keys(ctx, node, {"axis", "degrees", "euler_degrees", "quaternion"}, "rotate");
  if (node["quaternion"]) {
    const YAML::Node q = node["quaternion"];
    if (!q.IsSequence() || q.size() != 4) fail_at(ctx, q, "quaternion must be [w, x, y, z]");
    const glm::quat value(read_float(ctx, q[0], "quaternion"), read_float(ctx, q[1], "quaternion"),
                          read_float(ctx, q[2], "quaternion"), read_float(ctx, q[3], "quaternion"));
    if (glm::length(value) < 1e-6f) fail_at(ctx, q, "quaternion must not be zero");
    return glm::normalize(value);
  }
  if (node["euler_degrees"]) {
    // glm's Euler constructor: rotation about x, then y, then z (extrinsic).
    return glm::quat(glm::radians(read_vec3(ctx, node["euler_degrees"], "euler_degrees")));
  }
  if (node["axis"] && node["degrees"]) {
    const glm::vec3 axis = read_vec3(ctx, node["axis"], "axis");
    if (glm::length(axis) < 1e-6f) fail_at(ctx, node["axis"], "rotation axis must not be zero");
    return glm::angleAxis(glm::radians(read_float(ctx, node["degrees"], "degrees")), glm::normalize(axis));
  }
  fail_at(ctx, node, "rotate needs {axis, degrees}, euler_degrees or quaternion");
}

TransformTrack read_transform(const Context& ctx, const YAML::Node& node) {
  check_keys(ctx, node, {"translate", "rotate", "scale"}, "transform");
  TransformTrack track;
  if (node["translate"]) track.translation = read_vec3(ctx, node["translate"], "translate");
  if (node["rotate"]) track.rotation = read_rotation(ctx, node["rotate"]);
  if (node["scale"]) track.scale = read_vec3(ctx, node["scale"], "scale", true);
  return track;
}

TransformTrack read_animation(const Context& ctx, const YAML::Node& node) {
  check_keys(ctx, node, {"wrap", "keys"}, "animation");
  TransformTrack track;
  if (node["wrap"]) track.wrap = read_wrap(ctx, node["wrap"]);
  const YAML::Node keys = node["keys"];
  if (!keys || !keys.IsSequence() || keys.size() == 0) fail_at(ctx, node, "animation needs a non-empty 'keys' list");
  double previous = -std::numeric_limits<double>::infinity();
  for (const YAML::Node& key : keys) {
    check_keys(ctx, key, {"time", "translate", "rotate", "scale"}, "animation key");
    if (!key["time"]) fail_at(ctx, key, "animation key needs 'time'");
    const double time = read_number(ctx, key["time"], "time");
    if (time < previous) fail_at(ctx, key["time"], "animation keys must be sorted by time");
    previous = time;
    if (key["translate"]) track.translation_keys.push_back({time, read_vec3(ctx, key["translate"], "translate")});
    if (key["rotate"]) track.rotation_keys.push_back({time, read_rotation(ctx, key["rotate"])});
    if (key["scale"]) track.scale_keys.push_back({time, read_vec3(ctx, key["scale"], "scale", true)});
  }
  return track;
}

}  // namespace r2m::scene::loading
