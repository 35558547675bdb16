#pragma once
// Writing a macroblock's variable-length codes (ISO/IEC 13818-2 Annex B, 11172-2 2.4.3):
// motion vector differences, intra DC differences and the zigzag-ordered coefficients with
// their escapes, and the lookup tables built for the coefficient loop.
#include <array>
#include <cstdint>

#include <immintrin.h>

#include "nodes/codec/bit_writer.h"
#include "nodes/codec/quantiser.h"
#include "nodes/codec/motion_candidates.h"
#include "nodes/codec/vlc_tables.h"

namespace r2m::codec::encoder {

inline void put_code(BitWriter& out, const VlcCode& code) { out.put(code.code, code.length); }

// Table B.10 length plus the sign bit, by magnitude 1..16: the mode decisions' vector cost.
// Built on first use, like coefficient_codes() below.
const std::array<int, 17>& motion_code_bits();

// Table B.14/B.15 codes by (run, |level|), looked up inline in the coefficient loop.
struct CoefficientCodes {
  static constexpr int kRuns = 32, kLevels = 41;
  std::array<std::array<VlcCode, kRuns * kLevels>, 2> codes{};
  CoefficientCodes() {
    for (int table = 0; table < 2; ++table)
      for (int run = 0; run < kRuns; ++run)
        for (int level = 1; level < kLevels; ++level)
          codes[table][run * kLevels + level] =
              dct_coefficient_code(table == 0 ? CoefficientTable::zero : CoefficientTable::one, run, level);
  }
  VlcCode find(CoefficientTable table, int run, int magnitude) const {
    if (run >= kRuns || magnitude >= kLevels) return {};
    return codes[table == CoefficientTable::zero ? 0 : 1][run * kLevels + magnitude];
  }
};
// Built on first use: vlc_tables.cpp's own tables are dynamically initialised, in an order
// relative to this file's that the language leaves open.
const CoefficientCodes& coefficient_codes();

#if defined(__AVX512BW__)
// permutex2var indices that put 64 natural-order int16 levels (two registers) in scan order.
struct ScanIndices {
  __m512i first_half, second_half;
  ScanIndices() {
    alignas(64) std::int16_t indices[64];
    for (int i = 0; i < 64; ++i) indices[i] = kZigzagScan[i];
    first_half = _mm512_load_si512(indices);
    second_half = _mm512_load_si512(indices + 32);
  }
};
inline const ScanIndices kScanIndices;
#endif

// Bit `scan` set where the level at zigzag position `scan` is nonzero.
inline std::uint64_t nonzero_in_scan_order(const std::int16_t* levels) {
#if defined(__AVX512BW__)
  const __m512i low = _mm512_loadu_si512(levels), high = _mm512_loadu_si512(levels + 32);
  const __m512i first_half = _mm512_permutex2var_epi16(low, kScanIndices.first_half, high);
  const __m512i second_half = _mm512_permutex2var_epi16(low, kScanIndices.second_half, high);
  return static_cast<std::uint64_t>(_mm512_test_epi16_mask(first_half, first_half)) |
         (static_cast<std::uint64_t>(_mm512_test_epi16_mask(second_half, second_half)) << 32);
#else
  std::uint64_t coded = 0;
  for (int scan = 0; scan < 64; ++scan)
    if (levels[kZigzagScan[scan]] != 0) coded |= std::uint64_t{1} << scan;
  return coded;
#endif
}

// A vector's two components against the predictor, which then becomes the vector (§7.6.3).
void put_vector(BitWriter& out, const MotionVector& v, MotionVector& predictor, const std::array<int, 2>& f_code);
// dct_dc_differential with its size code (Tables B.12/B.13).
void put_intra_dc(BitWriter& out, int difference, bool luma);
// AC (or all, non-intra) coefficients in zigzag order from scan position `first`, then
// end_of_block; MPEG-1 escapes differ from MPEG-2's.
void put_coefficients(BitWriter& out, const std::int16_t* levels, int first, CoefficientTable table, bool non_intra,
                      bool mpeg1);

}  // namespace r2m::codec::encoder
