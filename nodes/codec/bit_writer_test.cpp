// The bit writer's one edit: taking back the last bits written, across drained bytes.
#include "nodes/codec/bit_writer.h"

#include <gtest/gtest.h>

namespace r2m::codec {
namespace {

TEST(BitWriter, TakeLastBitsReturnsThemAndWritingThemAgainRestoresTheStream) {
  for (int before = 0; before < 40; ++before) {
    for (int length = 1; length <= 24; ++length) {
      BitWriter reference, edited;
      for (int i = 0; i < before; ++i) {
        reference.put(i * 7 % 2, 1);
        edited.put(i * 7 % 2, 1);
      }
      const std::uint32_t value = 0xA5C3F1u & ((1u << length) - 1);
      reference.put(value, length);
      edited.put(value, length);
      ASSERT_EQ(edited.take_last_bits(length), value) << before << " " << length;
      ASSERT_EQ(edited.bits_written(), before);
      // Something in between, then the bits again: the stream has the insertion and no more.
      edited.put(0b00000001111, 11);
      edited.put(value, length);
      BitWriter expected;
      for (int i = 0; i < before; ++i) expected.put(i * 7 % 2, 1);
      expected.put(0b00000001111, 11);
      expected.put(value, length);
      EXPECT_EQ(edited.take_bytes(), expected.take_bytes()) << before << " " << length;
    }
  }
}

}  // namespace
}  // namespace r2m::codec
