#pragma once
// Test artefacts for looking at: linear RGB written as an 8-bit sRGB PNG (clamped), through
// Debian's libstb. Production images go through the framework's output files instead.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <vector>

#include <glm/glm.hpp>
#include <stb_image_write.h>

namespace r2m::testing {

// Rows top to bottom. Returns false if the file could not be written.
inline bool write_linear_png(const std::filesystem::path& path, int width, int height,
                             const std::vector<glm::vec3>& linear_rgb) {
  if (linear_rgb.size() != static_cast<std::size_t>(width) * static_cast<std::size_t>(height)) return false;
  std::vector<std::uint8_t> bytes(linear_rgb.size() * 3);
  auto encode = [](float c) {
    c = std::clamp(std::isfinite(c) ? c : 0.0f, 0.0f, 1.0f);
    const float s = c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
    return static_cast<std::uint8_t>(std::lround(s * 255.0f));
  };
  for (std::size_t i = 0; i < linear_rgb.size(); ++i) {
    bytes[3 * i] = encode(linear_rgb[i].r);
    bytes[3 * i + 1] = encode(linear_rgb[i].g);
    bytes[3 * i + 2] = encode(linear_rgb[i].b);
  }
  return stbi_write_png(path.c_str(), width, height, 3, bytes.data(), width * 3) != 0;
}

}  // namespace r2m::testing
