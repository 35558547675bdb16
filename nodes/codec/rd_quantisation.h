#pragma once
// Rate-distortion quantisation of non-intra blocks: J = D + lambda R with D the squared error
// in the orthonormal DCT domain (the pixel-domain SSD, by Parseval, up to the IDCT's rounding)
// and R the VLC bits.
#include <cstdint>

#include <immintrin.h>

#include "nodes/codec/quantiser.h"

namespace r2m::codec::encoder {

// Lagrange multiplier in squared code values per bit: a fraction of the flat non-intra step
// (quantiser_scale) squared, smallest for I-pictures, whose errors every other picture of
// the GOP inherits through prediction, largest for B-pictures, which nothing predicts from.
// The fractions were tuned on codec_rendered_bench's three rendered sequences (BD-rate).
inline float rd_lambda(char picture_type, int quantiser_scale) {
  const float fraction = picture_type == 'I' ? 0.15f : picture_type == 'P' ? 0.21f : 0.6f;
  return fraction * static_cast<float>(quantiser_scale) * static_cast<float>(quantiser_scale);
}

// Sum of squares of a contiguous 8x8 residual.
inline int residual_energy(const std::int16_t* residual) {
#if defined(__AVX2__)
  __m256i sum = _mm256_setzero_si256();
  for (int i = 0; i < 64; i += 16) {
    const __m256i r = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(residual + i));
    sum = _mm256_add_epi32(sum, _mm256_madd_epi16(r, r));
  }
  __m128i folded = _mm_add_epi32(_mm256_castsi256_si128(sum), _mm256_extracti128_si256(sum, 1));
  folded = _mm_add_epi32(folded, _mm_shuffle_epi32(folded, 0b01001110));
  folded = _mm_add_epi32(folded, _mm_shuffle_epi32(folded, 0b10110001));
  return _mm_cvtsi128_si32(folded);
#else
  int sum = 0;
  for (int i = 0; i < 64; ++i) sum += residual[i] * residual[i];
  return sum;
#endif
}

struct BlockCost {
  float distortion_saved = 0;  // D(all zero) - D(levels), over the coded positions
  int bits = 0;                // coefficient codes and end_of_block
};

// Lowers a non-intra block's levels (from the highest frequency down) wherever that lowers
// J: a magnitude one step smaller, or a +-1 dropped and its run merged into the next
// coefficient's. Returns the block's remaining cost.
BlockCost trim_levels(const float* coefficients, std::int16_t* levels, const QuantiserMatrix& matrix,
                      int quantiser_scale, float lambda, bool mpeg1);

}  // namespace r2m::codec::encoder
