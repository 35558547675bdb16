#pragma once
// Exact screen-space motion from the renderer (ALGORITHMS.md §6, DESIGN.md "Outputs").
// For every pixel of frame t, the displacement in pixels (+x right, +y down the image)
// from the pixel centre to where its visible surface point is in the reference frame, and
// whether that point is visible (on screen and not occluded) there.
#include <algorithm>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <vector>

namespace r2m::camera {

struct MotionField {
  int width = 0;
  int height = 0;
  int frame = 0;            // the frame the vectors start in
  int reference_frame = 0;  // the frame they point into
  std::vector<float> dx;    // width * height, pixels, +x right
  std::vector<float> dy;    // width * height, pixels, +y down
  std::vector<std::uint8_t> valid;  // 1 visible in the reference frame, 0 occluded or off-screen

  MotionField() = default;
  MotionField(int w, int h)
      : width(w), height(h), dx(static_cast<std::size_t>(w) * h), dy(dx.size()), valid(dx.size()) {}
};

// The same motion at every `row_step`-th image row only (rows 0, row_step, 2 row_step, ...),
// all columns: what an encoder that summarises each macroblock from a few of its rows reads,
// for a fraction of the whole field's cost. Its values are the whole field's, bit for bit.
struct SampledMotionField {
  int width = 0;   // of the image
  int height = 0;  // of the image, not of the samples
  int row_step = 1;
  int frame = 0;
  int reference_frame = 0;
  std::vector<float> dx;  // rows() * width, sampled row after sampled row
  std::vector<float> dy;
  std::vector<std::uint8_t> valid;

  SampledMotionField() = default;
  SampledMotionField(int w, int h, int step) { resize(w, h, step); }
  void resize(int w, int h, int step) {
    if (step < 1) throw std::invalid_argument("a sampled motion field's row step must be at least 1");
    width = w;
    height = h;
    row_step = step;
    dx.resize(static_cast<std::size_t>(w) * rows());
    dy.resize(dx.size());
    valid.resize(dx.size());
  }
  int rows() const { return (height + row_step - 1) / row_step; }
  // Index of image row `y` (a multiple of row_step), column `x`.
  std::size_t at(int y, int x) const { return static_cast<std::size_t>(y / row_step) * width + x; }
};

// What the encoder receives on its `motion` port: it asks for the field toward exactly the
// reference pictures its GOP structure needs (t-1 for P, t-M and t+k for B, ...), and the
// renderer answers exactly, from its G-buffer and the cameras and transforms of both frames.
class MotionSource {
 public:
  virtual ~MotionSource() = default;
  virtual int frame() const = 0;
  // Distance along the view axis of the visible surface per pixel (infinity for background):
  // what another frame's occlusion test compares against.
  virtual const std::vector<float>& view_depth() const = 0;
  // Motion toward `reference_frame`. When `reference` (that frame's own source) is given,
  // points hidden there are flagged by comparing depths; otherwise only off-screen points are.
  virtual MotionField toward(int reference_frame, const MotionSource* reference = nullptr) const = 0;
  // The rows of toward()'s field that `row_step` samples, into `field` (whose storage is reused
  // when it has the size already). A source that can compute a pixel's motion on its own (the
  // renderer's) computes only those rows; this fallback, for sources that hold whole fields,
  // subsamples one.
  virtual void toward_rows(int reference_frame, int row_step, const MotionSource* reference,
                           SampledMotionField& field) const {
    const MotionField whole = toward(reference_frame, reference);
    field.resize(whole.width, whole.height, row_step);
    field.frame = whole.frame;
    field.reference_frame = whole.reference_frame;
    for (int y = 0; y < whole.height; y += row_step) {
      const std::size_t from = static_cast<std::size_t>(y) * whole.width, to = field.at(y, 0);
      std::copy_n(whole.dx.begin() + from, whole.width, field.dx.begin() + to);
      std::copy_n(whole.dy.begin() + from, whole.width, field.dy.begin() + to);
      std::copy_n(whole.valid.begin() + from, whole.width, field.valid.begin() + to);
    }
  }
};

}  // namespace r2m::camera
