#pragma once
// The variable-length code tables of ISO/IEC 13818-2 Annex B (shared with ISO/IEC 11172-2),
// as (code, length) pairs written MSB first. Sign bits and escape payloads are not part of
// these codes; the writer adds them.
#include <cstdint>

namespace r2m::codec {

struct VlcCode {
  std::uint32_t code = 0;
  std::uint8_t length = 0;  // 0: no code exists for this entry (use the escape)
};

// Table B.1. increment 1..33; larger increments are preceded by macroblock_escape.
VlcCode macroblock_address_increment_code(int increment);
inline constexpr VlcCode kMacroblockEscape{0b00000001000, 11};
// MPEG-1 only (11172-2 2.4.2.7); MPEG-2 dropped it.
inline constexpr VlcCode kMacroblockStuffing{0b00000001111, 11};

// Tables B.2-B.4: macroblock_type for I, P and B pictures, from its flags. Returns a zero
// length for combinations that the picture type does not allow.
struct MacroblockTypeFlags {
  bool quant = false;
  bool motion_forward = false;
  bool motion_backward = false;
  bool pattern = false;
  bool intra = false;
};
VlcCode macroblock_type_code(char picture_type, const MacroblockTypeFlags& flags);

// Table B.9, coded_block_pattern_420 0..63 (0 only in MPEG-2).
VlcCode coded_block_pattern_code(int pattern);

// Table B.10, motion_code by magnitude 0..16; a sign bit follows every nonzero code.
VlcCode motion_code_magnitude_code(int magnitude);

// Tables B.12 and B.13, dct_dc_size 0..11.
VlcCode dct_dc_size_luma_code(int size);
VlcCode dct_dc_size_chroma_code(int size);

// Tables B.14 (table zero) and B.15 (table one, intra blocks with intra_vlc_format = 1):
// the code for (run, |level|) without its sign bit, or a zero length when the pair must be
// escape coded.
enum class CoefficientTable { zero, one };
VlcCode dct_coefficient_code(CoefficientTable table, int run, int magnitude);
// B.14's short code for run 0, level ±1 when it is the first coefficient of a non-intra block.
inline constexpr VlcCode kFirstCoefficientRunZeroLevelOne{0b1, 1};
VlcCode end_of_block_code(CoefficientTable table);
inline constexpr VlcCode kCoefficientEscape{0b000001, 6};

// Every (run, level) pair that has a code, for the table sanity tests.
int coefficient_code_count();  // per table
struct CoefficientEntry {
  int run = 0;
  int level = 0;
  VlcCode code;
};
CoefficientEntry coefficient_entry(CoefficientTable table, int index);

}  // namespace r2m::codec
