#include "loop_stats.hpp"

#include <algorithm>
#include <cmath>

namespace quadpath::apps {

DurationHistogram::DurationHistogram(int range_us) : bins_(static_cast<std::size_t>(std::max(range_us, 1)) + 1, 0) {}

void DurationHistogram::add(double us) noexcept {
  if (!(us > 0.0)) us = 0.0;  // also maps NaN to 0
  const auto last = static_cast<double>(bins_.size() - 1);
  const std::size_t bin = us >= last ? bins_.size() - 1 : static_cast<std::size_t>(us);
  ++bins_[bin];
  ++count_;
  sum_ += us;
  max_ = std::max(max_, us);
}

double DurationHistogram::percentile(double q) const noexcept {
  if (count_ == 0) return 0.0;
  q = std::clamp(q, 0.0, 1.0);
  const auto rank = static_cast<int64_t>(std::ceil(q * static_cast<double>(count_)));
  int64_t seen = 0;
  for (std::size_t i = 0; i < bins_.size(); ++i) {
    seen += bins_[i];
    if (seen >= std::max<int64_t>(rank, 1)) {
      if (i == bins_.size() - 1) return max_;
      return std::min(static_cast<double>(i + 1), max_);
    }
  }
  return max_;
}

}  // namespace quadpath::apps
