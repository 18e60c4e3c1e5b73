#pragma once
/// Fixed-memory timing statistics for the onboard loop: a histogram filled without allocation.
#include <cstdint>
#include <vector>

namespace quadpath::apps {

class JsonWriter;

/// Histogram of durations: 0.1 us bins below 1 ms, 10 us bins from 1 ms to 100 ms, an overflow bin, and
/// the exact maximum. Built once (allocates); add() never allocates and costs O(1).
class DurationHistogram {
 public:
  DurationHistogram();
  /// Adds one duration [us]; negative values count as 0.
  void add(double us) noexcept;
  /// The q-quantile (q in [0, 1]) as the upper edge of its bin (never above the maximum) [us]; 0 when empty.
  [[nodiscard]] double percentile(double q) const noexcept;
  [[nodiscard]] double max() const noexcept { return max_; }
  [[nodiscard]] double mean() const noexcept { return count_ > 0 ? sum_ / static_cast<double>(count_) : 0.0; }
  [[nodiscard]] int64_t count() const noexcept { return count_; }

 private:
  static constexpr int kFineBins = 10000;    // [0, 1000) us in 0.1 us steps
  static constexpr int kCoarseBins = 9900;   // [1000, 100000) us in 10 us steps
  std::vector<int64_t> bins_;  // fine, coarse, then one overflow bin
  int64_t count_{0};
  double sum_{0.0};
  double max_{0.0};
};

/// Writes `h` under `key` as {"p50", "p99", "max", "mean", "count"} [us].
void write_summary(JsonWriter& js, const char* key, const DurationHistogram& h);

}  // namespace quadpath::apps
