#include "nodes/codec/vlc_tables.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

namespace r2m::codec {
namespace {

std::string bits_of(const VlcCode& code) {
  std::string out;
  for (int i = code.length - 1; i >= 0; --i) out += ((code.code >> i) & 1) ? '1' : '0';
  return out;
}

// No code may be a prefix of another (nor equal to it): the decoder could not tell them apart.
void expect_prefix_free(const std::vector<std::string>& codes, const char* table) {
  for (std::size_t i = 0; i < codes.size(); ++i)
    for (std::size_t j = 0; j < codes.size(); ++j) {
      if (i == j) continue;
      ASSERT_FALSE(codes[j].compare(0, codes[i].size(), codes[i]) == 0)
          << table << ": " << codes[i] << " is a prefix of " << codes[j];
    }
}

double kraft_sum(const std::vector<std::string>& codes) {
  double sum = 0;
  for (const auto& code : codes) sum += std::ldexp(1.0, -static_cast<int>(code.size()));
  return sum;
}

std::vector<std::string> coefficient_codes(CoefficientTable table, bool include_end_of_block) {
  std::vector<std::string> codes;
  for (int i = 0; i < coefficient_code_count(); ++i) {
    const CoefficientEntry entry = coefficient_entry(table, i);
    EXPECT_GT(entry.code.length, 0);
    EXPECT_LE(entry.code.length, 16);
    codes.push_back(bits_of(entry.code) + "0");  // with its sign bit: both signs share a prefix
    codes.push_back(bits_of(entry.code) + "1");
  }
  codes.push_back(bits_of(kCoefficientEscape));
  if (include_end_of_block) codes.push_back(bits_of(end_of_block_code(table)));
  return codes;
}

TEST(VlcTables, CoefficientTablesArePrefixFreeAndNearlyComplete) {
  for (CoefficientTable table : {CoefficientTable::zero, CoefficientTable::one}) {
    const auto codes = coefficient_codes(table, true);
    expect_prefix_free(codes, table == CoefficientTable::zero ? "B.14" : "B.15");
    const double kraft = kraft_sum(codes);
    // Only the all-zero prefixes (start code emulation) are left unused.
    EXPECT_LE(kraft, 1.0);
    EXPECT_GT(kraft, 0.99);
  }
}

TEST(VlcTables, FirstCoefficientCodeOfNonIntraBlocksIsPrefixFreeWithoutEndOfBlock) {
  // For the first coefficient B.14's "1s" replaces "11s", and EOB ("10") cannot occur.
  std::vector<std::string> codes;
  for (const auto& code : coefficient_codes(CoefficientTable::zero, false))
    if (code.rfind("11", 0) != 0) codes.push_back(code);
  codes.push_back("10");
  codes.push_back("11");
  expect_prefix_free(codes, "B.14 first coefficient");
  EXPECT_EQ(bits_of(kFirstCoefficientRunZeroLevelOne), "1");
}

TEST(VlcTables, KnownCoefficientCodesFromTheStandard) {
  EXPECT_EQ(bits_of(dct_coefficient_code(CoefficientTable::zero, 0, 1)), "11");
  EXPECT_EQ(bits_of(dct_coefficient_code(CoefficientTable::zero, 1, 1)), "011");
  EXPECT_EQ(bits_of(dct_coefficient_code(CoefficientTable::zero, 0, 2)), "0100");
  EXPECT_EQ(bits_of(dct_coefficient_code(CoefficientTable::zero, 0, 40)), "000000000010000");
  EXPECT_EQ(bits_of(dct_coefficient_code(CoefficientTable::zero, 31, 1)), "0000000000011011");
  EXPECT_EQ(bits_of(dct_coefficient_code(CoefficientTable::one, 0, 1)), "10");
  EXPECT_EQ(bits_of(dct_coefficient_code(CoefficientTable::one, 0, 2)), "110");
  EXPECT_EQ(bits_of(dct_coefficient_code(CoefficientTable::one, 1, 1)), "010");
  EXPECT_EQ(bits_of(end_of_block_code(CoefficientTable::zero)), "10");
  EXPECT_EQ(bits_of(end_of_block_code(CoefficientTable::one)), "0110");
  EXPECT_EQ(bits_of(kCoefficientEscape), "000001");
  EXPECT_EQ(dct_coefficient_code(CoefficientTable::zero, 0, 41).length, 0);
  EXPECT_EQ(dct_coefficient_code(CoefficientTable::zero, 2, 6).length, 0);
  EXPECT_EQ(dct_coefficient_code(CoefficientTable::one, 17, 2).length, 0);
}

TEST(VlcTables, MacroblockAddressIncrementIsPrefixFree) {
  std::vector<std::string> codes;
  for (int increment = 1; increment <= 33; ++increment) codes.push_back(bits_of(macroblock_address_increment_code(increment)));
  codes.push_back(bits_of(kMacroblockEscape));
  codes.push_back(bits_of(kMacroblockStuffing));
  expect_prefix_free(codes, "B.1");
  EXPECT_EQ(bits_of(kMacroblockStuffing), "00000001111");
  EXPECT_EQ(codes[0], "1");
  EXPECT_EQ(codes[32], "00000011000");
  EXPECT_EQ(macroblock_address_increment_code(34).length, 0);
}

TEST(VlcTables, MacroblockTypesArePrefixFreePerPictureType) {
  for (char type : {'I', 'P', 'B'}) {
    std::vector<std::string> codes;
    for (int bits = 0; bits < 32; ++bits) {
      MacroblockTypeFlags flags{(bits & 1) != 0, (bits & 2) != 0, (bits & 4) != 0, (bits & 8) != 0, (bits & 16) != 0};
      if (flags.intra && flags.pattern) continue;  // intra implies all blocks; not a separate type
      const VlcCode code = macroblock_type_code(type, flags);
      if (code.length != 0) codes.push_back(bits_of(code));
    }
    expect_prefix_free(codes, "B.2-B.4");
    EXPECT_EQ(codes.size(), type == 'I' ? 2u : type == 'P' ? 7u : 11u) << type;
  }
  EXPECT_EQ(bits_of(macroblock_type_code('B', {false, true, true, true, false})), "11");
  EXPECT_EQ(bits_of(macroblock_type_code('P', {false, true, false, false, false})), "001");
  EXPECT_EQ(macroblock_type_code('P', {false, false, true, true, false}).length, 0);
}

TEST(VlcTables, CodedBlockPatternMotionAndDcSizeTablesArePrefixFree) {
  std::vector<std::string> pattern;
  for (int cbp = 0; cbp < 64; ++cbp) pattern.push_back(bits_of(coded_block_pattern_code(cbp)));
  expect_prefix_free(pattern, "B.9");
  EXPECT_EQ(pattern[60], "111");
  EXPECT_EQ(pattern[0], "000000001");

  std::vector<std::string> motion{bits_of(motion_code_magnitude_code(0))};
  for (int magnitude = 1; magnitude <= 16; ++magnitude) {
    motion.push_back(bits_of(motion_code_magnitude_code(magnitude)) + "0");
    motion.push_back(bits_of(motion_code_magnitude_code(magnitude)) + "1");
  }
  expect_prefix_free(motion, "B.10");

  for (bool luma : {true, false}) {
    std::vector<std::string> sizes;
    for (int size = 0; size <= 11; ++size)
      sizes.push_back(bits_of(luma ? dct_dc_size_luma_code(size) : dct_dc_size_chroma_code(size)));
    expect_prefix_free(sizes, luma ? "B.12" : "B.13");
    EXPECT_DOUBLE_EQ(kraft_sum(sizes), 1.0);
  }
}

}  // namespace
}  // namespace r2m::codec
