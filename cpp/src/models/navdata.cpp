#include "quadpath/models/navdata.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "common/validation.hpp"

namespace quadpath {
namespace {

constexpr double kTimeEps = 1e-9;  // [s] a sample due within this of the step time is due now

// The shared checks (validation.hpp), bound to this struct's name.
constexpr const char* kOwner = "NavdataParams";
void require_non_negative(const char* field, double v) { detail::require_non_negative(kOwner, field, v); }

}  // namespace

void NavdataParams::validate() const {
  detail::require_positive(kOwner, "rate", rate, " [Hz]");
  detail::require_in(kOwner, "latency", latency, 0.0, 10.0, " [s]");
  require_non_negative("velocity_resolution", velocity_resolution);
  require_non_negative("velocity_noise_std", velocity_noise_std);
  require_non_negative("velocity_bias_std", velocity_bias_std);
  require_non_negative("velocity_scale_std", velocity_scale_std);
  require_non_negative("altitude_resolution", altitude_resolution);
  require_non_negative("altitude_noise_std", altitude_noise_std);
  require_non_negative("yaw_resolution", yaw_resolution);
  require_non_negative("yaw_noise_std", yaw_noise_std);
  require_non_negative("yaw_offset_std", yaw_offset_std);
  require_non_negative("yaw_drift_std", yaw_drift_std);
}

NavdataSensor::NavdataSensor(const NavdataParams& params) : params_(params), rng_(params.seed) {
  params_.validate();
  period_ = 1.0 / params_.rate;
  buffer_.resize(static_cast<std::size_t>(std::ceil(params_.latency * params_.rate)) + 2);
  reset(VehicleState{});
}

double NavdataSensor::quantise(double value, double resolution) const noexcept {
  return resolution > 0.0 ? std::round(value / resolution) * resolution : value;
}

NavdataSample NavdataSensor::measure(const VehicleState& truth) noexcept {
  NavdataSample s;
  s.sequence = next_sequence_++;
  s.time = truth.time;
  s.arrival = truth.time + params_.latency;
  // Always five draws per sample, whatever is switched on: a flight's noise does not depend on other settings.
  const double n_vx = normal_(rng_), n_vy = normal_(rng_), n_vz = normal_(rng_);
  const double n_alt = normal_(rng_), n_yaw = normal_(rng_);
  const double c = std::cos(truth.yaw), sn = std::sin(truth.yaw);
  const Vector3d& v = truth.velocity_world;
  const double vbx = c * v.x() + sn * v.y();
  const double vby = -sn * v.x() + c * v.y();
  const double k = 1.0 + scale_;
  const double sv = params_.velocity_noise_std;
  s.velocity_body.x() = quantise(k * vbx + bias_.x() + sv * n_vx, params_.velocity_resolution);
  s.velocity_body.y() = quantise(k * vby + bias_.y() + sv * n_vy, params_.velocity_resolution);
  s.velocity_body.z() = quantise(v.z() + sv * n_vz, params_.velocity_resolution);
  s.altitude = quantise(truth.position_world.z() + params_.altitude_noise_std * n_alt, params_.altitude_resolution);
  const double yaw = truth.yaw + yaw_offset_ + yaw_drift_ * (truth.time - start_time_) + params_.yaw_noise_std * n_yaw;
  s.yaw = wrap_angle(quantise(wrap_angle(yaw), params_.yaw_resolution));
  s.yaw_rate = quantise(truth.yaw_rate, params_.yaw_resolution);
  return s;
}

void NavdataSensor::reset(const VehicleState& truth) noexcept {
  rng_.seed(params_.seed);
  normal_.reset();
  bias_.x() = params_.velocity_bias_std * normal_(rng_);
  bias_.y() = params_.velocity_bias_std * normal_(rng_);
  scale_ = params_.velocity_scale_std * normal_(rng_);
  yaw_offset_ = params_.yaw_offset_std * normal_(rng_);
  yaw_drift_ = params_.yaw_drift_std * normal_(rng_);
  head_ = count_ = 0;
  next_sequence_ = 0;
  start_time_ = truth.time;
  latest_ = measure(truth);
  latest_.arrival = truth.time;
}

int NavdataSensor::update(const VehicleState& truth) noexcept {
  const double now = truth.time;
  const double due = start_time_ + static_cast<double>(next_sequence_) * period_;
  if (now + kTimeEps >= due) {
    // Skip samples that fell entirely between two steps (rate above the step rate): one sample per step.
    const long k = static_cast<long>(std::floor((now + kTimeEps - start_time_) / period_));
    if (k > next_sequence_) next_sequence_ = k;
    const NavdataSample s = measure(truth);
    if (count_ == buffer_.size()) {  // cannot happen with the sizing in the constructor; drop the oldest
      head_ = (head_ + 1) % buffer_.size();
      --count_;
    }
    buffer_[(head_ + count_) % buffer_.size()] = s;
    ++count_;
  }
  int delivered = 0;
  while (count_ > 0 && buffer_[head_].arrival <= now + kTimeEps) {
    latest_ = buffer_[head_];
    head_ = (head_ + 1) % buffer_.size();
    --count_;
    ++delivered;
  }
  return delivered;
}

}  // namespace quadpath
