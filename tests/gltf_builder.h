#pragma once
// A small glTF 2.0 writer for the tests and the walker generator: one embedded buffer, accessors
// appended to it, and the JSON edited directly (nlohmann::json), so a test states the file it
// means in a few lines and nothing third-party is committed.
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <type_traits>
#include <vector>

#include <nlohmann/json.hpp>

namespace r2m::testing {

class GltfBuilder {
 public:
  static constexpr int kFloat = 5126;
  static constexpr int kUnsignedByte = 5121;
  static constexpr int kUnsignedShort = 5123;
  static constexpr int kUnsignedInt = 5125;
  static constexpr int kByte = 5120;
  static constexpr int kShort = 5122;

  GltfBuilder() {
    json["asset"] = {{"version", "2.0"}, {"generator", "render2mpeg tests"}};
    json["scene"] = 0;
    json["scenes"] = nlohmann::json::array({nlohmann::json::object({{"nodes", nlohmann::json::array()}})});
  }

  // Appends raw values (4-byte aligned) as a buffer view; returns the view's index.
  template <class T>
  int view(const std::vector<T>& values) {
    static_assert(std::is_arithmetic_v<T>);
    while (bytes_.size() % 4) bytes_.push_back(0);
    const std::size_t offset = bytes_.size();
    bytes_.resize(offset + values.size() * sizeof(T));
    if (!values.empty()) std::memcpy(bytes_.data() + offset, values.data(), values.size() * sizeof(T));
    json["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", offset}, {"byteLength", values.size() * sizeof(T)}});
    return static_cast<int>(json["bufferViews"].size()) - 1;
  }

  // An accessor over new data: `type` is "SCALAR", "VEC2", "VEC3", "VEC4" or "MAT4".
  template <class T>
  int accessor(const std::vector<T>& values, const std::string& type, bool normalized = false) {
    const int components = components_of(type);
    nlohmann::json a = {{"bufferView", view(values)},
                        {"componentType", component_type<T>()},
                        {"count", values.size() / static_cast<std::size_t>(components)},
                        {"type", type}};
    if (normalized) a["normalized"] = true;
    // POSITION and animation inputs must carry min and max.
    std::vector<double> lo(static_cast<std::size_t>(components), 1e300), hi(static_cast<std::size_t>(components), -1e300);
    for (std::size_t i = 0; i < values.size(); ++i) {
      const std::size_t c = i % static_cast<std::size_t>(components);
      lo[c] = std::min(lo[c], static_cast<double>(values[i]));
      hi[c] = std::max(hi[c], static_cast<double>(values[i]));
    }
    if (!values.empty()) {
      a["min"] = lo;
      a["max"] = hi;
    }
    json["accessors"].push_back(a);
    return static_cast<int>(json["accessors"].size()) - 1;
  }

  // A sparse accessor of `count` elements, zero (or `base`'s values) except at `indices`.
  int sparse_accessor(std::size_t count, const std::string& type, const std::vector<std::uint16_t>& indices,
                      const std::vector<float>& values, int base_view = -1) {
    nlohmann::json a = {{"componentType", kFloat}, {"count", count}, {"type", type}};
    if (base_view >= 0) a["bufferView"] = base_view;
    a["sparse"] = {{"count", indices.size()},
                   {"indices", {{"bufferView", view(indices)}, {"componentType", kUnsignedShort}}},
                   {"values", {{"bufferView", view(values)}}}};
    json["accessors"].push_back(a);
    return static_cast<int>(json["accessors"].size()) - 1;
  }

  int add(const char* array, nlohmann::json item) {
    json[array].push_back(std::move(item));
    return static_cast<int>(json[array].size()) - 1;
  }
  int node(nlohmann::json item, bool root = true) {
    const int index = add("nodes", std::move(item));
    if (root) json["scenes"][0]["nodes"].push_back(index);
    return index;
  }

  std::string text() const {
    nlohmann::json out = json;
    out["buffers"] = nlohmann::json::array(
        {{{"byteLength", bytes_.size()}, {"uri", "data:application/octet-stream;base64," + base64(bytes_)}}});
    return out.dump(1);
  }
  std::filesystem::path write(const std::filesystem::path& path) const {
    std::ofstream(path, std::ios::binary) << text();
    return path;
  }

  nlohmann::json json;

  static std::string base64(const std::vector<unsigned char>& data) {
    static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    for (std::size_t i = 0; i < data.size(); i += 3) {
      const std::uint32_t n = (static_cast<std::uint32_t>(data[i]) << 16) |
                              (i + 1 < data.size() ? static_cast<std::uint32_t>(data[i + 1]) << 8 : 0u) |
                              (i + 2 < data.size() ? static_cast<std::uint32_t>(data[i + 2]) : 0u);
      out += table[(n >> 18) & 63];
      out += table[(n >> 12) & 63];
      out += i + 1 < data.size() ? table[(n >> 6) & 63] : '=';
      out += i + 2 < data.size() ? table[n & 63] : '=';
    }
    return out;
  }

 private:
  static int components_of(const std::string& type) {
    if (type == "SCALAR") return 1;
    if (type == "VEC2") return 2;
    if (type == "VEC3") return 3;
    if (type == "VEC4") return 4;
    if (type == "MAT4") return 16;
    return 1;
  }
  template <class T>
  static int component_type() {
    if constexpr (std::is_same_v<T, float>) return kFloat;
    if constexpr (std::is_same_v<T, std::uint8_t>) return kUnsignedByte;
    if constexpr (std::is_same_v<T, std::uint16_t>) return kUnsignedShort;
    if constexpr (std::is_same_v<T, std::uint32_t>) return kUnsignedInt;
    if constexpr (std::is_same_v<T, std::int8_t>) return kByte;
    if constexpr (std::is_same_v<T, std::int16_t>) return kShort;
    return kFloat;
  }

  std::vector<unsigned char> bytes_;
};

}  // namespace r2m::testing
