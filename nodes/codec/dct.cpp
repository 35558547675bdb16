#include "nodes/codec/dct.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>

#include <immintrin.h>

namespace r2m::codec {
namespace {

struct CosineBasis {
  // basis[k][n] = c(k) cos((2n+1) k pi / 16), c(0) = sqrt(1/8), c(k) = sqrt(2/8).
  alignas(32) float single[8][8];
  alignas(32) float transposed[8][8];  // transposed[n][k] = single[k][n]
  CosineBasis() {
    const double pi = std::acos(-1.0);
    for (int k = 0; k < 8; ++k) {
      const double scale = k == 0 ? std::sqrt(0.125) : 0.5;
      for (int n = 0; n < 8; ++n) {
        single[k][n] = static_cast<float>(scale * std::cos((2 * n + 1) * k * pi / 16.0));
        transposed[n][k] = single[k][n];
      }
    }
  }
};
const CosineBasis kBasis;

// out = B * in * B^T. Both passes accumulate whole rows of 8 floats (one AVX register) with a
// broadcast weight: 128 fused multiply-adds and no horizontal sums.
inline void separable_forward(const float (&in)[8][8], float* out) {
#if defined(__AVX2__) && defined(__FMA__)
  __m256 rows[8];
  for (int y = 0; y < 8; ++y) {
    __m256 sum = _mm256_mul_ps(_mm256_set1_ps(in[y][0]), _mm256_load_ps(kBasis.transposed[0]));
    for (int x = 1; x < 8; ++x) sum = _mm256_fmadd_ps(_mm256_set1_ps(in[y][x]), _mm256_load_ps(kBasis.transposed[x]), sum);
    rows[y] = sum;
  }
  for (int v = 0; v < 8; ++v) {
    __m256 sum = _mm256_mul_ps(_mm256_set1_ps(kBasis.single[v][0]), rows[0]);
    for (int y = 1; y < 8; ++y) sum = _mm256_fmadd_ps(_mm256_set1_ps(kBasis.single[v][y]), rows[y], sum);
    _mm256_storeu_ps(out + v * 8, sum);
  }
#else
  float rows[8][8];
  for (int y = 0; y < 8; ++y) {
    float sum[8] = {};
    for (int x = 0; x < 8; ++x)
      for (int u = 0; u < 8; ++u) sum[u] += in[y][x] * kBasis.transposed[x][u];
    std::memcpy(rows[y], sum, sizeof sum);
  }
  for (int v = 0; v < 8; ++v) {
    float sum[8] = {};
    for (int y = 0; y < 8; ++y)
      for (int u = 0; u < 8; ++u) sum[u] += kBasis.single[v][y] * rows[y][u];
    std::memcpy(out + v * 8, sum, sizeof sum);
  }
#endif
}

// libavcodec simple IDCT constants: round(cos(k pi / 16) * sqrt(2) * 2^14), W4 one less.
constexpr int W1 = 22725, W2 = 21407, W3 = 19266, W4 = 16383, W5 = 12873, W6 = 8867, W7 = 4520;
constexpr int kRowShift = 11;
constexpr int kColumnShift = 20;

inline void idct_row(std::int16_t* row) {
  bool only_dc = true;
  for (int i = 1; i < 8; ++i) only_dc &= row[i] == 0;
  if (only_dc) {
    // The decoder's shortcut (row[0] * 8, truncated to 16 bits) differs from the full
    // formula for large DC values, so it has to be reproduced, not just optimised away.
    const auto value = static_cast<std::int16_t>(static_cast<std::uint16_t>(row[0] * 8));
    for (int i = 0; i < 8; ++i) row[i] = value;
    return;
  }
  int a0 = W4 * row[0] + (1 << (kRowShift - 1));
  int a1 = a0, a2 = a0, a3 = a0;
  a0 += W2 * row[2];
  a1 += W6 * row[2];
  a2 -= W6 * row[2];
  a3 -= W2 * row[2];
  int b0 = W1 * row[1] + W3 * row[3];
  int b1 = W3 * row[1] - W7 * row[3];
  int b2 = W5 * row[1] - W1 * row[3];
  int b3 = W7 * row[1] - W5 * row[3];
  a0 += W4 * row[4] + W6 * row[6];
  a1 += -W4 * row[4] - W2 * row[6];
  a2 += -W4 * row[4] + W2 * row[6];
  a3 += W4 * row[4] - W6 * row[6];
  b0 += W5 * row[5] + W7 * row[7];
  b1 += -W1 * row[5] - W5 * row[7];
  b2 += W7 * row[5] + W3 * row[7];
  b3 += W3 * row[5] - W1 * row[7];
  row[0] = static_cast<std::int16_t>((a0 + b0) >> kRowShift);
  row[7] = static_cast<std::int16_t>((a0 - b0) >> kRowShift);
  row[1] = static_cast<std::int16_t>((a1 + b1) >> kRowShift);
  row[6] = static_cast<std::int16_t>((a1 - b1) >> kRowShift);
  row[2] = static_cast<std::int16_t>((a2 + b2) >> kRowShift);
  row[5] = static_cast<std::int16_t>((a2 - b2) >> kRowShift);
  row[3] = static_cast<std::int16_t>((a3 + b3) >> kRowShift);
  row[4] = static_cast<std::int16_t>((a3 - b3) >> kRowShift);
}

// All eight columns at once, as int32 lanes (one AVX2 register per row of the block). The
// decoder skips zero terms, which adds nothing, so the unconditional form is identical.
// The sums are taken modulo 2^32 (unsigned, then C++20's modular conversion back): a block of
// saturated coefficients (all 64 at +-2048) leaves the row pass with values near the int16
// limits, whose eight-term column sums exceed int32. The SIMD pass wraps there (paddd), and
// signed overflow in the scalar one was undefined behaviour (UBSan found it in the
// saturation test), so both now wrap alike, by definition.
inline void idct_columns(const std::int16_t* block, int (&out)[8][8]) {
  using wrapping = std::uint32_t;
  auto term = [](int weight, int coefficient) { return static_cast<wrapping>(weight * coefficient); };
  wrapping a0[8], a1[8], a2[8], a3[8], b0[8], b1[8], b2[8], b3[8];
  for (int i = 0; i < 8; ++i) {
    const int c0 = block[i], c1 = block[8 + i], c2 = block[16 + i], c3 = block[24 + i];
    const int c4 = block[32 + i], c5 = block[40 + i], c6 = block[48 + i], c7 = block[56 + i];
    const wrapping base = term(W4, c0 + ((1 << (kColumnShift - 1)) / W4));
    a0[i] = base + term(W2, c2) + term(W4, c4) + term(W6, c6);
    a1[i] = base + term(W6, c2) - term(W4, c4) - term(W2, c6);
    a2[i] = base - term(W6, c2) - term(W4, c4) + term(W2, c6);
    a3[i] = base - term(W2, c2) + term(W4, c4) - term(W6, c6);
    b0[i] = term(W1, c1) + term(W3, c3) + term(W5, c5) + term(W7, c7);
    b1[i] = term(W3, c1) - term(W7, c3) - term(W1, c5) - term(W5, c7);
    b2[i] = term(W5, c1) - term(W1, c3) + term(W7, c5) + term(W3, c7);
    b3[i] = term(W7, c1) - term(W5, c3) + term(W3, c5) - term(W1, c7);
  }
  auto shifted = [](wrapping sum) { return static_cast<int>(sum) >> kColumnShift; };
  for (int i = 0; i < 8; ++i) {
    out[0][i] = shifted(a0[i] + b0[i]);
    out[1][i] = shifted(a1[i] + b1[i]);
    out[2][i] = shifted(a2[i] + b2[i]);
    out[3][i] = shifted(a3[i] + b3[i]);
    out[4][i] = shifted(a3[i] - b3[i]);
    out[5][i] = shifted(a2[i] - b2[i]);
    out[6][i] = shifted(a1[i] - b1[i]);
    out[7][i] = shifted(a0[i] - b0[i]);
  }
}

inline void idct_two_passes(std::int16_t* block, int (&out)[8][8]) {
  for (int row = 0; row < 8; ++row) idct_row(block + row * 8);
  idct_columns(block, out);
}

inline std::uint8_t clip_pixel(int value) { return static_cast<std::uint8_t>(std::clamp(value, 0, 255)); }

#if defined(__AVX2__)
// The same integer IDCT with pmaddwd: every term pair (W * x + W' * y) is one exact 32-bit
// multiply-add of interleaved int16 inputs, eight lanes at a time. The row pass runs on the
// transposed block (lanes = rows), so the decoder's per-row DC shortcut becomes a per-lane
// blend; its int16 results are transposed back for the column pass (lanes = columns).
inline void transpose_8x8(__m128i* r) {
  const __m128i a0 = _mm_unpacklo_epi16(r[0], r[1]), a1 = _mm_unpackhi_epi16(r[0], r[1]);
  const __m128i a2 = _mm_unpacklo_epi16(r[2], r[3]), a3 = _mm_unpackhi_epi16(r[2], r[3]);
  const __m128i a4 = _mm_unpacklo_epi16(r[4], r[5]), a5 = _mm_unpackhi_epi16(r[4], r[5]);
  const __m128i a6 = _mm_unpacklo_epi16(r[6], r[7]), a7 = _mm_unpackhi_epi16(r[6], r[7]);
  const __m128i b0 = _mm_unpacklo_epi32(a0, a2), b1 = _mm_unpackhi_epi32(a0, a2);
  const __m128i b2 = _mm_unpacklo_epi32(a1, a3), b3 = _mm_unpackhi_epi32(a1, a3);
  const __m128i b4 = _mm_unpacklo_epi32(a4, a6), b5 = _mm_unpackhi_epi32(a4, a6);
  const __m128i b6 = _mm_unpacklo_epi32(a5, a7), b7 = _mm_unpackhi_epi32(a5, a7);
  r[0] = _mm_unpacklo_epi64(b0, b4);
  r[1] = _mm_unpackhi_epi64(b0, b4);
  r[2] = _mm_unpacklo_epi64(b1, b5);
  r[3] = _mm_unpackhi_epi64(b1, b5);
  r[4] = _mm_unpacklo_epi64(b2, b6);
  r[5] = _mm_unpackhi_epi64(b2, b6);
  r[6] = _mm_unpacklo_epi64(b3, b7);
  r[7] = _mm_unpackhi_epi64(b3, b7);
}

inline __m256i weight_pair(int first, int second) {
  return _mm256_set1_epi32(static_cast<int>(static_cast<std::uint16_t>(first) |
                                            (static_cast<std::uint32_t>(static_cast<std::uint16_t>(second)) << 16)));
}

// Lanes 0..7 of x and y interleaved, so that pmaddwd yields eight int32 lanes in order.
inline __m256i interleave(__m128i x, __m128i y) {
  return _mm256_set_m128i(_mm_unpackhi_epi16(x, y), _mm_unpacklo_epi16(x, y));
}

// One 1-D pass over eight lanes: c[k] holds input k of every lane, out[k] output k (>> Shift).
template <int Shift>
inline void idct_pass(const __m128i* c, __m256i bias, __m256i* out) {
  const __m256i p04 = interleave(c[0], c[4]), p26 = interleave(c[2], c[6]);
  const __m256i p13 = interleave(c[1], c[3]), p57 = interleave(c[5], c[7]);
  const __m256i e0 = _mm256_add_epi32(_mm256_madd_epi16(p04, weight_pair(W4, W4)), bias);
  const __m256i e1 = _mm256_add_epi32(_mm256_madd_epi16(p04, weight_pair(W4, -W4)), bias);
  const __m256i f0 = _mm256_madd_epi16(p26, weight_pair(W2, W6));
  const __m256i f1 = _mm256_madd_epi16(p26, weight_pair(W6, -W2));
  const __m256i a0 = _mm256_add_epi32(e0, f0), a3 = _mm256_sub_epi32(e0, f0);
  const __m256i a1 = _mm256_add_epi32(e1, f1), a2 = _mm256_sub_epi32(e1, f1);
  const __m256i b0 = _mm256_add_epi32(_mm256_madd_epi16(p13, weight_pair(W1, W3)), _mm256_madd_epi16(p57, weight_pair(W5, W7)));
  const __m256i b1 = _mm256_add_epi32(_mm256_madd_epi16(p13, weight_pair(W3, -W7)), _mm256_madd_epi16(p57, weight_pair(-W1, -W5)));
  const __m256i b2 = _mm256_add_epi32(_mm256_madd_epi16(p13, weight_pair(W5, -W1)), _mm256_madd_epi16(p57, weight_pair(W7, W3)));
  const __m256i b3 = _mm256_add_epi32(_mm256_madd_epi16(p13, weight_pair(W7, -W5)), _mm256_madd_epi16(p57, weight_pair(W3, -W1)));
  out[0] = _mm256_srai_epi32(_mm256_add_epi32(a0, b0), Shift);
  out[7] = _mm256_srai_epi32(_mm256_sub_epi32(a0, b0), Shift);
  out[1] = _mm256_srai_epi32(_mm256_add_epi32(a1, b1), Shift);
  out[6] = _mm256_srai_epi32(_mm256_sub_epi32(a1, b1), Shift);
  out[2] = _mm256_srai_epi32(_mm256_add_epi32(a2, b2), Shift);
  out[5] = _mm256_srai_epi32(_mm256_sub_epi32(a2, b2), Shift);
  out[3] = _mm256_srai_epi32(_mm256_add_epi32(a3, b3), Shift);
  out[4] = _mm256_srai_epi32(_mm256_sub_epi32(a3, b3), Shift);
}

// int32 lanes to int16 by truncation (the decoder stores row results in int16).
inline __m128i truncate_to_int16(__m256i value) {
  const __m256i wrapped = _mm256_srai_epi32(_mm256_slli_epi32(value, 16), 16);
  return _mm_packs_epi32(_mm256_castsi256_si128(wrapped), _mm256_extracti128_si256(wrapped, 1));
}

// rows[y] = output row y of the 2-D IDCT as int32 lanes (x = 0..7).
inline void idct_vector(const std::int16_t* block, __m256i* rows) {
  __m128i lanes[8];
  for (int i = 0; i < 8; ++i) lanes[i] = _mm_loadu_si128(reinterpret_cast<const __m128i*>(block + i * 8));
  transpose_8x8(lanes);  // lanes[k]: coefficient k of every row
  __m128i ac = lanes[1];
  for (int k = 2; k < 8; ++k) ac = _mm_or_si128(ac, lanes[k]);
  const __m128i dc_only = _mm_cmpeq_epi16(ac, _mm_setzero_si128());
  const __m128i dc_value = _mm_slli_epi16(lanes[0], 3);  // row[0] * 8 truncated to 16 bits
  __m256i row_pass[8];
  idct_pass<kRowShift>(lanes, _mm256_set1_epi32(1 << (kRowShift - 1)), row_pass);
  __m128i intermediate[8];
  for (int k = 0; k < 8; ++k) intermediate[k] = _mm_blendv_epi8(truncate_to_int16(row_pass[k]), dc_value, dc_only);
  transpose_8x8(intermediate);  // intermediate[y]: row y, lanes = columns
  idct_pass<kColumnShift>(intermediate, _mm256_set1_epi32(W4 * ((1 << (kColumnShift - 1)) / W4)), rows);
}

inline __m128i pack_row(__m256i row) {
  return _mm_packs_epi32(_mm256_castsi256_si128(row), _mm256_extracti128_si256(row, 1));
}
#endif

}  // namespace

void forward_dct(const std::uint8_t* samples, int stride, float* out) {
  alignas(32) float in[8][8];
#if defined(__AVX2__)
  for (int y = 0; y < 8; ++y) {
    const __m128i row = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(samples + y * stride));
    _mm256_store_ps(in[y], _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(row)));
  }
#else
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x) in[y][x] = samples[y * stride + x];
#endif
  separable_forward(in, out);
}

void forward_dct(const std::int16_t* samples, float* out) {
  alignas(32) float in[8][8];
#if defined(__AVX2__)
  for (int y = 0; y < 8; ++y) {
    const __m128i row = _mm_loadu_si128(reinterpret_cast<const __m128i*>(samples + y * 8));
    _mm256_store_ps(in[y], _mm256_cvtepi32_ps(_mm256_cvtepi16_epi32(row)));
  }
#else
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x) in[y][x] = samples[y * 8 + x];
#endif
  separable_forward(in, out);
}

#if defined(__AVX512F__) && defined(__FMA__)
// GCC 12's AVX-512 intrinsics start from _mm512_undefined_*(), which -Wuninitialized reports
// wherever they are inlined; the values are fully overwritten.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
namespace {

// Transposes the 8x8 float block in each 256-bit half of r[0..7] (two blocks side by side).
inline void transpose_block_pairs(__m512* r) {
  __m512 t[8], u[8];
  for (int i = 0; i < 4; ++i) {
    t[2 * i] = _mm512_unpacklo_ps(r[2 * i], r[2 * i + 1]);
    t[2 * i + 1] = _mm512_unpackhi_ps(r[2 * i], r[2 * i + 1]);
  }
  for (int i = 0; i < 2; ++i) {
    u[4 * i + 0] = _mm512_shuffle_ps(t[4 * i], t[4 * i + 2], 0x44);
    u[4 * i + 1] = _mm512_shuffle_ps(t[4 * i], t[4 * i + 2], 0xEE);
    u[4 * i + 2] = _mm512_shuffle_ps(t[4 * i + 1], t[4 * i + 3], 0x44);
    u[4 * i + 3] = _mm512_shuffle_ps(t[4 * i + 1], t[4 * i + 3], 0xEE);
  }
  // 128-bit lanes: low halves of a and b (rows 0..3), then high halves (rows 4..7), per block.
  const __m512i low = _mm512_setr_epi32(0, 1, 2, 3, 16, 17, 18, 19, 8, 9, 10, 11, 24, 25, 26, 27);
  const __m512i high = _mm512_setr_epi32(4, 5, 6, 7, 20, 21, 22, 23, 12, 13, 14, 15, 28, 29, 30, 31);
  for (int i = 0; i < 4; ++i) {
    r[i] = _mm512_permutex2var_ps(u[i], low, u[4 + i]);
    r[4 + i] = _mm512_permutex2var_ps(u[i], high, u[4 + i]);
  }
}

}  // namespace

// separable_forward's arithmetic on 16 lanes. Its first pass broadcasts samples, which two
// blocks in one register would need per-half; computed on the transposed block instead, each
// lane forms the same products in the same order (x = 0..7, a multiply then fused adds), so
// both blocks come out bit for bit as forward_dct's.
void forward_dct_pair(const std::uint8_t* samples, int stride, float* left, float* right) {
  __m512 columns[8];
  for (int y = 0; y < 8; ++y)
    columns[y] = _mm512_cvtepi32_ps(
        _mm512_cvtepu8_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(samples + y * stride))));
  transpose_block_pairs(columns);  // columns[x]: sample x of rows 0..7, per block
  __m512 rows[8];
  for (int u = 0; u < 8; ++u) {
    __m512 sum = _mm512_mul_ps(_mm512_set1_ps(kBasis.single[u][0]), columns[0]);
    for (int x = 1; x < 8; ++x) sum = _mm512_fmadd_ps(_mm512_set1_ps(kBasis.single[u][x]), columns[x], sum);
    rows[u] = sum;
  }
  transpose_block_pairs(rows);  // rows[y]: the first pass's row y (lanes u), per block
  for (int v = 0; v < 8; ++v) {
    __m512 sum = _mm512_mul_ps(_mm512_set1_ps(kBasis.single[v][0]), rows[0]);
    for (int y = 1; y < 8; ++y) sum = _mm512_fmadd_ps(_mm512_set1_ps(kBasis.single[v][y]), rows[y], sum);
    _mm256_storeu_ps(left + v * 8, _mm512_castps512_ps256(sum));
    _mm256_storeu_ps(right + v * 8, _mm512_extractf32x8_ps(sum, 1));
  }
}
#pragma GCC diagnostic pop
#else
void forward_dct_pair(const std::uint8_t* samples, int stride, float* left, float* right) {
  forward_dct(samples, stride, left);
  forward_dct(samples + 8, stride, right);
}
#endif

void reference_integer_inverse_dct(std::int16_t* block) {
  int out[8][8];
  idct_two_passes(block, out);
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x) block[y * 8 + x] = static_cast<std::int16_t>(out[y][x]);
}

#if defined(__AVX2__)
void inverse_dct(std::int16_t* block) {
  __m256i rows[8];
  idct_vector(block, rows);
  for (int y = 0; y < 8; ++y) _mm_storeu_si128(reinterpret_cast<__m128i*>(block + y * 8), truncate_to_int16(rows[y]));
}

void inverse_dct_put(std::int16_t* block, std::uint8_t* dest, int stride) {
  __m256i rows[8];
  idct_vector(block, rows);
  for (int y = 0; y < 8; ++y) {
    // Saturating to int16, then to 0..255, is the clip to 0..255.
    const __m128i words = pack_row(rows[y]);
    _mm_storel_epi64(reinterpret_cast<__m128i*>(dest + y * stride), _mm_packus_epi16(words, words));
  }
}

void inverse_dct_add(std::int16_t* block, std::uint8_t* dest, int stride) {
  __m256i rows[8];
  idct_vector(block, rows);
  for (int y = 0; y < 8; ++y) {
    std::uint8_t* row = dest + y * stride;
    const __m256i prediction = _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(row)));
    const __m128i words = pack_row(_mm256_add_epi32(rows[y], prediction));
    _mm_storel_epi64(reinterpret_cast<__m128i*>(row), _mm_packus_epi16(words, words));
  }
}
#else
void inverse_dct(std::int16_t* block) { reference_integer_inverse_dct(block); }

void inverse_dct_put(std::int16_t* block, std::uint8_t* dest, int stride) {
  int out[8][8];
  idct_two_passes(block, out);
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x) dest[y * stride + x] = clip_pixel(out[y][x]);
}

void inverse_dct_add(std::int16_t* block, std::uint8_t* dest, int stride) {
  int out[8][8];
  idct_two_passes(block, out);
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x) dest[y * stride + x] = clip_pixel(dest[y * stride + x] + out[y][x]);
}
#endif

}  // namespace r2m::codec
