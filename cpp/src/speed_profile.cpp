#include "quadpath/speed_profile.hpp"

#include <algorithm>
#include <cmath>
#include <deque>

#include "validation.hpp"

namespace quadpath {

void SpeedProfileParams::validate() const {
  const char* o = "SpeedProfileParams";
  detail::require_positive(o, "vmax", vmax, " [m/s]");
  detail::require_non_negative(o, "ksc", ksc);
  detail::require_non_negative(o, "kc", kc, " [m]");
  detail::require_at_least(o, "lookahead_points", lookahead_points, 0);
}

double speed_from_curvature(double curvature, double vmax, double ksc, double kc) noexcept {
  return vmax / (1.0 + ksc * std::tanh(kc * std::abs(curvature)));
}

SpeedProfile::SpeedProfile(const Path& path, const SpeedProfileParams& params)
    : params_(params), closed_(path.closed()) {
  params.validate();
  const int n = path.size();
  const int look = params.lookahead_points;
  table_.resize(n);
  const Eigen::VectorXd& gamma = path.curvature();
  // |Gamma| eq. (22) uses at point i: Gamma(i + N), or the largest over i..i+N (a sliding maximum, O(n + N)).
  Eigen::VectorXd g(n);
  if (params.lookahead_window && look > 0) {
    std::deque<int> window;  // indices j (unwrapped) of decreasing |Gamma(j)|
    auto value = [&](int j) { return std::abs(gamma[path.wrap_index(j)]); };
    for (int j = 0; j < n + look; ++j) {
      while (!window.empty() && value(window.back()) <= value(j)) window.pop_back();
      window.push_back(j);
      const int i = j - look;
      if (i < 0) continue;
      while (window.front() < i) window.pop_front();
      g[i] = value(window.front());
    }
  } else {
    for (int i = 0; i < n; ++i) g[i] = gamma[path.wrap_index(i + look)];
  }
  for (int i = 0; i < n; ++i) {
    table_[i] = params.mode == SpeedMode::Constant ? params.vmax
                                                   : speed_from_curvature(g[i], params.vmax, params.ksc, params.kc);
    if (path.has_speed_limit()) table_[i] = std::min(table_[i], path.speed_limit()[i]);
  }
}

double SpeedProfile::at_index(int i) const noexcept {
  const int n = static_cast<int>(table_.size());
  if (closed_) {
    i %= n;
    if (i < 0) i += n;
  } else {
    i = i < 0 ? 0 : (i >= n ? n - 1 : i);
  }
  return table_[i];
}

double SpeedProfile::at(const PathPoint& p) const noexcept {
  const double a = at_index(p.index);
  const double b = at_index(p.index + 1);
  return a + p.fraction * (b - a);
}

double SpeedProfile::min_speed() const noexcept {
  return params_.mode == SpeedMode::Constant ? params_.vmax : params_.vmax / (1.0 + params_.ksc);
}

}  // namespace quadpath
