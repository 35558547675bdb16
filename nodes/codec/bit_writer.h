#pragma once
// MSB-first bit writer for MPEG video syntax: a 64-bit accumulator flushed to bytes, so
// that writing a code costs a shift and an or in the common case.
#include <cstdint>
#include <vector>

namespace r2m::codec {

class BitWriter {
 public:
  // Appends the `length` low bits of `value` (length 0..32), most significant first.
  // Appends the `length` low bits of `value` (length 0..32), most significant first. Fewer
  // than 32 bits are pending between calls, so the accumulator never overflows.
  void put(std::uint32_t value, int length) {
    const std::uint64_t masked = value & ((std::uint64_t{1} << length) - 1);
    accumulator_ = (accumulator_ << length) | masked;
    pending_bits_ += length;
    if (pending_bits_ >= 32) drain_bytes();
  }
  void put_bit(bool bit) { put(bit ? 1u : 0u, 1); }

  // next_start_code(): zero bits up to the byte boundary.
  void align_with_zeros() {
    const int fill = (8 - (bits_written() & 7)) & 7;
    put(0, fill);
  }
  void put_start_code(std::uint8_t code) {
    align_with_zeros();
    put(0x000001u, 24);
    put(code, 8);
  }
  // Zero bytes before a start code are legal stuffing (what CBR uses to avoid VBV overflow).
  void put_zero_bytes(std::int64_t count) {
    align_with_zeros();
    for (std::int64_t i = 0; i < count; ++i) put(0, 8);
  }

  // Removes the last `length` bits written (0..24) and returns them, to be written again after
  // something that must come first (MPEG-1 macroblock stuffing before a macroblock).
  std::uint32_t take_last_bits(int length) {
    while (pending_bits_ < length) {
      accumulator_ |= static_cast<std::uint64_t>(bytes_.back()) << pending_bits_;
      bytes_.pop_back();
      pending_bits_ += 8;
    }
    const auto bits = static_cast<std::uint32_t>(accumulator_ & ((std::uint64_t{1} << length) - 1));
    accumulator_ >>= length;
    pending_bits_ -= length;
    drain_bytes();
    return bits;
  }

  // Room for `bytes` more without reallocating (a slice's or a picture's expected size).
  void reserve_additional(std::size_t bytes) { bytes_.reserve(bytes_.size() + bytes); }

  std::int64_t bits_written() const { return static_cast<std::int64_t>(bytes_.size()) * 8 + pending_bits_; }

  // Flushes to whole bytes (zero-padded) and hands the buffer over.
  std::vector<std::uint8_t> take_bytes() {
    align_with_zeros();
    drain_bytes();
    std::vector<std::uint8_t> out;
    out.swap(bytes_);
    accumulator_ = 0;
    pending_bits_ = 0;
    return out;
  }
  void append_bytes(const std::vector<std::uint8_t>& bytes) {
    align_with_zeros();
    drain_bytes();
    bytes_.insert(bytes_.end(), bytes.begin(), bytes.end());
  }

 private:
  void drain_bytes() {
    while (pending_bits_ >= 8) {
      pending_bits_ -= 8;
      bytes_.push_back(static_cast<std::uint8_t>(accumulator_ >> pending_bits_));
    }
    accumulator_ &= pending_bits_ == 0 ? 0 : ((std::uint64_t{1} << pending_bits_) - 1);
  }

  std::vector<std::uint8_t> bytes_;
  std::uint64_t accumulator_ = 0;
  int pending_bits_ = 0;
};

}  // namespace r2m::codec
