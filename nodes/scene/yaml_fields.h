#pragma once
// Reading the scene YAML's fields: every value is checked where it is read, and every error
// carries the file, line and column of the offending node (yaml-cpp's marks).
#include <initializer_list>
#include <string>

#include <yaml-cpp/yaml.h>

#include "nodes/scene/loader_internal.h"

namespace r2m::scene::loading {

Place place_of(const Context& ctx, const YAML::Node& node);
[[noreturn]] void fail_at(const Context& ctx, const YAML::Node& node, const std::string& message);
// An error at `node` that does not stop the reading (Context::errors).
void defer_error_at(Context& ctx, const YAML::Node& node, const std::string& message);

// `node` must be a mapping whose keys are all in `allowed`; `what` names it in the message.
void check_keys(const Context& ctx, const YAML::Node& node, std::initializer_list<const char*> allowed, const char* what);

double read_number(const Context& ctx, const YAML::Node& node, const char* what);
float read_float(const Context& ctx, const YAML::Node& node, const char* what);
// A vec3 from [x, y, z], or from a scalar s as (s, s, s) where `scalar_ok`.
glm::vec3 read_vec3(const Context& ctx, const YAML::Node& node, const char* what, bool scalar_ok = false);
glm::vec2 read_vec2(const Context& ctx, const YAML::Node& node, const char* what);
std::string read_string(const Context& ctx, const YAML::Node& node, const char* what);
bool read_bool(const Context& ctx, const YAML::Node& node, const char* what);

TimeWrap read_wrap(const Context& ctx, const YAML::Node& node);
glm::quat read_rotation(const Context& ctx, const YAML::Node& node);
TransformTrack read_transform(const Context& ctx, const YAML::Node& node);
TransformTrack read_animation(const Context& ctx, const YAML::Node& node);

}  // namespace r2m::scene::loading
