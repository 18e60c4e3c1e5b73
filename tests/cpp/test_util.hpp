#pragma once
// Shared helpers of the C++ tests: reference paths and the property-test case count.
#include <cmath>
#include <cstdlib>

#include "quadpath/core/path.hpp"

namespace quadpath::test {

constexpr double kPi = 3.14159265358979323846;

/// Property-test cases; raise with QUADPATH_PROPERTY_CASES=N.
inline int property_cases(int fallback = 2000) {
  const char* env = std::getenv("QUADPATH_PROPERTY_CASES");
  return env != nullptr ? std::atoi(env) : fallback;
}

/// The paper's ellipse, a = 8 m, b = 4 m, z = 1 m (Section VI-A).
inline Path paper_ellipse(double spacing = 0.05) {
  return Path::from_sampler([](double t) { return Vector3d(8.0 * std::cos(t), 4.0 * std::sin(t), 1.0); }, 0.0,
                            2.0 * kPi, 4000, PathOptions{spacing, true});
}

/// The paper's hyperellipse, a = b = 6 m, n = 4, z = 1.8 m (Section VI-A).
inline Path paper_hyperellipse(double spacing = 0.05) {
  return Path::from_sampler(
      [](double t) {
        const double c = std::cos(t), s = std::sin(t);
        return Vector3d(6.0 * std::copysign(std::pow(std::abs(c), 0.5), c),
                        6.0 * std::copysign(std::pow(std::abs(s), 0.5), s), 1.8);
      },
      0.0, 2.0 * kPi, 4000, PathOptions{spacing, true});
}

/// Figure-eight (lemniscate of Gerono), crossing itself at the origin.
inline Path figure_eight(double spacing = 0.05) {
  return Path::from_sampler([](double t) { return Vector3d(6.0 * std::cos(t), 6.0 * std::sin(t) * std::cos(t), 1.5); },
                            0.0, 2.0 * kPi, 4000, PathOptions{spacing, true});
}

}  // namespace quadpath::test
