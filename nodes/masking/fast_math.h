#pragma once
// Branch-free float log2 / exp2 / pow for the contrast-masking power |c/t|^0.7, evaluated once
// per DCT coefficient (262 144 times per 512x512 frame). std::pow there alone would cost more
// than the whole 2 ms budget; these forms are plain arithmetic and bit casts, so the compiler
// vectorises the loops that call them. Relative error about 2e-7 over the normal float range
// (fast_math_test.cpp measures it against std::pow in double).
#include <bit>
#include <cmath>
#include <cstdint>

namespace r2m::masking {

// log2 of a positive normal float. Splits x = 2^e * m with m in [sqrt(1/2), sqrt(2)) and
// evaluates log2(m) = 2/ln2 * atanh(s), s = (m - 1) / (m + 1), |s| <= 0.172, by its odd series
// to s^9 (truncation ~1e-9). The split is integer arithmetic on the bits (subtracting the bits
// of sqrt(1/2) makes the exponent field floor(log2(x / sqrt(1/2)))), so there is no select
// for the vectoriser to trip over.
inline float fast_log2(float x) {
  constexpr std::int32_t sqrt_half_bits = 0x3f3504f3;
  const std::int32_t bits = std::bit_cast<std::int32_t>(x);
  const std::int32_t exponent = (bits - sqrt_half_bits) >> 23;
  const float mantissa = std::bit_cast<float>(bits - exponent * (1 << 23));
  const float s = (mantissa - 1.0f) / (mantissa + 1.0f);
  const float s2 = s * s;
  constexpr float k1 = 2.8853900817779268f;   // 2 / ln 2
  constexpr float k3 = 0.96179669392597560f;  // 2 / (3 ln 2)
  constexpr float k5 = 0.57707801635558536f;  // 2 / (5 ln 2)
  constexpr float k7 = 0.41219858311113240f;  // 2 / (7 ln 2)
  constexpr float k9 = 0.32059889797532520f;  // 2 / (9 ln 2)
  const float series = s * (k1 + s2 * (k3 + s2 * (k5 + s2 * (k7 + s2 * k9))));
  return static_cast<float>(exponent) + series;
}

// 2^y for y in [-126, 127] (clamped there, so the result stays a normal float). Splits
// y = n + f with n the nearest integer and f in [-0.5, 0.5] and sums the Taylor series of e^(f ln 2) to
// degree 7 (truncation ~1e-9).
inline float fast_exp2(float y) {
  y = y < -126.0f ? -126.0f : (y > 127.0f ? 127.0f : y);
  // Round to nearest by adding and removing 1.5 * 2^23, which pushes the fraction out of the
  // mantissa: unlike std::floor (a library call under the default trapping-math rules) this
  // vectorises.
  constexpr float round_shift = 12582912.0f;
  const float whole = (y + round_shift) - round_shift;
  const float f = y - whole;
  constexpr float c1 = 0.69314718055994531f;
  constexpr float c2 = 0.24022650695910071f;
  constexpr float c3 = 0.055504108664821580f;
  constexpr float c4 = 0.0096181291076284772f;
  constexpr float c5 = 0.0013333558146428443f;
  constexpr float c6 = 0.00015403530393381609f;
  constexpr float c7 = 0.000015252733804059841f;
  const float fraction_power = 1.0f + f * (c1 + f * (c2 + f * (c3 + f * (c4 + f * (c5 + f * (c6 + f * c7))))));
  const std::int32_t exponent_bits = (static_cast<std::int32_t>(whole) + 127) << 23;
  return fraction_power * std::bit_cast<float>(exponent_bits);
}

// x^p for positive normal x.
inline float fast_pow(float x, float p) { return fast_exp2(p * fast_log2(x)); }

}  // namespace r2m::masking
