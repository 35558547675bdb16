#include "graph/band.h"

#include <numeric>

#include <gtest/gtest.h>

namespace r2m::graph {
namespace {

// Bands must tile the frame: in order, without gaps or overlap, on macroblock rows.
void expect_tiling(const std::vector<RowBand>& bands, int height) {
  int next = 0;
  for (const RowBand& band : bands) {
    EXPECT_EQ(band.begin, next);
    EXPECT_EQ(band.begin % kBandRowAlignment, 0);
    EXPECT_GE(band.end, band.begin);
    next = band.end;
  }
  EXPECT_EQ(next, height);
}

TEST(Bands, EqualSharesOfMacroblockRows) {
  const std::vector<RowBand> two = plan_bands(512, 2);
  ASSERT_EQ(two.size(), 2u);
  EXPECT_EQ(two[0], (RowBand{0, 256}));
  EXPECT_EQ(two[1], (RowBand{256, 512}));
  const std::vector<RowBand> three = plan_bands(720, 3);  // 45 macroblock rows
  expect_tiling(three, 720);
  for (const RowBand& band : three) EXPECT_EQ(band.rows(), 240);
  expect_tiling(plan_bands(100, 4), 100);  // 7 rows, the last one partial
}

TEST(Bands, OneProcessHasTheWholeFrame) {
  const std::vector<RowBand> one = plan_bands(96, 1, std::vector<RowBand>{{0, 96}}, std::vector<double>{3.0});
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0], (RowBand{0, 96}));
}

TEST(Bands, MeasuredCostMovesRowsToTheCheaperProcess) {
  // Process 0's half of 32 rows cost three times process 1's: the cost density is 3:1, so
  // equal cost puts the boundary at 2/3 of the first half's rows... 32 * (2/3) / 2 ~ 10.7 -> 11.
  const std::vector<RowBand> previous = plan_bands(512, 2);
  const std::vector<RowBand> next = plan_bands(512, 2, previous, std::vector<double>{3.0, 1.0});
  expect_tiling(next, 512);
  EXPECT_EQ(next[0].rows() / kBandRowAlignment, 11);
  // Balanced measurements keep the split.
  EXPECT_EQ(plan_bands(512, 2, previous, std::vector<double>{2.0, 2.0}), previous);
}

TEST(Bands, EveryProcessKeepsARowWhenThereAreEnough) {
  const std::vector<RowBand> previous = plan_bands(256, 4);
  const std::vector<RowBand> next = plan_bands(256, 4, previous, std::vector<double>{100.0, 0.0, 0.0, 0.0});
  expect_tiling(next, 256);
  for (const RowBand& band : next) EXPECT_GE(band.rows(), kBandRowAlignment);
  // More processes than rows: the extra ones get empty bands, the tiling still holds.
  expect_tiling(plan_bands(32, 4), 32);
}

}  // namespace
}  // namespace r2m::graph
