#pragma once
// Quantisation and reconstruction of 8x8 coefficient blocks as ISO/IEC 13818-2 §7.4 and
// ISO/IEC 11172-2 §2.4.4 define them. Reconstruction uses exactly the decoder's integer
// arithmetic (including MPEG-2 mismatch control and MPEG-1 oddification), so the encoder's
// reference pictures are the decoder's.
#include <array>
#include <cstdint>

#include "nodes/codec/coded_picture.h"

namespace r2m::codec {

using QuantiserMatrix = std::array<std::uint8_t, 64>;  // natural order (v * 8 + u)

extern const QuantiserMatrix kDefaultIntraMatrix;
extern const QuantiserMatrix kDefaultNonIntraMatrix;
// kZigzagScan[scan position] = natural index.
extern const std::array<std::uint8_t, 64> kZigzagScan;

// quantiser_scale for quantiser_scale_code 1..31 (Table 7-6).
int quantiser_scale_from_code(int code, bool nonlinear);
// The code whose quantiser_scale is nearest to `quantiser_scale` (ties to the finer one).
int nearest_quantiser_scale_code(double quantiser_scale, bool nonlinear);
bool is_legal_quantiser_scale(int quantiser_scale, bool nonlinear);

struct QuantiserSetup {
  VideoStandard standard = VideoStandard::mpeg2;
  int quantiser_scale = 8;
  int intra_dc_precision_bits = 8;
  // Rounding offsets in units of the quantiser step: levels are floor(|c| / step + offset).
  float intra_rounding = 0.375f;
  float non_intra_rounding = 0.0f;
};

// Reciprocal steps for one matrix at one quantiser_scale, so quantising is a multiply.
struct QuantiserSteps {
  // 64: the AVX-512 requantisation reads it a cache line at a time (unaligned loads, so a copy
  // elsewhere stays correct, but aligned ones never split a line).
  alignas(64) std::array<float, 64> reciprocal{};
  float smallest_step = 0.f;  // over the AC (intra) or all (non-intra) positions
};
QuantiserSteps make_quantiser_steps(const QuantiserMatrix& matrix, int quantiser_scale);

int max_level(VideoStandard standard);  // largest |level| the escape syntax can carry

// Intra block: coefficients (orthonormal DCT of unshifted samples, natural order) to levels
// (levels[0] is the quantised DC value, not a difference). Returns nothing; levels may be 0.
void quantise_intra(const float* coefficients, const QuantiserMatrix& matrix, const QuantiserSteps& steps,
                    const QuantiserSetup& setup, std::int16_t* levels);
// Non-intra block; returns true when any level is nonzero.
bool quantise_non_intra(const float* coefficients, const QuantiserMatrix& matrix, const QuantiserSteps& steps,
                        const QuantiserSetup& setup, std::int16_t* levels);

// Levels to reconstructed coefficients, decoder-exact (saturation, mismatch/oddification).
void dequantise_intra(const std::int16_t* levels, const QuantiserMatrix& matrix, const QuantiserSetup& setup,
                      std::int16_t* coefficients);
void dequantise_non_intra(const std::int16_t* levels, const QuantiserMatrix& matrix, const QuantiserSetup& setup,
                          std::int16_t* coefficients);

// dequantise_intra(quantise_intra(coefficients)) as floats, in one pass: the requantised
// original the perceptual model is published for every block of every frame.
void requantise_intra(const float* coefficients, const QuantiserMatrix& matrix, const QuantiserSteps& steps,
                      const QuantiserSetup& setup, float* dequantized);

// Scalar versions of the four above, the reference the vectorised ones are tested against.
void reference_quantise_intra(const float* coefficients, const QuantiserMatrix& matrix, const QuantiserSteps& steps,
                              const QuantiserSetup& setup, std::int16_t* levels);
bool reference_quantise_non_intra(const float* coefficients, const QuantiserMatrix& matrix,
                                  const QuantiserSteps& steps, const QuantiserSetup& setup, std::int16_t* levels);
void reference_dequantise_intra(const std::int16_t* levels, const QuantiserMatrix& matrix, const QuantiserSetup& setup,
                                std::int16_t* coefficients);
void reference_dequantise_non_intra(const std::int16_t* levels, const QuantiserMatrix& matrix,
                                    const QuantiserSetup& setup, std::int16_t* coefficients);

}  // namespace r2m::codec
