#pragma once
// Image payloads of the image stage: linear radiance from the shaders, and the display frame
// that `tonemap` makes of it for the encoders and the perceptual model.
#include <memory>
#include <vector>

#include <glm/vec3.hpp>

#include "graph/payload.h"
#include "nodes/image/tone_curve.h"
#include "nodes/image/yuv_frame.h"

namespace r2m::image {

// Linear RGB radiance per pixel, rows top to bottom.
struct RadianceImage {
  int width = 0;
  int height = 0;
  std::vector<glm::vec3> pixels;

  RadianceImage() = default;
  RadianceImage(int w, int h) : width(w), height(h), pixels(static_cast<std::size_t>(w) * h, glm::vec3(0.0f)) {}
  glm::vec3& at(int x, int y) { return pixels[static_cast<std::size_t>(y) * width + x]; }
  const glm::vec3& at(int x, int y) const { return pixels[static_cast<std::size_t>(y) * width + x]; }
};

// Linear luminance (Rec. 709 weights) of a radiance value: the Y the perceptual model and
// the lightcut thresholds are expressed in.
inline float luminance(const glm::vec3& rgb) { return 0.2126f * rgb.x + 0.7152f * rgb.y + 0.0722f * rgb.z; }

// One displayed frame: what the encoders code (Y'CbCr 4:2:0), plus the linear luminance it
// came from and the tone curve between them, which the perceptual model needs to turn code
// value errors back into luminance errors.
struct DisplayFrame {
  int frame = 0;
  YuvFrame yuv;
  std::vector<float> luminance;  // linear, width * height, rows top to bottom
  ToneCurve tone_curve;
};

}  // namespace r2m::image

namespace r2m::image {
// The framework writes the other processes' bands into an image a node rendered by band,
// before anything downstream sees it: that is the one place an image is written after
// it was handed on, hence the const_cast.
inline std::vector<graph::RowSpan> radiance_rows(const RadianceImage& image) {
  return {{reinterpret_cast<std::byte*>(const_cast<glm::vec3*>(image.pixels.data())),
           sizeof(glm::vec3) * static_cast<std::size_t>(image.width), image.height}};
}
}  // namespace r2m::image

R2M_PAYLOAD_TYPE_ROWS(r2m::image::RadianceImage, "radiance", "linear RGB radiance per pixel", r2m::image::radiance_rows)
R2M_PAYLOAD_TYPE(r2m::image::DisplayFrame, "display_frame",
                 "tone-mapped frame: Y'CbCr 4:2:0 for encoders, with its linear luminance and tone curve")
