#include "quadpath/core/speed_profile.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "quadpath/core/text_excerpt.hpp"
#include "common/validation.hpp"

namespace quadpath {
namespace {

std::string trim(const std::string& t) {
  std::size_t a = 0, b = t.size();
  while (a < b && std::isspace(static_cast<unsigned char>(t[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(t[b - 1]))) --b;
  return t.substr(a, b - a);
}

std::vector<std::string> split_commas(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream is(line);
  while (std::getline(is, cell, ',')) out.push_back(trim(cell));
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

bool parse_number(const std::string& cell, double& v) {
  if (cell.empty()) return false;
  char* end = nullptr;
  v = std::strtod(cell.c_str(), &end);
  return end != nullptr && *end == '\0';
}

std::string lower(std::string t) {
  for (char& c : t) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return t;
}

}  // namespace

void SpeedProfileParams::validate() const {
  const char* o = "SpeedProfileParams";
  detail::require_positive(o, "vmax", vmax, " [m/s]");
  detail::require_non_negative(o, "ksc", ksc);
  detail::require_non_negative(o, "kc", kc, " [m]");
  detail::require_at_least(o, "lookahead_points", lookahead_points, 0);
  detail::require_non_negative(o, "limit_deceleration", limit_deceleration, " [m/s^2] (0 = a step at the limit)");
  if (table_s.size() != table_speed.size()) {
    detail::invalid_field(o, "table_speed", "as long as table_s (" + std::to_string(table_s.size()) + " knots); its size is",
                          static_cast<double>(table_speed.size()));
  }
  if (mode == SpeedMode::Table && table_s.empty()) {
    detail::invalid_field(o, "table_s", "non-empty in SpeedMode::Table; its size is", 0.0);
  }
  for (std::size_t i = 0; i < table_s.size(); ++i) {
    const std::string at = "[" + std::to_string(i) + "]";
    detail::require_finite(o, "table_s" + at, table_s[i], " [m]");
    if (i > 0 && !(table_s[i] > table_s[i - 1])) {
      detail::invalid_field(o, "table_s" + at, "greater than table_s[" + std::to_string(i - 1) + "] (strictly increasing) [m]",
                            table_s[i]);
    }
    detail::require_positive(o, "table_speed" + at, table_speed[i], " [m/s]");
  }
}

SpeedProfileParams SpeedProfileParams::table(std::vector<double> s, std::vector<double> speed) {
  SpeedProfileParams p;
  p.mode = SpeedMode::Table;
  p.table_s = std::move(s);
  p.table_speed = std::move(speed);
  p.validate();
  return p;
}

double interpolate_speed_table(const std::vector<double>& ts, const std::vector<double>& tv, double s) noexcept {
  const std::size_t n = std::min(ts.size(), tv.size());
  if (n == 0) return std::numeric_limits<double>::quiet_NaN();
  if (!(s > ts.front())) return tv.front();
  if (!(s < ts[n - 1])) return tv[n - 1];
  const auto it = std::upper_bound(ts.begin(), ts.begin() + static_cast<std::ptrdiff_t>(n), s);
  const std::size_t j = static_cast<std::size_t>(it - ts.begin());  // ts[j-1] <= s < ts[j]
  const double f = (s - ts[j - 1]) / (ts[j] - ts[j - 1]);
  return tv[j - 1] + f * (tv[j] - tv[j - 1]);
}

double slowest_speed(const SpeedProfileParams& p) noexcept {
  switch (p.mode) {
    case SpeedMode::Constant: return p.vmax;
    case SpeedMode::Curvature: return p.vmax / (1.0 + p.ksc);
    case SpeedMode::Table:
      return p.table_speed.empty() ? 0.0 : *std::min_element(p.table_speed.begin(), p.table_speed.end());
  }
  return p.vmax;
}

SpeedTable parse_speed_table_csv(const std::string& text, const std::string& source, std::size_t max_rows) {
  SpeedTable t;
  std::string raw;
  std::size_t pos = 0;
  int line_no = 0;
  int col_s = 0, col_v = 1;
  bool first_content = true;
  auto fail = [&](const std::string& why) {
    throw std::invalid_argument(source + ":" + std::to_string(line_no) + ": " + why);
  };
  // Line by line over the text, each line's length checked before it is copied (a 60 MB line is refused with
  // its first bytes quoted, issue 21).
  while (pos < text.size()) {
    const std::size_t nl = text.find('\n', pos);
    const std::size_t length = (nl == std::string::npos ? text.size() : nl) - pos;
    ++line_no;
    if (length > kMaxLineBytes) {
      fail("longer than " + std::to_string(kMaxLineBytes) + " bytes: '" +
           excerpt(std::string_view(text).substr(pos, length)) + "'");
    }
    raw.assign(text, pos, length);
    pos = nl == std::string::npos ? text.size() : nl + 1;
    if (!raw.empty() && raw.back() == '\r') raw.pop_back();
    const std::string line = trim(raw);
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string> cells = split_commas(line);
    if (first_content) {
      first_content = false;
      double probe = 0.0;
      if (!parse_number(cells[0], probe)) {  // a header naming the columns
        col_s = col_v = -1;
        for (std::size_t c = 0; c < cells.size(); ++c) {
          const std::string name = lower(cells[c]);
          if (name == "s") col_s = static_cast<int>(c);
          if (name == "v" || name == "speed") col_v = static_cast<int>(c);
        }
        if (col_s < 0 || col_v < 0) fail("the header must name the columns s and v (or speed), got '" + excerpt(line) + "'");
        continue;
      }
    }
    const int need = std::max(col_s, col_v) + 1;
    if (static_cast<int>(cells.size()) < need) {
      fail("expected at least " + std::to_string(need) + " columns, got " + std::to_string(cells.size()));
    }
    double s = 0.0, v = 0.0;
    if (!parse_number(cells[static_cast<std::size_t>(col_s)], s) || !std::isfinite(s)) {
      fail("s must be a finite number [m], got '" + excerpt(cells[static_cast<std::size_t>(col_s)]) + "'");
    }
    if (!parse_number(cells[static_cast<std::size_t>(col_v)], v) || !std::isfinite(v) || !(v > 0.0)) {
      fail("v must be a finite number > 0 [m/s], got '" + excerpt(cells[static_cast<std::size_t>(col_v)]) + "'");
    }
    if (!t.s.empty() && !(s > t.s.back())) {
      std::ostringstream os;
      os.precision(17);
      os << "s must increase strictly, got " << s << " after " << t.s.back();
      fail(os.str());
    }
    if (t.s.size() >= max_rows) fail("more than " + std::to_string(max_rows) + " rows");
    t.s.push_back(s);
    t.speed.push_back(v);
  }
  if (t.s.empty()) throw std::invalid_argument(source + ": no rows (expected lines s,v [m, m/s])");
  return t;
}

std::string format_speed_table_csv(const std::vector<double>& s, const std::vector<double>& speed,
                                   const std::vector<std::string>& comments) {
  if (s.size() != speed.size()) {
    throw std::invalid_argument("format_speed_table_csv: " + std::to_string(s.size()) + " arc lengths but " +
                                std::to_string(speed.size()) + " speeds");
  }
  std::string out;
  for (const std::string& c : comments) out += "# " + c + "\n";
  out += "s,v\n";
  char buf[64];
  for (std::size_t i = 0; i < s.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%.17g,%.17g\n", s[i], speed[i]);
    out += buf;
  }
  return out;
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
  const Eigen::VectorXd& arc = path.arc_length();
  for (int i = 0; i < n; ++i) {
    switch (params.mode) {
      case SpeedMode::Constant: table_[i] = params.vmax; break;
      case SpeedMode::Curvature: table_[i] = speed_from_curvature(g[i], params.vmax, params.ksc, params.kc); break;
      case SpeedMode::Table: table_[i] = interpolate_speed_table(params.table_s, params.table_speed, arc[i]); break;
    }
  }
  if (path.has_speed_limit()) {
    const Eigen::VectorXd& limit = path.speed_limit();
    const double a = params.limit_deceleration;
    if (a > 0.0) {
      // cap_i = min over j >= i of sqrt(limit_j^2 + 2 a (s_j - s_i)): one backward pass (on a closed path two laps,
      // so a low limit just after the seam reaches back across it).
      Eigen::VectorXd cap2 = limit.array().square();
      auto segment = [&](int i) { return i + 1 < n ? arc[i + 1] - arc[i] : path.length() - arc[n - 1]; };
      const int last = path.closed() ? 2 * n - 1 : n - 1;
      for (int k = last - 1; k >= 0; --k) {
        const int i = k % n, j = (k + 1) % n;
        cap2[i] = std::min(cap2[i], cap2[j] + 2.0 * a * segment(i));
      }
      for (int i = 0; i < n; ++i) table_[i] = std::min(table_[i], std::sqrt(cap2[i]));
    } else {
      for (int i = 0; i < n; ++i) table_[i] = std::min(table_[i], limit[i]);
    }
  }
  arc_ = arc;
  tail_time_ = Eigen::VectorXd::Zero(n);
  for (int i = n - 2; i >= 0; --i) {  // the trapezoid of 1 / V_d is not the segment's time: V_d is linear in s
    const double v0 = table_[i], v1 = table_[i + 1], ds = arc[i + 1] - arc[i];
    const double dt = std::abs(v1 - v0) > 1e-9 * v0 ? ds * std::log(v1 / v0) / (v1 - v0) : ds / v0;
    tail_time_[i] = tail_time_[i + 1] + dt;
  }
}

double SpeedProfile::time_to_end(double s) const noexcept {
  if (!std::isfinite(s)) return std::numeric_limits<double>::quiet_NaN();
  if (closed_) return std::numeric_limits<double>::infinity();
  const Eigen::Index n = arc_.size();
  if (n < 2 || s >= arc_[n - 1]) return 0.0;
  if (s <= arc_[0]) s = arc_[0];
  const double* first = arc_.data();
  const auto i = static_cast<Eigen::Index>(std::upper_bound(first, first + n, s) - first) - 1;  // arc_[i] <= s
  const double ds_seg = arc_[i + 1] - arc_[i];
  const double v0 = table_[i], v1 = table_[i + 1];
  const double vs = v0 + (ds_seg > 0.0 ? (s - arc_[i]) / ds_seg : 0.0) * (v1 - v0);  // V_d at s
  const double ds = arc_[i + 1] - s;
  const double dt = std::abs(v1 - vs) > 1e-9 * vs ? ds * std::log(v1 / vs) / (v1 - vs) : ds / vs;
  return tail_time_[i + 1] + dt;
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

double SpeedProfile::min_speed() const noexcept { return slowest_speed(params_); }

double SpeedProfile::max_speed() const noexcept {
  if (params_.mode != SpeedMode::Table) return params_.vmax;
  return *std::max_element(params_.table_speed.begin(), params_.table_speed.end());
}

}  // namespace quadpath
