#include "nodes/codec/macroblock_vlc.h"

#include <cstdlib>

namespace r2m::codec::encoder {

const std::array<int, 17>& motion_code_bits() {
  static const std::array<int, 17> bits = [] {
    std::array<int, 17> table{};
    for (int magnitude = 1; magnitude <= 16; ++magnitude) table[magnitude] = motion_code_magnitude_code(magnitude).length + 1;
    return table;
  }();
  return bits;
}

const CoefficientCodes& coefficient_codes() {
  static const CoefficientCodes codes;
  return codes;
}

namespace {

void put_motion_component(BitWriter& out, int delta, int f_code) {
  const int r_size = f_code - 1;
  const int f = 1 << r_size;
  if (delta < -16 * f) delta += 32 * f;
  if (delta > 16 * f - 1) delta -= 32 * f;
  if (delta == 0) {
    put_code(out, motion_code_magnitude_code(0));
    return;
  }
  const int magnitude = std::abs(delta) - 1;
  put_code(out, motion_code_magnitude_code((magnitude >> r_size) + 1));
  out.put(delta < 0 ? 1 : 0, 1);
  if (r_size > 0) out.put(static_cast<std::uint32_t>(magnitude & (f - 1)), r_size);
}

void put_escape(BitWriter& out, int run, int level, bool mpeg1) {
  put_code(out, kCoefficientEscape);
  out.put(static_cast<std::uint32_t>(run), 6);
  if (!mpeg1) {
    out.put(static_cast<std::uint32_t>(level) & 0xFFF, 12);
  } else if (level >= -127 && level <= 127) {
    out.put(static_cast<std::uint32_t>(level) & 0xFF, 8);
  } else if (level > 0) {
    out.put(0, 8);
    out.put(static_cast<std::uint32_t>(level), 8);
  } else {
    out.put(0x80, 8);
    out.put(static_cast<std::uint32_t>(level + 256), 8);
  }
}

void put_coefficient(BitWriter& out, const CoefficientCodes& codes, int run, int level, bool first_coded,
                     CoefficientTable table, bool mpeg1) {
  const int magnitude = std::abs(level);
  if (first_coded && run == 0 && magnitude == 1) {
    put_code(out, kFirstCoefficientRunZeroLevelOne);
    out.put(level < 0 ? 1 : 0, 1);
    return;
  }
  const VlcCode code = codes.find(table, run, magnitude);
  if (code.length != 0) {
    // Code and sign bit in one write.
    out.put((code.code << 1) | (level < 0 ? 1u : 0u), code.length + 1);
  } else {
    put_escape(out, run, level, mpeg1);
  }
}

}  // namespace

void put_vector(BitWriter& out, const MotionVector& v, MotionVector& predictor, const std::array<int, 2>& f_code) {
  put_motion_component(out, v.x - predictor.x, f_code[0]);
  put_motion_component(out, v.y - predictor.y, f_code[1]);
  predictor = v;
}

void put_intra_dc(BitWriter& out, int difference, bool luma) {
  const int magnitude = std::abs(difference);
  int size = 0;
  while ((1 << size) <= magnitude) ++size;
  put_code(out, luma ? dct_dc_size_luma_code(size) : dct_dc_size_chroma_code(size));
  if (size > 0) {
    const int bits = difference > 0 ? difference : difference + (1 << size) - 1;
    out.put(static_cast<std::uint32_t>(bits), size);
  }
}

void put_coefficients(BitWriter& out, const std::int16_t* levels, int first, CoefficientTable table, bool non_intra,
                      bool mpeg1) {
  const CoefficientCodes& codes = coefficient_codes();
  bool first_coded = non_intra;
#if defined(__AVX512BW__)
  // The levels in scan order and a bit per nonzero one: the loop visits coded
  // coefficients only, and the runs are the gaps between bits.
  alignas(64) std::int16_t scanned[64];
  const __m512i low = _mm512_loadu_si512(levels), high = _mm512_loadu_si512(levels + 32);
  const __m512i first_half = _mm512_permutex2var_epi16(low, kScanIndices.first_half, high);
  const __m512i second_half = _mm512_permutex2var_epi16(low, kScanIndices.second_half, high);
  _mm512_store_si512(scanned, first_half);
  _mm512_store_si512(scanned + 32, second_half);
  std::uint64_t coded = static_cast<std::uint64_t>(_mm512_test_epi16_mask(first_half, first_half)) |
                        (static_cast<std::uint64_t>(_mm512_test_epi16_mask(second_half, second_half)) << 32);
  coded &= ~((std::uint64_t{1} << first) - 1);
  int next = first;
  while (coded != 0) {
    const int scan = __builtin_ctzll(coded);
    coded &= coded - 1;
    put_coefficient(out, codes, scan - next, scanned[scan], first_coded, table, mpeg1);
    first_coded = false;
    next = scan + 1;
  }
#else
  int run = 0;
  for (int scan = first; scan < 64; ++scan) {
    const int level = levels[kZigzagScan[scan]];
    if (level == 0) {
      ++run;
      continue;
    }
    put_coefficient(out, codes, run, level, first_coded, table, mpeg1);
    first_coded = false;
    run = 0;
  }
#endif
  put_code(out, end_of_block_code(table));
}

}  // namespace r2m::codec::encoder
