#include "nodes/codec/rd_quantisation.h"

#include <array>
#include <cmath>
#include <cstdlib>

#include "nodes/codec/macroblock_vlc.h"

namespace r2m::codec::encoder {
namespace {

// The rate-distortion quantiser's view of the same tables: bits of (run, |level|) with the
// sign, for every run a block can have, the escape's length where only an escape codes it,
// and the first coefficient's short code of (0, 1) in its own table: one load per lookup,
// no branch, in trim_levels' loop. Per table, standard (escape length) and "first coded".
struct CoefficientBits {
  static constexpr int kRuns = 64, kLevels = CoefficientCodes::kLevels;
  using Table = std::array<std::uint8_t, kRuns * kLevels>;
  std::array<std::array<std::array<Table, 2>, 2>, 2> bits{};  // [table][mpeg1][first_coded]
  CoefficientBits() {
    const CoefficientCodes& codes = coefficient_codes();
    for (int table = 0; table < 2; ++table)
      for (int mpeg1 = 0; mpeg1 < 2; ++mpeg1)
        for (int first = 0; first < 2; ++first)
          for (int run = 0; run < kRuns; ++run)
            for (int level = 1; level < kLevels; ++level) {
              const VlcCode code = codes.find(table == 0 ? CoefficientTable::zero : CoefficientTable::one, run, level);
              // Escapes: MPEG-2's 24 bits; MPEG-1's 20 (|level| <= 127, all of this table).
              int length = code.length == 0 ? (mpeg1 ? 20 : 24) : code.length + 1;
              if (first && run == 0 && level == 1) length = 2;
              bits[table][mpeg1][first][run * kLevels + level] = static_cast<std::uint8_t>(length);
            }
  }
};
const CoefficientBits& coefficient_bit_counts() {
  static const CoefficientBits bits;
  return bits;
}

int coefficient_bits(const CoefficientBits& counts, CoefficientTable table, int run, int magnitude, bool first_coded,
                     bool mpeg1) {
  if (magnitude < CoefficientBits::kLevels)
    return counts.bits[table == CoefficientTable::zero ? 0 : 1][mpeg1 ? 1 : 0][first_coded ? 1 : 0]
                      [run * CoefficientBits::kLevels + magnitude];
  if (!mpeg1) return 24;
  return magnitude <= 127 ? 20 : 28;
}

// The decoder's reconstructed magnitude of a level (without mismatch control, which moves
// coefficient 63 by one at most).
int reconstructed_magnitude(int magnitude, int weight, int quantiser_scale, bool intra, bool mpeg1) {
  if (magnitude == 0) return 0;
  int value = intra ? (magnitude * weight * quantiser_scale) >> 4 : ((2 * magnitude + 1) * weight * quantiser_scale) >> 5;
  if (mpeg1 && value != 0) value = (value - 1) | 1;
  return value;
}

}  // namespace

BlockCost trim_levels(const float* coefficients, std::int16_t* levels, const QuantiserMatrix& matrix,
                      int quantiser_scale, float lambda, bool mpeg1) {
  static const int end_of_block_bits[2] = {static_cast<int>(end_of_block_code(CoefficientTable::zero).length),
                                           static_cast<int>(end_of_block_code(CoefficientTable::one).length)};
  const CoefficientBits& counts = coefficient_bit_counts();
  constexpr int first = 0;
  constexpr bool intra = false;
  constexpr CoefficientTable table = CoefficientTable::zero;
  int positions[64];
  int count = 0;
  for (std::uint64_t coded = nonzero_in_scan_order(levels) & ~((std::uint64_t{1} << first) - 1); coded != 0;
       coded &= coded - 1)
    positions[count++] = __builtin_ctzll(coded);
  const bool non_intra = !intra;
  BlockCost cost;
  cost.bits = count > 0 || non_intra ? end_of_block_bits[table == CoefficientTable::zero ? 0 : 1] : 0;
  // The nearest coded coefficient above the one at hand, once decided.
  int next_position = -1, next_magnitude = 0, next_bits = 0;
  for (int k = count - 1; k >= 0; --k) {
    const int position = positions[k];
    const int natural = kZigzagScan[position];
    const int magnitude = std::abs(levels[natural]);
    const int previous_end = k == 0 ? first : positions[k - 1] + 1;
    const int run = position - previous_end;
    const bool first_coded = non_intra && k == 0;
    const int bits = coefficient_bits(counts, table, run, magnitude, first_coded, mpeg1);
    const float c = std::abs(coefficients[natural]);
    const float d = c - static_cast<float>(reconstructed_magnitude(magnitude, matrix[natural], quantiser_scale, intra, mpeg1));
    const float current = d * d;
    int kept_magnitude = magnitude;
    int kept_bits = bits;
    float kept_error = current;
    if (magnitude > 1) {
      // One step smaller never lowers the error (the quantiser rounds to the nearest level
      // or below it), so only a shorter code can pay for it.
      const int smaller_bits = coefficient_bits(counts, table, run, magnitude - 1, first_coded, mpeg1);
      if (smaller_bits < bits) {
        const float e =
            c - static_cast<float>(reconstructed_magnitude(magnitude - 1, matrix[natural], quantiser_scale, intra, mpeg1));
        if (e * e - current + lambda * static_cast<float>(smaller_bits - bits) < 0) {
          kept_magnitude = magnitude - 1;
          kept_bits = smaller_bits;
          kept_error = e * e;
          levels[natural] = static_cast<std::int16_t>(levels[natural] > 0 ? kept_magnitude : -kept_magnitude);
        }
      }
    } else {
      // Dropping a +-1: its code goes, and the next coded coefficient's run absorbs it.
      int bits_change = -bits;
      int merged_bits = 0;
      if (next_position >= 0) {
        merged_bits = coefficient_bits(counts, table, next_position - previous_end, next_magnitude, first_coded, mpeg1);
        bits_change += merged_bits - next_bits;
      }
      if (lambda * static_cast<float>(bits_change) + c * c - current < 0) {
        levels[natural] = 0;
        if (next_position >= 0) {
          cost.bits += merged_bits - next_bits;
          next_bits = merged_bits;
        }
        continue;
      }
    }
    cost.bits += kept_bits;
    cost.distortion_saved += c * c - kept_error;
    next_position = position;
    next_magnitude = kept_magnitude;
    next_bits = kept_bits;
  }
  return cost;
}

}  // namespace r2m::codec::encoder
