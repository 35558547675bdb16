#include "nodes/scene/gltf_accessors.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include <fmt/format.h>

namespace r2m::scene::loading {
namespace {

template <class T>
T read_component(const unsigned char* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));
  return value;
}

// One component as glTF defines it: normalised integers map to [0, 1] or [-1, 1].
double component_value(const unsigned char* p, int component_type, bool normalized) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return read_component<float>(p);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return read_component<std::uint8_t>(p) / (normalized ? 255.0 : 1.0);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return read_component<std::uint16_t>(p) / (normalized ? 65535.0 : 1.0);
    case TINYGLTF_COMPONENT_TYPE_BYTE:
      return normalized ? std::max(read_component<std::int8_t>(p) / 127.0, -1.0) : read_component<std::int8_t>(p);
    case TINYGLTF_COMPONENT_TYPE_SHORT:
      return normalized ? std::max(read_component<std::int16_t>(p) / 32767.0, -1.0) : read_component<std::int16_t>(p);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: return read_component<std::uint32_t>(p);
    default: throw GltfProblem{fmt::format("unsupported component type {}", component_type)};
  }
}

// Reads `count` elements of `components` components, starting `offset` bytes into a buffer
// view, `stride` bytes apart (0: tightly packed).
void read_elements(const tinygltf::Model& model, int view_index, std::size_t offset, std::size_t stride,
                   int component_type, bool normalized, std::size_t count, int components, double* out,
                   const std::string& what) {
  if (view_index < 0 || static_cast<std::size_t>(view_index) >= model.bufferViews.size())
    throw GltfProblem{fmt::format("{}: buffer view {} out of range", what, view_index)};
  const tinygltf::BufferView& view = model.bufferViews[static_cast<std::size_t>(view_index)];
  if (view.buffer < 0 || static_cast<std::size_t>(view.buffer) >= model.buffers.size())
    throw GltfProblem{fmt::format("{}: buffer {} out of range", what, view.buffer)};
  const tinygltf::Buffer& buffer = model.buffers[static_cast<std::size_t>(view.buffer)];
  const int size = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(component_type));
  if (size <= 0) throw GltfProblem{fmt::format("{}: unsupported component type {}", what, component_type)};
  const std::size_t element = static_cast<std::size_t>(size) * static_cast<std::size_t>(components);
  if (stride == 0) stride = element;
  const std::size_t begin = view.byteOffset + offset;
  if (count > 0 && (begin + (count - 1) * stride + element > buffer.data.size() ||
                    offset + (count - 1) * stride + element > view.byteLength))
    throw GltfProblem{fmt::format("{} reads past the end of its buffer view", what)};
  for (std::size_t i = 0; i < count; ++i) {
    const unsigned char* p = buffer.data.data() + begin + i * stride;
    for (int c = 0; c < components; ++c)
      out[i * static_cast<std::size_t>(components) + static_cast<std::size_t>(c)] =
          component_value(p + static_cast<std::size_t>(c) * static_cast<std::size_t>(size), component_type, normalized);
  }
}

}  // namespace

AccessorValues read_accessor(const tinygltf::Model& model, int index, std::initializer_list<int> allowed,
                     const std::string& what) {
  if (index < 0 || static_cast<std::size_t>(index) >= model.accessors.size())
    throw GltfProblem{fmt::format("{}: accessor {} out of range", what, index)};
  const tinygltf::Accessor& accessor = model.accessors[static_cast<std::size_t>(index)];
  const std::string name = fmt::format("{} (accessor {})", what, index);
  AccessorValues values;
  values.count = accessor.count;
  values.components = tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(accessor.type));
  if (std::find(allowed.begin(), allowed.end(), values.components) == allowed.end())
    throw GltfProblem{fmt::format("{} has {} components per element, expected {}", name, values.components,
                              [&] {
                                std::string sizes;
                                for (int a : allowed) sizes += (sizes.empty() ? "" : " or ") + std::to_string(a);
                                return sizes;
                              }())};
  values.data.assign(values.count * static_cast<std::size_t>(values.components), 0.0);
  if (accessor.bufferView >= 0) {
    const tinygltf::BufferView& view = model.bufferViews.at(static_cast<std::size_t>(accessor.bufferView));
    read_elements(model, accessor.bufferView, accessor.byteOffset, view.byteStride, accessor.componentType,
                  accessor.normalized, values.count, values.components, values.data.data(), name);
  }
  if (accessor.sparse.isSparse) {
    // Sparse storage: `count` indices, then as many replacement values, tightly packed.
    const std::size_t count = static_cast<std::size_t>(std::max(accessor.sparse.count, 0));
    std::vector<double> indices(count);
    std::vector<double> replacements(count * static_cast<std::size_t>(values.components));
    read_elements(model, accessor.sparse.indices.bufferView, static_cast<std::size_t>(accessor.sparse.indices.byteOffset),
                  0, accessor.sparse.indices.componentType, false, count, 1, indices.data(), name + " sparse indices");
    read_elements(model, accessor.sparse.values.bufferView, static_cast<std::size_t>(accessor.sparse.values.byteOffset),
                  0, accessor.componentType, accessor.normalized, count, values.components, replacements.data(),
                  name + " sparse values");
    for (std::size_t i = 0; i < count; ++i) {
      const double target = indices[i];
      if (!(target >= 0.0 && target < static_cast<double>(values.count)))
        throw GltfProblem{fmt::format("{}: sparse index {} out of range ({} elements)", name, target, values.count)};
      std::copy_n(replacements.begin() + static_cast<std::ptrdiff_t>(i * static_cast<std::size_t>(values.components)),
                  values.components,
                  values.data.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(target) *
                                                                     static_cast<std::size_t>(values.components)));
    }
  }
  return values;
}

std::vector<double> read_times(const tinygltf::Model& model, int index, const std::string& what) {
  const AccessorValues values = read_accessor(model, index, {1}, what);
  for (std::size_t k = 0; k < values.count; ++k) {
    if (!std::isfinite(values.data[k])) throw GltfProblem{fmt::format("{}: key time {} is not finite", what, k)};
    if (k > 0 && values.data[k] < values.data[k - 1])
      throw GltfProblem{fmt::format("{}: key times decrease at key {}", what, k)};
  }
  return values.data;
}

glm::quat quat_at(const AccessorValues& v, std::size_t element) {
  // glTF stores x, y, z, w.
  return glm::quat(static_cast<float>(v.at(element, 3)), static_cast<float>(v.at(element, 0)),
                   static_cast<float>(v.at(element, 1)), static_cast<float>(v.at(element, 2)));
}

glm::vec3 vec3_at(const AccessorValues& v, std::size_t element) {
  return glm::vec3(static_cast<float>(v.at(element, 0)), static_cast<float>(v.at(element, 1)),
                   static_cast<float>(v.at(element, 2)));
}
}  // namespace r2m::scene::loading
