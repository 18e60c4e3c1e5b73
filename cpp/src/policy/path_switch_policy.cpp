#include "quadpath/policy/path_switch_policy.hpp"

#include <cmath>

#include "common/validation.hpp"

namespace quadpath {

const char* to_string(PathRefusal r) noexcept {
  switch (r) {
    case PathRefusal::None: return "none";
    case PathRefusal::Undecodable: return "undecodable";
    case PathRefusal::TooLarge: return "too large";
    case PathRefusal::Invalid: return "invalid";
  }
  return "unknown";
}

void PathSwitchConfig::validate() const {
  detail::require_in("PathSwitchConfig", "min_interval", min_interval, 0.0, 3600.0, " [s]");
}

PathSwitchPolicy::PathSwitchPolicy(const PathSwitchConfig& config)
    : config_((config.validate(), config)), interval_ns_(std::llround(config.min_interval * 1e9)) {}

void PathSwitchPolicy::on_received() noexcept { ++counters_.received; }

void PathSwitchPolicy::on_refused(PathRefusal reason, const PolicyTime&) noexcept {
  if (reason == PathRefusal::None) return;  // not a refusal
  const auto k = static_cast<std::size_t>(reason);
  if (k >= counters_.refused_by.size()) return;
  ++counters_.refused;
  ++counters_.refused_by[k];
  counters_.last_refusal = reason;
  refusal_unannounced_ = true;
}

void PathSwitchPolicy::on_staged() noexcept {
  if (waiting_) ++counters_.superseded;
  waiting_ = true;
}

bool PathSwitchPolicy::build_due(const PolicyTime& now) noexcept {
  if (!waiting_ || building_) return false;
  if (built_once_ && now.monotonic_ns - last_build_ns_ < interval_ns_) return false;
  waiting_ = false;
  building_ = true;
  built_once_ = true;
  last_build_ns_ = now.monotonic_ns;
  ++counters_.builds;
  return true;
}

void PathSwitchPolicy::on_built(PathRefusal outcome, const PolicyTime& now) noexcept {
  if (!building_) return;  // no build outstanding: nothing to end
  building_ = false;
  if (outcome != PathRefusal::None) {
    on_refused(outcome, now);
    return;
  }
  ++counters_.switches;
  last_switch_ns_ = now.monotonic_ns;
  switch_unannounced_ = true;
}

bool PathSwitchPolicy::announce_due(const PolicyTime& now) noexcept {
  const bool refusal_may =
      refusal_unannounced_ && (!announced_once_ || now.monotonic_ns - last_announce_ns_ >= interval_ns_);
  if (!switch_unannounced_ && !refusal_may) return false;
  switch_unannounced_ = refusal_unannounced_ = false;  // one status message carries every count
  announced_once_ = true;
  last_announce_ns_ = now.monotonic_ns;
  return true;
}

}  // namespace quadpath
