#pragma once
// 8x8 transforms. The forward DCT is the orthonormal DCT-II in single precision (accurate
// to far better than the quantiser needs). The inverse DCT reproduces, bit for bit, the
// integer arithmetic of libavcodec's reference "simple" IDCT (22725-based constants, row
// shift 11, column shift 20, the DC-only row shortcut), which meets IEEE 1180, so that our
// reconstruction equals FFmpeg's decoding of our streams exactly.
#include <cstdint>

namespace r2m::codec {

// samples: 8x8 row-major with `stride`; out: 64 coefficients in natural order (v * 8 + u).
void forward_dct(const std::uint8_t* samples, int stride, float* out);
void forward_dct(const std::int16_t* samples, float* out);  // residuals, contiguous 8x8
// The two horizontally adjacent blocks at `samples` (16x8), each exactly as forward_dct
// transforms it, at once: the whole-frame transform the perceptual model is published.
void forward_dct_pair(const std::uint8_t* samples, int stride, float* left, float* right);

// In place: coefficients in, spatial values out (unclipped).
void inverse_dct(std::int16_t* block);
// Writes clip(idct) to dest (intra blocks) / clip(dest + idct) (predicted blocks); both
// destroy `block`.
void inverse_dct_put(std::int16_t* block, std::uint8_t* dest, int stride);
void inverse_dct_add(std::int16_t* block, std::uint8_t* dest, int stride);

// The scalar integer IDCT (in place, as inverse_dct), which the vectorised one is tested against.
void reference_integer_inverse_dct(std::int16_t* block);

}  // namespace r2m::codec
