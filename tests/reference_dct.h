#pragma once
// The orthonormal 8x8 DCT-II straight from its definition, in double precision (no tables, no
// separable passes, no vector code): what the tests and studies hold the encoder's transform
// and the perceptual model to. B(k, n) = c(k) cos((2n + 1) k pi / 16), c(0) = sqrt(1/8), else 1/2.
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <vector>

#include "nodes/masking/luma_dct.h"

namespace r2m::testing {

inline double dct_basis(int k, int n) {
  return (k == 0 ? std::sqrt(0.125) : 0.5) * std::cos((2 * n + 1) * k * std::numbers::pi / 16.0);
}

// 64 samples row-major in, 64 coefficients in natural order (v * 8 + u) out.
inline void reference_forward_dct(const double* in, double* out) {
  for (int v = 0; v < 8; ++v)
    for (int u = 0; u < 8; ++u) {
      double sum = 0;
      for (int y = 0; y < 8; ++y)
        for (int x = 0; x < 8; ++x) sum += dct_basis(v, y) * dct_basis(u, x) * in[y * 8 + x];
      out[v * 8 + u] = sum;
    }
}

inline void reference_inverse_dct(const double* in, double* out) {
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x) {
      double sum = 0;
      for (int v = 0; v < 8; ++v)
        for (int u = 0; u < 8; ++u) sum += dct_basis(v, y) * dct_basis(u, x) * in[v * 8 + u];
      out[y * 8 + x] = sum;
    }
}

// A frame's luma DCT as mpeg_encode publishes it, from the definition: c of every block, and
// c~ = round(c / step) * step at the intra step (8 for DC, matrix * qscale / 16 for AC).
// `samples` is width x height, row-major.
template <typename Sample>
masking::LumaDct reference_luma_dct(const std::vector<Sample>& samples, int width, int height, int qscale,
                                  const std::array<std::uint8_t, 64>& intra_matrix) {
  masking::LumaDct dct;
  dct.width = width;
  dct.height = height;
  dct.quantiser_scale = qscale;
  dct.intra_matrix = intra_matrix;
  dct.original.resize(static_cast<std::size_t>(width) * height);
  dct.dequantized.resize(dct.original.size());
  double block[64], coefficients[64];
  for (int by = 0; by < height / 8; ++by)
    for (int bx = 0; bx < width / 8; ++bx) {
      for (int y = 0; y < 8; ++y)
        for (int x = 0; x < 8; ++x)
          block[y * 8 + x] = samples[static_cast<std::size_t>(by * 8 + y) * width + bx * 8 + x];
      reference_forward_dct(block, coefficients);
      const std::size_t first = (static_cast<std::size_t>(by) * (width / 8) + bx) * 64;
      for (int i = 0; i < 64; ++i) {
        const double step = i == 0 ? 8.0 : dct.intra_matrix[i] * qscale / 16.0;
        dct.original[first + i] = static_cast<float>(coefficients[i]);
        dct.dequantized[first + i] = static_cast<float>(std::round(coefficients[i] / step) * step);
      }
    }
  return dct;
}

}  // namespace r2m::testing
