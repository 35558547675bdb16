#include "nodes/codec/motion_candidates.h"

#include <algorithm>
#include <cstdint>
#include <cmath>

#include <immintrin.h>

namespace r2m::codec::encoder {
namespace {

// Nearest half-pel (ties upward); inlines to one rounding instruction, unlike lround.
inline int round_half_pel(float pixels) { return static_cast<int>(std::floor(pixels * 2.0f + 0.5f)); }

// Element `rank` of the sorted values, by counting when their range is small.
int value_of_rank(int* values, int count, int rank, int low, int high) {
  if (high - low < 64) {
    std::array<std::uint16_t, 64> histogram{};
    for (int i = 0; i < count; ++i) ++histogram[values[i] - low];
    int seen = 0;
    for (int bin = 0; bin < 64; ++bin) {
      seen += histogram[bin];
      if (seen > rank) return low + bin;
    }
  }
  std::nth_element(values, values + rank, values + count);
  return values[rank];
}

}  // namespace

FieldSummary summarise_field(const camera::SampledMotionField& field, int mb_x, int mb_y) {
  alignas(32) std::array<int, 256> xs, ys;
  alignas(32) std::array<std::uint8_t, 256> valid;
  int pixels = 0, count = 0;
  float sum_x = 0, sum_y = 0;
  int low_x = 1 << 30, high_x = -(1 << 30), low_y = 1 << 30, high_y = -(1 << 30);
  const int x_begin = mb_x * 16, x_end = std::min(field.width, x_begin + 16);
  const int y_end = std::min(field.height, mb_y * 16 + 16);
  const int row_length = x_end - x_begin;
#if defined(__AVX2__) && defined(__FMA__)
  // Whole 16-pixel rows (every macroblock but those at a ragged right edge) go 8 lanes at a
  // time; invalid pixels are masked out of every sum. Fixed order, so still deterministic.
  __m256 vector_sum_x = _mm256_setzero_ps(), vector_sum_y = _mm256_setzero_ps();
  __m256i vector_low_x = _mm256_set1_epi32(1 << 30), vector_high_x = _mm256_set1_epi32(-(1 << 30));
  __m256i vector_low_y = vector_low_x, vector_high_y = vector_high_x;
  const bool whole_rows = row_length == 16;
#else
  const bool whole_rows = false;
#endif
  for (int y = mb_y * 16; y < y_end; y += kMotionRowStep) {
    const std::size_t row = static_cast<std::size_t>(y / kMotionRowStep) * field.width + x_begin;
    const float* dx = field.dx.data() + row;
    const float* dy = field.dy.data() + row;
    const std::uint8_t* flags = field.valid.data() + row;
#if defined(__AVX2__) && defined(__FMA__)
    if (whole_rows) {
      const __m128i flag_bytes = _mm_loadu_si128(reinterpret_cast<const __m128i*>(flags));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(valid.data() + pixels), flag_bytes);
      for (int half = 0; half < 2; ++half) {
        const __m256i flag_lanes = _mm256_cvtepu8_epi32(half ? _mm_srli_si128(flag_bytes, 8) : flag_bytes);
        const __m256i mask = _mm256_cmpgt_epi32(flag_lanes, _mm256_setzero_si256());
        const __m256 fx = _mm256_loadu_ps(dx + 8 * half), fy = _mm256_loadu_ps(dy + 8 * half);
        const __m256 two = _mm256_set1_ps(2.f), half_pel = _mm256_set1_ps(0.5f);
        const __m256i limit = _mm256_set1_epi32(32767), negative_limit = _mm256_set1_epi32(-32767);
        __m256i hx = _mm256_cvttps_epi32(_mm256_floor_ps(_mm256_fmadd_ps(fx, two, half_pel)));
        __m256i hy = _mm256_cvttps_epi32(_mm256_floor_ps(_mm256_fmadd_ps(fy, two, half_pel)));
        hx = _mm256_max_epi32(_mm256_min_epi32(hx, limit), negative_limit);
        hy = _mm256_max_epi32(_mm256_min_epi32(hy, limit), negative_limit);
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(xs.data() + pixels + 8 * half), hx);
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(ys.data() + pixels + 8 * half), hy);
        const __m256 float_mask = _mm256_castsi256_ps(mask);
        vector_sum_x = _mm256_add_ps(vector_sum_x, _mm256_and_ps(float_mask, fx));
        vector_sum_y = _mm256_add_ps(vector_sum_y, _mm256_and_ps(float_mask, fy));
        vector_low_x = _mm256_min_epi32(vector_low_x, _mm256_blendv_epi8(_mm256_set1_epi32(1 << 30), hx, mask));
        vector_high_x = _mm256_max_epi32(vector_high_x, _mm256_blendv_epi8(_mm256_set1_epi32(-(1 << 30)), hx, mask));
        vector_low_y = _mm256_min_epi32(vector_low_y, _mm256_blendv_epi8(_mm256_set1_epi32(1 << 30), hy, mask));
        vector_high_y = _mm256_max_epi32(vector_high_y, _mm256_blendv_epi8(_mm256_set1_epi32(-(1 << 30)), hy, mask));
        count += __builtin_popcount(static_cast<unsigned>(_mm256_movemask_ps(float_mask)));
      }
      pixels += 16;
      continue;
    }
#endif
    for (int x = 0; x < row_length; ++x) {
      const int hx = std::clamp(round_half_pel(dx[x]), -32767, 32767);
      const int hy = std::clamp(round_half_pel(dy[x]), -32767, 32767);
      const bool ok = flags[x] != 0;
      xs[pixels + x] = hx;
      ys[pixels + x] = hy;
      valid[pixels + x] = ok;
      if (!ok) continue;
      sum_x += dx[x];
      sum_y += dy[x];
      ++count;
      low_x = std::min(low_x, hx);
      high_x = std::max(high_x, hx);
      low_y = std::min(low_y, hy);
      high_y = std::max(high_y, hy);
    }
    pixels += row_length;
  }
#if defined(__AVX2__) && defined(__FMA__)
  if (whole_rows) {
    alignas(32) float lanes_x[8], lanes_y[8];
    alignas(32) int lows_x[8], highs_x[8], lows_y[8], highs_y[8];
    _mm256_store_ps(lanes_x, vector_sum_x);
    _mm256_store_ps(lanes_y, vector_sum_y);
    _mm256_store_si256(reinterpret_cast<__m256i*>(lows_x), vector_low_x);
    _mm256_store_si256(reinterpret_cast<__m256i*>(highs_x), vector_high_x);
    _mm256_store_si256(reinterpret_cast<__m256i*>(lows_y), vector_low_y);
    _mm256_store_si256(reinterpret_cast<__m256i*>(highs_y), vector_high_y);
    for (int lane = 0; lane < 8; ++lane) {
      sum_x += lanes_x[lane];
      sum_y += lanes_y[lane];
      low_x = std::min(low_x, lows_x[lane]);
      high_x = std::max(high_x, highs_x[lane]);
      low_y = std::min(low_y, lows_y[lane]);
      high_y = std::max(high_y, highs_y[lane]);
    }
  }
#endif
  FieldSummary summary;
  if (count == 0) return summary;
  summary.any = true;
  summary.mean = {round_half_pel(sum_x / count), round_half_pel(sum_y / count)};
  if (low_x == high_x && low_y == high_y) {
    summary.median = summary.dominant = {low_x, low_y};
    return summary;
  }
  constexpr int kSide = 16;
#if defined(__AVX2__)
  if (high_x - low_x <= 1 && high_y - low_y <= 1 && pixels % 8 == 0) {
    // At most 2x2 distinct vectors (the common case of smooth motion): bit masks of
    // "x is the larger value", "y is the larger value" and "valid", then each bin's count
    // is one popcount.
    const __m256i larger_x = _mm256_set1_epi32(high_x), larger_y = _mm256_set1_epi32(high_y);
    int bins[2][2] = {};
    for (int i = 0; i < pixels; i += 8) {
      const __m256i x = _mm256_load_si256(reinterpret_cast<const __m256i*>(xs.data() + i));
      const __m256i y = _mm256_load_si256(reinterpret_cast<const __m256i*>(ys.data() + i));
      const __m256i flags = _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(valid.data() + i)));
      const unsigned ok = static_cast<unsigned>(
          _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpgt_epi32(flags, _mm256_setzero_si256()))));
      const unsigned right = static_cast<unsigned>(_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(x, larger_x))));
      const unsigned down = static_cast<unsigned>(_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(y, larger_y))));
      bins[0][0] += __builtin_popcount(ok & ~right & ~down);
      bins[0][1] += __builtin_popcount(ok & right & ~down);
      bins[1][0] += __builtin_popcount(ok & ~right & down);
      bins[1][1] += __builtin_popcount(ok & right & down);
    }
    if (high_x == low_x) bins[0][0] += bins[0][1], bins[1][0] += bins[1][1], bins[0][1] = bins[1][1] = 0;
    if (high_y == low_y) bins[0][0] += bins[1][0], bins[0][1] += bins[1][1], bins[1][0] = bins[1][1] = 0;
    int best = -1;
    for (int by = 0; by < 2; ++by)
      for (int bx = 0; bx < 2; ++bx)
        if (bins[by][bx] > best) {  // ties: the first bin (smallest y, then x), as below
          best = bins[by][bx];
          summary.dominant = {low_x + bx, low_y + by};
        }
    const int left_column = bins[0][0] + bins[1][0], top_row = bins[0][0] + bins[0][1];
    summary.median = {left_column > count / 2 ? low_x : high_x, top_row > count / 2 ? low_y : high_y};
    return summary;
  }
#endif
  if (high_x - low_x < kSide && high_y - low_y < kSide) {
    // The usual case, a smooth field: every valid vector is a bin of one 16x16 histogram
    // (invalid pixels go to a spare bin), from which the dominant vector and both medians
    // follow. Four interleaved histograms keep runs of equal vectors from serialising on
    // one counter.
    alignas(32) std::array<std::array<std::uint16_t, kSide * kSide + 16>, 4> votes{};
    for (int at = 0; at < pixels; ++at) {
      const int key = valid[at] ? (ys[at] - low_y) * kSide + (xs[at] - low_x) : kSide * kSide;
      ++votes[at & 3][key];
    }
    std::array<int, kSide> column_counts{}, row_counts{};
    int best_key = 0;
#if defined(__AVX2__)
    // One histogram row (16 x-bins of uint16) per register: column counts are the sum of the
    // rows, row counts their horizontal sums, the peak the first bin equal to the maximum.
    __m256i rows[kSide];
    __m256i columns = _mm256_setzero_si256(), peak = _mm256_setzero_si256();
    for (int y = 0; y < kSide; ++y) {
      auto load = [&](int lane) { return _mm256_load_si256(reinterpret_cast<const __m256i*>(votes[lane].data() + y * kSide)); };
      rows[y] = _mm256_add_epi16(_mm256_add_epi16(load(0), load(1)), _mm256_add_epi16(load(2), load(3)));
      columns = _mm256_add_epi16(columns, rows[y]);
      peak = _mm256_max_epu16(peak, rows[y]);
      const __m256i pairs = _mm256_madd_epi16(rows[y], _mm256_set1_epi16(1));
      __m128i sum = _mm_add_epi32(_mm256_castsi256_si128(pairs), _mm256_extracti128_si256(pairs, 1));
      sum = _mm_add_epi32(sum, _mm_shuffle_epi32(sum, 0b01001110));
      sum = _mm_add_epi32(sum, _mm_shuffle_epi32(sum, 0b10110001));
      row_counts[y] = _mm_cvtsi128_si32(sum);
    }
    alignas(32) std::uint16_t lanes[kSide];
    _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), columns);
    for (int x = 0; x < kSide; ++x) column_counts[x] = lanes[x];
    _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), peak);
    const std::uint16_t best = *std::max_element(lanes, lanes + kSide);
    const __m256i wanted = _mm256_set1_epi16(static_cast<short>(best));
    for (int y = 0; y < kSide; ++y) {
      const unsigned hits = static_cast<unsigned>(_mm256_movemask_epi8(_mm256_cmpeq_epi16(rows[y], wanted)));
      if (hits != 0) {  // ties: the first bin (smallest y, then x)
        best_key = y * kSide + __builtin_ctz(hits) / 2;
        break;
      }
    }
#else
    int best = -1;
    for (int key = 0; key < kSide * kSide; ++key) {
      const int n = votes[0][key] + votes[1][key] + votes[2][key] + votes[3][key];
      column_counts[key % kSide] += n;
      row_counts[key / kSide] += n;
      if (n > best) {  // ties: the first bin (smallest y, then x)
        best = n;
        best_key = key;
      }
    }
#endif
    summary.dominant = {low_x + best_key % kSide, low_y + best_key / kSide};
    auto median_of = [&](const std::array<int, kSide>& counts, int low) {
      int seen = 0;
      for (int bin = 0; bin < kSide; ++bin) {
        seen += counts[bin];
        if (seen > count / 2) return low + bin;
      }
      return low + kSide - 1;
    };
    summary.median = {median_of(column_counts, low_x), median_of(row_counts, low_y)};
    return summary;
  }
  if (count < pixels) {
    int kept = 0;
    for (int i = 0; i < pixels; ++i)
      if (valid[i]) {
        xs[kept] = xs[i];
        ys[kept] = ys[i];
        ++kept;
      }
  }
  // Wide spread: the peak within +-7 half-pels of the mean (two objects' vectors apart).
  // Dominant first: value_of_rank may reorder the arrays.
  std::array<std::uint16_t, kSide * kSide> votes{};
  int best = 0;
  const int origin_x = summary.mean.x - kSide / 2 + 1;
  const int origin_y = summary.mean.y - kSide / 2 + 1;
  summary.dominant = summary.mean;
  for (int i = 0; i < count; ++i) {
    const int ox = xs[i] - origin_x, oy = ys[i] - origin_y;
    if (ox < 0 || oy < 0 || ox >= kSide || oy >= kSide) continue;
    const int n = ++votes[oy * kSide + ox];
    if (n > best) {
      best = n;
      summary.dominant = {xs[i], ys[i]};
    }
  }
  summary.median = {value_of_rank(xs.data(), count, count / 2, low_x, high_x),
                    value_of_rank(ys.data(), count, count / 2, low_y, high_y)};
  return summary;
}

}  // namespace r2m::codec::encoder
