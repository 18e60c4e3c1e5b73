#include "quadpath/speed_profile.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace quadpath {
namespace {

void require(bool ok, const std::string& field, double value, const char* rule) {
  if (!ok)
    throw std::invalid_argument("SpeedProfileParams." + field + " " + rule + ", got " + std::to_string(value));
}

}  // namespace

double speed_from_curvature(double curvature, double vmax, double ksc, double kc) noexcept {
  return vmax / (1.0 + ksc * std::tanh(kc * std::abs(curvature)));
}

SpeedProfile::SpeedProfile(const Path& path, const SpeedProfileParams& params)
    : params_(params), closed_(path.closed()) {
  require(std::isfinite(params.vmax) && params.vmax > 0.0, "vmax", params.vmax, "must be positive and finite [m/s]");
  require(std::isfinite(params.ksc) && params.ksc >= 0.0, "ksc", params.ksc, "must be >= 0 and finite");
  require(std::isfinite(params.kc) && params.kc >= 0.0, "kc", params.kc, "must be >= 0 and finite");
  require(params.lookahead_points >= 0, "lookahead_points", params.lookahead_points, "must be >= 0");
  const int n = path.size();
  table_.resize(n);
  const Eigen::VectorXd& gamma = path.curvature();
  for (int i = 0; i < n; ++i) {
    table_[i] = params.mode == SpeedMode::Constant
                    ? params.vmax
                    : speed_from_curvature(gamma[path.wrap_index(i + params.lookahead_points)], params.vmax,
                                           params.ksc, params.kc);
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
