#include "common/loop_stats.hpp"

#include <algorithm>
#include <cmath>

#include "common/json_writer.hpp"

namespace quadpath::apps {

DurationHistogram::DurationHistogram() : bins_(static_cast<std::size_t>(kFineBins + kCoarseBins + 1), 0) {}

void DurationHistogram::add(double us) noexcept {
  if (!(us > 0.0)) us = 0.0;  // also maps NaN to 0
  std::size_t bin;
  if (us < 1000.0) {
    bin = std::min(static_cast<std::size_t>(us * 10.0), static_cast<std::size_t>(kFineBins - 1));
  } else if (us < 100000.0) {
    bin = static_cast<std::size_t>(kFineBins) +
          std::min(static_cast<std::size_t>((us - 1000.0) / 10.0), static_cast<std::size_t>(kCoarseBins - 1));
  } else {
    bin = bins_.size() - 1;
  }
  ++bins_[bin];
  ++count_;
  sum_ += us;
  max_ = std::max(max_, us);
}

double DurationHistogram::percentile(double q) const noexcept {
  if (count_ == 0) return 0.0;
  q = std::clamp(q, 0.0, 1.0);
  const int64_t rank = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(q * static_cast<double>(count_))));
  int64_t seen = 0;
  for (std::size_t i = 0; i < bins_.size(); ++i) {
    seen += bins_[i];
    if (seen >= rank) {
      if (i == bins_.size() - 1) return max_;
      const double upper = i < static_cast<std::size_t>(kFineBins)
                               ? static_cast<double>(i + 1) * 0.1
                               : 1000.0 + static_cast<double>(i - static_cast<std::size_t>(kFineBins) + 1) * 10.0;
      return std::min(upper, max_);
    }
  }
  return max_;
}

void write_summary(JsonWriter& js, const char* key, const DurationHistogram& h) {
  js.begin(key)
      .field("p50", h.percentile(0.5))
      .field("p99", h.percentile(0.99))
      .field("max", h.max())
      .field("mean", h.mean())
      .field("count", h.count())
      .end();
}

}  // namespace quadpath::apps
