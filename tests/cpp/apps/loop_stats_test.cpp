// Tests of the onboard loop's fixed-memory statistics (cpp/apps/loop_stats.hpp).
#include <gtest/gtest.h>

#include "common/loop_stats.hpp"

using quadpath::apps::DurationHistogram;

namespace {
constexpr double kFine = 0.1;   // bin width below 1 ms [us]
constexpr double kCoarse = 10;  // bin width from 1 ms to 100 ms [us]
constexpr double kRound = 1e-9;
// A percentile is reported as the upper edge of its bin: within [true value, true value + one bin].
::testing::AssertionResult InBin(double reported, double truth, double bin) {
  if (reported >= truth - kRound && reported <= truth + bin + kRound) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << reported << " not in [" << truth << ", " << truth + bin << "]";
}
}  // namespace

TEST(DurationHistogram, EmptyReportsZero) {
  const DurationHistogram h;
  EXPECT_EQ(h.count(), 0);
  EXPECT_EQ(h.percentile(0.5), 0.0);
  EXPECT_EQ(h.max(), 0.0);
}

TEST(DurationHistogram, PercentilesOfAUniformSampleAreWithinOneBin) {
  DurationHistogram h;
  for (int i = 1; i <= 1000; ++i) h.add(i * 0.5);  // 0.5 .. 500 us
  EXPECT_TRUE(InBin(h.percentile(0.50), 250.0, kFine));
  EXPECT_TRUE(InBin(h.percentile(0.99), 495.0, kFine));
  EXPECT_DOUBLE_EQ(h.max(), 500.0);
  EXPECT_NEAR(h.mean(), 250.25, 1e-9);
}

TEST(DurationHistogram, CoarseRangeAndOverflowKeepTheExactMaximum) {
  DurationHistogram h;
  for (int i = 0; i < 98; ++i) h.add(10.0);
  h.add(5000.0);
  h.add(250000.0);  // beyond 100 ms: overflow
  EXPECT_TRUE(InBin(h.percentile(0.5), 10.0, kFine));
  EXPECT_TRUE(InBin(h.percentile(0.99), 5000.0, kCoarse));
  EXPECT_DOUBLE_EQ(h.percentile(1.0), 250000.0);
  EXPECT_DOUBLE_EQ(h.max(), 250000.0);
}

TEST(DurationHistogram, NegativeAndNanCountAsZero) {
  DurationHistogram h;
  h.add(-5.0);
  h.add(std::numeric_limits<double>::quiet_NaN());
  EXPECT_EQ(h.count(), 2);
  EXPECT_LE(h.percentile(1.0), kFine);
}

TEST(DurationHistogram, PercentileNeverExceedsTheMaximum) {
  DurationHistogram h;
  h.add(3.04);
  EXPECT_DOUBLE_EQ(h.percentile(0.5), 3.04);
}
