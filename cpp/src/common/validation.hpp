#pragma once
// Internal to the core (not installed): the checks every config struct's validate() is made of, so each message
// reads the same: std::invalid_argument("<Struct>.<field> must be <requirement>, got <value>").
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace quadpath::detail {

/// Throws std::invalid_argument "<owner>.<field> must be <requirement>, got <value>".
[[noreturn]] inline void invalid_field(const std::string& owner, const std::string& field,
                                       const std::string& requirement, double value) {
  std::ostringstream os;
  os << owner << "." << field << " must be " << requirement << ", got " << value;
  throw std::invalid_argument(os.str());
}

/// invalid_field() unless `ok`.
inline void require(bool ok, const std::string& owner, const std::string& field, const std::string& requirement,
                    double value) {
  if (!ok) invalid_field(owner, field, requirement, value);
}

/// Finite (any sign).
inline void require_finite(const std::string& owner, const std::string& field, double v, const char* unit = "") {
  require(std::isfinite(v), owner, field, std::string("finite") + unit, v);
}

/// Finite and > 0.
inline void require_positive(const std::string& owner, const std::string& field, double v, const char* unit = "") {
  require(std::isfinite(v) && v > 0.0, owner, field, std::string("finite and > 0") + unit, v);
}

/// Finite and >= 0.
inline void require_non_negative(const std::string& owner, const std::string& field, double v,
                                 const char* unit = "") {
  require(std::isfinite(v) && v >= 0.0, owner, field, std::string("finite and >= 0") + unit, v);
}

/// > 0, +inf allowed (inf = no limit); NaN refused.
inline void require_positive_or_inf(const std::string& owner, const std::string& field, double v,
                                    const char* unit = "") {
  require(!std::isnan(v) && v > 0.0, owner, field, std::string("> 0") + unit + " (inf = no limit)", v);
}

/// Finite and in the closed interval [lo, hi].
inline void require_in(const std::string& owner, const std::string& field, double v, double lo, double hi,
                       const char* unit = "") {
  if (!(std::isfinite(v) && v >= lo && v <= hi)) {
    std::ostringstream req;
    req << "in [" << lo << ", " << hi << "]" << unit;
    invalid_field(owner, field, req.str(), v);
  }
}

/// An integer >= lo.
inline void require_at_least(const std::string& owner, const std::string& field, long long v, long long lo) {
  require(v >= lo, owner, field, ">= " + std::to_string(lo), static_cast<double>(v));
}

}  // namespace quadpath::detail
