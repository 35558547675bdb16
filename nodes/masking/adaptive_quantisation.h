#pragma once
// Per-macroblock adaptive quantisation from the masking model (the paper
// leaves it as an option, after Rosenholtz and Watson 1996): where masking hides more error,
// quantise coarser; where it hides less, finer, so that the perceptual error is roughly
// uniform over the frame while the bitrate stays about the same.
//
// The masking factor of an 8x8 block is the mean elevation of its AC thresholds, m_ij / q_ij
// from Eq. 1-2 (luminance masking times contrast masking). A macroblock shares one
// quantiser_scale, so its least masked luma block decides: the macroblock factor is the
// minimum over its four blocks. The multiplier of macroblock k is f_k^strength / G, clamped
// to [minimum, maximum], with G chosen (by bisection, after clamping) so that the geometric
// mean of the multipliers is exactly 1. Why that holds the bitrate: at the rates where
// coefficients survive, the bits of a coefficient go as log2(|c| / step), so scaling the step
// of macroblock k by μ_k changes the frame's bits by -(coefficients per macroblock) Σ log2 μ_k,
// which is zero when Σ log μ_k = 0. It is a first-order argument: at low rates, where most
// coefficients vanish anyway, the bitrate moves less than it predicts.
//
// Masking here always reads the original coefficients c: c~ depends on the quantiser scale
// that is being chosen.
#include <span>
#include <vector>

#include "nodes/masking/luma_dct.h"
#include "nodes/masking/threshold_model.h"

namespace r2m::masking {

struct AdaptiveQuantisation {
  float strength = 1.0f;            // exponent on the masking factor; 0 gives uniform qscale
  float minimum_multiplier = 0.5f;  // <= 1
  float maximum_multiplier = 2.0f;  // >= 1
};

// Masking factor per 8x8 block (raster order): mean over AC of m_ij / q_ij.
std::vector<float> block_masking_factors(const LumaDct& dct, const ThresholdParameters& parameters);

// Multiplier of quantiser_scale per 16x16 macroblock, raster order over (width/16) x (height/16).
std::vector<float> macroblock_qscale_multipliers(const LumaDct& dct, const ThresholdParameters& parameters,
                                                 const AdaptiveQuantisation& adaptive);

// round(base * multiplier), clamped to [minimum, maximum] (MPEG-2 quantiser_scale runs 1..112
// with the non-linear table, 2..62 with the linear one; the encoder snaps to its own table).
std::vector<int> macroblock_quantiser_scales(std::span<const float> multipliers, int base_quantiser_scale,
                                             int minimum = 1, int maximum = 112);

}  // namespace r2m::masking
