#pragma once
/// Fixed-memory timing statistics for the onboard loop: a histogram filled without allocation.
#include <cstdint>
#include <vector>

namespace quadpath::apps {

/// Histogram of durations with 1 us bins up to a range, plus an overflow bin and the exact maximum.
/// Built once (allocates); add() never allocates and costs O(1).
class DurationHistogram {
 public:
  /// `range_us` [us]: values above it land in the overflow bin (percentiles there report the maximum).
  explicit DurationHistogram(int range_us = 20000);
  /// Adds one duration [us]; negative values count as 0.
  void add(double us) noexcept;
  /// The q-quantile (q in [0, 1]) as the upper edge of its 1 us bin [us]; 0 when empty.
  [[nodiscard]] double percentile(double q) const noexcept;
  [[nodiscard]] double max() const noexcept { return max_; }
  [[nodiscard]] double mean() const noexcept { return count_ > 0 ? sum_ / static_cast<double>(count_) : 0.0; }
  [[nodiscard]] int64_t count() const noexcept { return count_; }

 private:
  std::vector<int64_t> bins_;  // bins_[i] counts [i, i+1) us; the last bin is the overflow
  int64_t count_{0};
  double sum_{0.0};
  double max_{0.0};
};

}  // namespace quadpath::apps
