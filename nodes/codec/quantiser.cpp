#include "nodes/codec/quantiser.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include <immintrin.h>

#include "nodes/masking/luma_dct.h"

namespace r2m::codec {

const QuantiserMatrix kDefaultIntraMatrix = masking::mpeg2_default_intra_matrix;

const QuantiserMatrix kDefaultNonIntraMatrix = [] {
  QuantiserMatrix flat{};
  flat.fill(16);
  return flat;
}();

const std::array<std::uint8_t, 64> kZigzagScan = {
    0,  1,  8,  16, 9,  2,  3,  10, 17, 24, 32, 25, 18, 11, 4,  5,  12, 19, 26, 33, 40, 48,
    41, 34, 27, 20, 13, 6,  7,  14, 21, 28, 35, 42, 49, 56, 57, 50, 43, 36, 29, 22, 15, 23,
    30, 37, 44, 51, 58, 59, 52, 45, 38, 31, 39, 46, 53, 60, 61, 54, 47, 55, 62, 63,
};

namespace {
constexpr std::array<int, 32> kNonLinearScale = {0,  1,  2,  3,  4,  5,  6,  7,  8,  10, 12, 14, 16, 18, 20, 22,
                                                 24, 28, 32, 36, 40, 44, 48, 52, 56, 64, 72, 80, 88, 96, 104, 112};
constexpr int kSaturationMax = 2047;
constexpr int kSaturationMin = -2048;

inline int sign_of(int value) { return value < 0 ? -1 : 1; }
}  // namespace

int quantiser_scale_from_code(int code, bool nonlinear) {
  code = std::clamp(code, 1, 31);
  return nonlinear ? kNonLinearScale[code] : 2 * code;
}

namespace {
int search_nearest_code(double quantiser_scale, bool nonlinear) {
  int best = 1;
  double best_distance = 1e30;
  for (int code = 1; code <= 31; ++code) {
    const double distance = std::abs(quantiser_scale_from_code(code, nonlinear) - quantiser_scale);
    if (distance < best_distance) {
      best_distance = distance;
      best = code;
    }
  }
  return best;
}

// Per-macroblock lookups hit whole quantiser_scale values; a table spares the search.
struct NearestCodeTable {
  std::array<std::array<std::uint8_t, 113>, 2> code{};
  NearestCodeTable() {
    for (int type = 0; type < 2; ++type)
      for (int scale = 0; scale <= 112; ++scale)
        code[type][scale] = static_cast<std::uint8_t>(search_nearest_code(scale, type == 1));
  }
};
const NearestCodeTable kNearestCode;
}  // namespace

int nearest_quantiser_scale_code(double quantiser_scale, bool nonlinear) {
  const double rounded = std::nearbyint(quantiser_scale);
  if (rounded == quantiser_scale && rounded >= 0 && rounded <= 112)
    return kNearestCode.code[nonlinear ? 1 : 0][static_cast<int>(rounded)];
  return search_nearest_code(quantiser_scale, nonlinear);
}

bool is_legal_quantiser_scale(int quantiser_scale, bool nonlinear) {
  for (int code = 1; code <= 31; ++code)
    if (quantiser_scale_from_code(code, nonlinear) == quantiser_scale) return true;
  return false;
}

QuantiserSteps make_quantiser_steps(const QuantiserMatrix& matrix, int quantiser_scale) {
  QuantiserSteps steps;
  steps.smallest_step = 1e30f;
  for (int i = 0; i < 64; ++i) {
    const float step = matrix[i] * quantiser_scale / 16.0f;
    steps.reciprocal[i] = 1.0f / step;
    if (i > 0) steps.smallest_step = std::min(steps.smallest_step, step);
  }
  steps.smallest_step = std::min(steps.smallest_step, matrix[0] * quantiser_scale / 16.0f);
  return steps;
}

int max_level(VideoStandard standard) { return standard == VideoStandard::mpeg2 ? 2047 : 255; }

namespace {

// Reconstruction magnitude of an intra AC level, as the decoder computes it.
inline int intra_ac_magnitude(int magnitude, int weight, int quantiser_scale, VideoStandard standard) {
  int value = (magnitude * weight * quantiser_scale) >> 4;
  if (standard == VideoStandard::mpeg1 && value != 0) value = (value - 1) | 1;
  return value;
}

inline int non_intra_magnitude(int magnitude, int weight, int quantiser_scale, VideoStandard standard) {
  int value = ((2 * magnitude + 1) * weight * quantiser_scale) >> 5;
  if (standard == VideoStandard::mpeg1 && value != 0) value = (value - 1) | 1;
  return value;
}

}  // namespace

namespace {

// Lowers levels whose reconstruction would leave [-2048, 2047]: the decoder does not
// saturate. Rarely needed, so a vectorisable test guards the scalar repair.
// `worst` is the largest |level| * weight from `first` on.
template <typename Magnitude>
void keep_reconstruction_in_range(std::int16_t* levels, int first, const QuantiserMatrix& matrix,
                                  const QuantiserSetup& setup, Magnitude magnitude_of, int worst) {
  // magnitude_of grows by at most (2|level|+1) W qs / 32 <= |level| W qs / 16 + W qs / 32.
  if (worst * setup.quantiser_scale / 16 + 255 * setup.quantiser_scale / 32 <= kSaturationMax) return;
  for (int i = first; i < 64; ++i) {
    if (levels[i] == 0) continue;
    int magnitude = std::abs(levels[i]);
    while (magnitude > 0 && magnitude_of(magnitude, matrix[i], setup.quantiser_scale, setup.standard) > kSaturationMax)
      --magnitude;
    levels[i] = static_cast<std::int16_t>(levels[i] < 0 ? -magnitude : magnitude);
  }
}

int largest_weighted_level(const std::int16_t* levels, int first, const QuantiserMatrix& matrix) {
  int worst = 0;
  for (int i = first; i < 64; ++i) worst = std::max(worst, std::abs(levels[i]) * matrix[i]);
  return worst;
}

}  // namespace

void reference_quantise_intra(const float* coefficients, const QuantiserMatrix& matrix, const QuantiserSteps& steps,
                    const QuantiserSetup& setup, std::int16_t* levels) {
  const int dc_multiplier = 8 >> (setup.intra_dc_precision_bits - 8);
  const int dc_max = (1 << setup.intra_dc_precision_bits) - 1;
  const float limit = static_cast<float>(max_level(setup.standard));
  const float rounding = setup.intra_rounding;
  for (int i = 0; i < 64; ++i) {
    const float magnitude = std::min(std::abs(coefficients[i]) * steps.reciprocal[i] + rounding, limit);
    const int level = static_cast<int>(magnitude);
    levels[i] = static_cast<std::int16_t>(coefficients[i] < 0 ? -level : level);
  }
  levels[0] = static_cast<std::int16_t>(
      std::clamp(static_cast<int>(std::floor(coefficients[0] / dc_multiplier + 0.5f)), 0, dc_max));
  keep_reconstruction_in_range(levels, 1, matrix, setup, intra_ac_magnitude, largest_weighted_level(levels, 1, matrix));
}

bool reference_quantise_non_intra(const float* coefficients, const QuantiserMatrix& matrix, const QuantiserSteps& steps,
                        const QuantiserSetup& setup, std::int16_t* levels) {
  const float limit = static_cast<float>(max_level(setup.standard));
  const float rounding = setup.non_intra_rounding;
  int any = 0;
  for (int i = 0; i < 64; ++i) {
    const float magnitude = std::min(std::abs(coefficients[i]) * steps.reciprocal[i] + rounding, limit);
    const int level = static_cast<int>(magnitude);
    levels[i] = static_cast<std::int16_t>(coefficients[i] < 0 ? -level : level);
    any |= level;
  }
  if (any == 0) return false;
  keep_reconstruction_in_range(levels, 0, matrix, setup, non_intra_magnitude, largest_weighted_level(levels, 0, matrix));
  for (int i = 0; i < 64; ++i)
    if (levels[i] != 0) return true;
  return false;
}

void reference_dequantise_intra(const std::int16_t* levels, const QuantiserMatrix& matrix, const QuantiserSetup& setup,
                      std::int16_t* coefficients) {
  const int dc_multiplier = 8 >> (setup.intra_dc_precision_bits - 8);
  const int scale = setup.quantiser_scale;
  const bool mpeg1 = setup.standard == VideoStandard::mpeg1;
  int sum = 0;
  for (int i = 0; i < 64; ++i) {
    const int level = levels[i];
    int magnitude = (std::abs(level) * matrix[i] * scale) >> 4;
    if (mpeg1) magnitude = magnitude == 0 ? 0 : (magnitude - 1) | 1;
    const int value = std::clamp(level < 0 ? -magnitude : magnitude, kSaturationMin, kSaturationMax);
    coefficients[i] = static_cast<std::int16_t>(value);
    sum += value;
  }
  sum -= coefficients[0];
  coefficients[0] = static_cast<std::int16_t>(levels[0] * dc_multiplier);
  sum += coefficients[0];
  if (!mpeg1 && (sum & 1) == 0) coefficients[63] ^= 1;
}

void reference_dequantise_non_intra(const std::int16_t* levels, const QuantiserMatrix& matrix, const QuantiserSetup& setup,
                          std::int16_t* coefficients) {
  const int scale = setup.quantiser_scale;
  const bool mpeg1 = setup.standard == VideoStandard::mpeg1;
  int sum = 0;
  for (int i = 0; i < 64; ++i) {
    const int level = levels[i];
    int magnitude = level == 0 ? 0 : ((2 * std::abs(level) + 1) * matrix[i] * scale) >> 5;
    if (mpeg1) magnitude = magnitude == 0 ? 0 : (magnitude - 1) | 1;
    const int value = std::clamp(level < 0 ? -magnitude : magnitude, kSaturationMin, kSaturationMax);
    coefficients[i] = static_cast<std::int16_t>(value);
    sum += value;
  }
  if (!mpeg1 && (sum & 1) == 0) coefficients[63] ^= 1;
}

#if defined(__AVX2__)
namespace {

// Eight int32 lanes per step: the scalar formulas of the reference versions, lane by lane.
inline __m256i load_weights(const QuantiserMatrix& matrix, int i, int quantiser_scale) {
  const __m128i bytes = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(matrix.data() + i));
  return _mm256_mullo_epi32(_mm256_cvtepu8_epi32(bytes), _mm256_set1_epi32(quantiser_scale));
}

inline void store_levels(std::int16_t* out, __m256i low, __m256i high) {
  const __m256i packed = _mm256_permute4x64_epi64(_mm256_packs_epi32(low, high), 0b11011000);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(out), packed);
}

inline __m256i oddify(__m256i magnitude) {
  const __m256i one = _mm256_set1_epi32(1);
  const __m256i odd = _mm256_or_si256(_mm256_sub_epi32(magnitude, one), one);
  const __m256i nonzero = _mm256_cmpgt_epi32(magnitude, _mm256_setzero_si256());
  return _mm256_and_si256(odd, nonzero);
}

template <bool Intra>
inline int dequantise_lanes(const std::int16_t* levels, const QuantiserMatrix& matrix, const QuantiserSetup& setup,
                            std::int16_t* coefficients) {
  const bool mpeg1 = setup.standard == VideoStandard::mpeg1;
  const __m256i low_limit = _mm256_set1_epi32(kSaturationMin), high_limit = _mm256_set1_epi32(kSaturationMax);
  __m256i sum = _mm256_setzero_si256();
  for (int i = 0; i < 64; i += 16) {
    const __m256i level16 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(levels + i));
    __m256i halves[2];
    for (int half = 0; half < 2; ++half) {
      const __m256i level = _mm256_cvtepi16_epi32(half ? _mm256_extracti128_si256(level16, 1) : _mm256_castsi256_si128(level16));
      const __m256i weights = load_weights(matrix, i + 8 * half, setup.quantiser_scale);
      const __m256i magnitude = _mm256_abs_epi32(level);
      __m256i value;
      if (Intra) {
        value = _mm256_srai_epi32(_mm256_mullo_epi32(magnitude, weights), 4);
      } else {
        const __m256i doubled = _mm256_add_epi32(_mm256_add_epi32(magnitude, magnitude), _mm256_set1_epi32(1));
        value = _mm256_srai_epi32(_mm256_mullo_epi32(doubled, weights), 5);
      }
      if (mpeg1) value = oddify(value);
      value = _mm256_sign_epi32(value, level);  // restores the sign, and zero where the level is zero
      value = _mm256_min_epi32(_mm256_max_epi32(value, low_limit), high_limit);
      sum = _mm256_add_epi32(sum, value);
      halves[half] = value;
    }
    store_levels(coefficients + i, halves[0], halves[1]);
  }
  alignas(32) int lanes[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), sum);
  return lanes[0] + lanes[1] + lanes[2] + lanes[3] + lanes[4] + lanes[5] + lanes[6] + lanes[7];
}

// Also returns in `worst` the largest |level| * weight, from position 1 on when `skip_dc`.
inline bool quantise_lanes(const float* coefficients, const QuantiserSteps& steps, const QuantiserMatrix& matrix,
                           float rounding, float limit, bool skip_dc, std::int16_t* levels, int& worst) {
  const __m256 sign_mask = _mm256_set1_ps(-0.0f);
  __m256i any = _mm256_setzero_si256();
  __m256i largest = _mm256_setzero_si256();
  for (int i = 0; i < 64; i += 16) {
    __m256i halves[2];
    for (int half = 0; half < 2; ++half) {
      const __m256 c = _mm256_loadu_ps(coefficients + i + 8 * half);
      // Multiply then add in the scalar reference's order. GCC contracts both this pair and the
      // reference's into one FMA (its default -ffp-contract=fast), so they still round alike;
      // Quantiser.VectorisedVersionsMatchTheScalarReference holds that under every compiler we build with.
      const __m256 scaled = _mm256_mul_ps(_mm256_andnot_ps(sign_mask, c), _mm256_load_ps(steps.reciprocal.data() + i + 8 * half));
      const __m256 magnitude = _mm256_min_ps(_mm256_add_ps(scaled, _mm256_set1_ps(rounding)), _mm256_set1_ps(limit));
      __m256i level = _mm256_cvttps_epi32(magnitude);
      if (i + half == 0 && skip_dc) level = _mm256_blend_epi32(level, _mm256_setzero_si256(), 1);
      any = _mm256_or_si256(any, level);
      const __m256i weights = _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(matrix.data() + i + 8 * half)));
      largest = _mm256_max_epi32(largest, _mm256_mullo_epi32(level, weights));
      halves[half] = _mm256_sign_epi32(level, _mm256_castps_si256(c));
    }
    store_levels(levels + i, halves[0], halves[1]);
  }
  __m128i folded = _mm_max_epi32(_mm256_castsi256_si128(largest), _mm256_extracti128_si256(largest, 1));
  folded = _mm_max_epi32(folded, _mm_shuffle_epi32(folded, 0b01001110));
  folded = _mm_max_epi32(folded, _mm_shuffle_epi32(folded, 0b10110001));
  worst = _mm_cvtsi128_si32(folded);
  return !_mm256_testz_si256(any, any);
}

}  // namespace

void quantise_intra(const float* coefficients, const QuantiserMatrix& matrix, const QuantiserSteps& steps,
                    const QuantiserSetup& setup, std::int16_t* levels) {
  int worst = 0;
  quantise_lanes(coefficients, steps, matrix, setup.intra_rounding, static_cast<float>(max_level(setup.standard)), true,
                 levels, worst);
  const int dc_multiplier = 8 >> (setup.intra_dc_precision_bits - 8);
  const int dc_max = (1 << setup.intra_dc_precision_bits) - 1;
  levels[0] = static_cast<std::int16_t>(
      std::clamp(static_cast<int>(std::floor(coefficients[0] / dc_multiplier + 0.5f)), 0, dc_max));
  keep_reconstruction_in_range(levels, 1, matrix, setup, intra_ac_magnitude, worst);
}

bool quantise_non_intra(const float* coefficients, const QuantiserMatrix& matrix, const QuantiserSteps& steps,
                        const QuantiserSetup& setup, std::int16_t* levels) {
  int worst = 0;
  if (!quantise_lanes(coefficients, steps, matrix, setup.non_intra_rounding, static_cast<float>(max_level(setup.standard)),
                      false, levels, worst))
    return false;
  if (worst * setup.quantiser_scale / 16 + 255 * setup.quantiser_scale / 32 <= kSaturationMax) return true;
  keep_reconstruction_in_range(levels, 0, matrix, setup, non_intra_magnitude, worst);
  for (int i = 0; i < 64; ++i)
    if (levels[i] != 0) return true;
  return false;
}

void dequantise_intra(const std::int16_t* levels, const QuantiserMatrix& matrix, const QuantiserSetup& setup,
                      std::int16_t* coefficients) {
  int sum = dequantise_lanes<true>(levels, matrix, setup, coefficients);
  const int dc_multiplier = 8 >> (setup.intra_dc_precision_bits - 8);
  sum -= coefficients[0];
  coefficients[0] = static_cast<std::int16_t>(levels[0] * dc_multiplier);
  sum += coefficients[0];
  if (setup.standard == VideoStandard::mpeg2 && (sum & 1) == 0) coefficients[63] ^= 1;
}

void dequantise_non_intra(const std::int16_t* levels, const QuantiserMatrix& matrix, const QuantiserSetup& setup,
                          std::int16_t* coefficients) {
  const int sum = dequantise_lanes<false>(levels, matrix, setup, coefficients);
  if (setup.standard == VideoStandard::mpeg2 && (sum & 1) == 0) coefficients[63] ^= 1;
}
#else
void quantise_intra(const float* coefficients, const QuantiserMatrix& matrix, const QuantiserSteps& steps,
                    const QuantiserSetup& setup, std::int16_t* levels) {
  reference_quantise_intra(coefficients, matrix, steps, setup, levels);
}
bool quantise_non_intra(const float* coefficients, const QuantiserMatrix& matrix, const QuantiserSteps& steps,
                        const QuantiserSetup& setup, std::int16_t* levels) {
  return reference_quantise_non_intra(coefficients, matrix, steps, setup, levels);
}
void dequantise_intra(const std::int16_t* levels, const QuantiserMatrix& matrix, const QuantiserSetup& setup,
                      std::int16_t* coefficients) {
  reference_dequantise_intra(levels, matrix, setup, coefficients);
}
void dequantise_non_intra(const std::int16_t* levels, const QuantiserMatrix& matrix, const QuantiserSetup& setup,
                          std::int16_t* coefficients) {
  reference_dequantise_non_intra(levels, matrix, setup, coefficients);
}
#endif

namespace {
void requantise_intra_in_steps(const float* coefficients, const QuantiserMatrix& matrix, const QuantiserSteps& steps,
                               const QuantiserSetup& setup, float* dequantized) {
  alignas(32) std::int16_t levels[64];
  alignas(32) std::int16_t reconstructed[64];
  quantise_intra(coefficients, matrix, steps, setup, levels);
  dequantise_intra(levels, matrix, setup, reconstructed);
  for (int i = 0; i < 64; ++i) dequantized[i] = reconstructed[i];
}
}  // namespace

#if defined(__AVX512F__) && defined(__AVX512DQ__)
// GCC 12's AVX-512 intrinsics start from _mm512_undefined_*(), which -Wuninitialized reports
// wherever they are inlined; the values are fully overwritten.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
// quantise_lanes' and dequantise_lanes<true>'s lane formulas, 16 lanes at a time, with the
// levels kept in registers. Blocks whose levels could leave the decoder's range (the repair in
// keep_reconstruction_in_range) take the two-step path; the others need no saturation either.
void requantise_intra(const float* coefficients, const QuantiserMatrix& matrix, const QuantiserSteps& steps,
                      const QuantiserSetup& setup, float* dequantized) {
  const __m512 sign_mask = _mm512_set1_ps(-0.0f);
  const __m512 rounding = _mm512_set1_ps(setup.intra_rounding);
  const __m512 limit = _mm512_set1_ps(static_cast<float>(max_level(setup.standard)));
  const int quantiser_scale = setup.quantiser_scale;
  const __m512i scale = _mm512_set1_epi32(quantiser_scale);
  const bool mpeg1 = setup.standard == VideoStandard::mpeg1;
  // keep_reconstruction_in_range repairs when max(|level| W) qs / 16 + 255 qs / 32 > 2047,
  // that is when some |level| W qs >= 16 (2048 - 255 qs / 32).
  const __m512i repair_from = _mm512_set1_epi32(16 * (kSaturationMax + 1 - 255 * quantiser_scale / 32));
  __mmask16 needs_repair = 0;
  __m512i values[4];
  __m512i parity = _mm512_setzero_si512();
  for (int chunk = 0; chunk < 4; ++chunk) {
    const __m512 c = _mm512_loadu_ps(coefficients + 16 * chunk);
    // The same multiply and add as quantise_lanes (the compiler contracts both alike).
    const __m512 scaled = _mm512_mul_ps(_mm512_andnot_ps(sign_mask, c), _mm512_loadu_ps(steps.reciprocal.data() + 16 * chunk));
    __m512i level = _mm512_cvttps_epi32(_mm512_min_ps(_mm512_add_ps(scaled, rounding), limit));
    if (chunk == 0) level = _mm512_mask_mov_epi32(level, 1, _mm512_setzero_si512());  // DC below
    const __m512i weights =
        _mm512_cvtepu8_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(matrix.data() + 16 * chunk)));
    const __m512i product = _mm512_mullo_epi32(level, _mm512_mullo_epi32(weights, scale));
    needs_repair |= _mm512_cmpge_epi32_mask(product, repair_from);
    __m512i value = _mm512_srai_epi32(product, 4);
    if (mpeg1) {
      const __m512i one = _mm512_set1_epi32(1);
      value = _mm512_maskz_mov_epi32(_mm512_test_epi32_mask(value, value),
                                     _mm512_or_si512(_mm512_sub_epi32(value, one), one));
    }
    // The sign of the coefficient (sign_epi32 of its bits in quantise_lanes; a zero level stays zero).
    const __mmask16 negative = _mm512_movepi32_mask(_mm512_castps_si512(c));
    value = _mm512_mask_sub_epi32(value, negative, _mm512_setzero_si512(), value);
    values[chunk] = value;
    parity = _mm512_xor_si512(parity, value);  // the sum's parity is that of its terms' low bits
  }
  if (needs_repair != 0) {
    requantise_intra_in_steps(coefficients, matrix, steps, setup, dequantized);
    return;
  }
  const int dc_multiplier = 8 >> (setup.intra_dc_precision_bits - 8);
  const int dc_max = (1 << setup.intra_dc_precision_bits) - 1;
  const int dc = std::clamp(static_cast<int>(std::floor(coefficients[0] / dc_multiplier + 0.5f)), 0, dc_max) * dc_multiplier;
  values[0] = _mm512_mask_mov_epi32(values[0], 1, _mm512_set1_epi32(dc));
  const int odd_terms = __builtin_popcount(_mm512_test_epi32_mask(parity, _mm512_set1_epi32(1))) + dc;
  if (!mpeg1 && (odd_terms & 1) == 0) values[3] = _mm512_mask_xor_epi32(values[3], 1 << 15, values[3], _mm512_set1_epi32(1));
  for (int chunk = 0; chunk < 4; ++chunk) _mm512_storeu_ps(dequantized + 16 * chunk, _mm512_cvtepi32_ps(values[chunk]));
}
#pragma GCC diagnostic pop
#else
void requantise_intra(const float* coefficients, const QuantiserMatrix& matrix, const QuantiserSteps& steps,
                      const QuantiserSetup& setup, float* dequantized) {
  requantise_intra_in_steps(coefficients, matrix, steps, setup, dequantized);
}
#endif

}  // namespace r2m::codec
