#pragma once
// Scrambled Halton points: the fixed quasi-random sequence that drives photon paths and anchor
// placement (ALGORITHMS.md §2). Point `index` has coordinate `dimension` = the radical inverse
// of the index in the dimension's prime base, with the digits passed through a permutation
// that depends on the seed and the dimension (Kollig & Keller's random digit scrambling, as
// PBRT's ScrambledRadicalInverse does it). Plain Halton's higher dimensions (bases 29, 31, ...)
// are strongly correlated for consecutive indices, which would show as structured artefacts in
// the later bounces of a path; the permutations break that while keeping each dimension's
// stratification. Evaluation is a pure function of (seed, dimension, index): the same photon
// gets the same path on every frame and on every thread.
#include <cstdint>
#include <vector>

namespace r2m::light {

class HaltonSequence {
 public:
  static constexpr int kMaxDimensions = 64;

  explicit HaltonSequence(std::uint64_t seed = 0);

  // In [0, 1). `dimension` < kMaxDimensions.
  float sample(int dimension, std::uint64_t index) const;
  // The same in double precision (anchor placement over large triangle lists).
  double sample_double(int dimension, std::uint64_t index) const;

  static std::uint32_t base(int dimension);

 private:
  // Digit permutations of all dimensions, back to back; offsets_[d] is where dimension d's begins.
  std::vector<std::uint16_t> permutations_;
  std::vector<std::uint32_t> offsets_;
};

// The plain radical inverse of `index` in `base` (no scrambling), in single precision: the
// first dimensions of small fixed point sets such as the direct-light anchors' Halton points.
inline float radical_inverse(std::uint32_t index, std::uint32_t base) {
  const float inverse_base = 1.0f / static_cast<float>(base);
  float result = 0.0f, factor = inverse_base;
  while (index > 0) {
    result += static_cast<float>(index % base) * factor;
    index /= base;
    factor *= inverse_base;
  }
  return result;
}

// Base 2 by reversing the bits (van der Corput): exact, the Hammersley points' second coordinate.
inline float radical_inverse_base2(std::uint32_t bits) {
  bits = (bits << 16u) | (bits >> 16u);
  bits = ((bits & 0x55555555u) << 1u) | ((bits & 0xAAAAAAAAu) >> 1u);
  bits = ((bits & 0x33333333u) << 2u) | ((bits & 0xCCCCCCCCu) >> 2u);
  bits = ((bits & 0x0F0F0F0Fu) << 4u) | ((bits & 0xF0F0F0F0u) >> 4u);
  bits = ((bits & 0x00FF00FFu) << 8u) | ((bits & 0xFF00FF00u) >> 8u);
  return static_cast<float>(bits) * 0x1.0p-32f;
}

}  // namespace r2m::light
