#pragma once
// Reading glTF accessors: the typed, strided, possibly sparse arrays behind every vertex
// attribute, index list, animation key and inverse bind matrix, as doubles.
#include <cstddef>
#include <initializer_list>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <tiny_gltf.h>

namespace r2m::scene::loading {

// A problem that stops reading the current primitive, node or channel; the caller records it
// and goes on, so one error lists all of the file's problems.
struct GltfProblem {
  std::string message;
};

struct AccessorValues {
  std::size_t count = 0;
  int components = 0;
  std::vector<double> data;  // count * components
  double at(std::size_t element, int component) const {
    return data[element * static_cast<std::size_t>(components) + static_cast<std::size_t>(component)];
  }
};

// An accessor's values, sparse substitutions applied. `allowed` lists the element sizes the
// caller can use (3 for VEC3, ...); `what` names it in the GltfProblem thrown when it cannot
// be read.
AccessorValues read_accessor(const tinygltf::Model& model, int index, std::initializer_list<int> allowed,
                             const std::string& what);
// A scalar accessor of animation key times: finite and not decreasing.
std::vector<double> read_times(const tinygltf::Model& model, int index, const std::string& what);

// Element `element` of a VEC4 rotation accessor (glTF's x, y, z, w) / of a VEC3 accessor.
glm::quat quat_at(const AccessorValues& v, std::size_t element);
glm::vec3 vec3_at(const AccessorValues& v, std::size_t element);

}  // namespace r2m::scene::loading
