#include "path_spec.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <algorithm>
#include <cctype>
#include <map>
#include <sstream>

#include "app_util.hpp"
#include "files.hpp"

namespace quadpath::apps {
namespace {

constexpr double kTwoPi = 6.283185307179586;
constexpr int kSamplerPoints = 4000;

// "name:a=1,b=2" -> name and the parameters; unknown keys are rejected against `allowed`.
std::map<std::string, double> parse_params(const std::string& name, const std::string& params,
                                           const std::map<std::string, double>& defaults) {
  std::map<std::string, double> values = defaults;
  std::stringstream ss(params);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    const auto eq = item.find('=');
    if (eq == std::string::npos) throw UsageError("path '" + name + "': expected key=value, got '" + item + "'");
    const std::string key = item.substr(0, eq);
    if (defaults.count(key) == 0) {
      std::string known;
      for (const auto& kv : defaults) known += (known.empty() ? "" : ", ") + kv.first;
      throw UsageError("path '" + name + "': unknown parameter '" + key + "' (known: " + known + ")");
    }
    values[key] = parse_double(item.substr(eq + 1), "path '" + name + "' parameter " + key);
  }
  return values;
}

double signed_pow(double v, double e) { return std::copysign(std::pow(std::fabs(v), e), v); }

}  // namespace

const char* builtin_path_help() noexcept {
  return "ellipse[:a=8,b=4,z=1] | hyperellipse[:a=6,b=6,n=4,z=1.8] | line[:length=500,z=1] | "
         "lemniscate[:a=6,z=1.5] | helix[:radius=3,pitch=1,turns=3,z0=1] | csv:FILE | FILE";
}

Waypoints read_path_csv(const std::string& file) {
  std::istringstream in(read_user_file(file, kMaxPathFileBytes, "path file"));  // a regular file of bounded size
  std::vector<std::vector<double>> rows;
  std::vector<std::string> names;  // column names from the header, else x, y, z[, yaw]
  Waypoints w;
  std::string line;
  int line_no = 0;
  bool first_row = true;
  while (std::getline(in, line)) {
    ++line_no;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos) continue;
    if (line[first] == '#') {
      std::string c = line.substr(first + 1);
      c.erase(0, c.find_first_not_of(" \t"));
      c.erase(c.find_last_not_of(" \t\r") + 1);
      if (c == "closed" || c == "Closed" || c == "CLOSED") w.closed = true;
      continue;
    }
    std::vector<std::string> tokens;
    std::stringstream ss(line);
    std::string tok;
    while (std::getline(ss, tok, ',')) {
      tok.erase(0, tok.find_first_not_of(" \t\r"));
      tok.erase(tok.find_last_not_of(" \t\r") + 1);
      tokens.push_back(tok);
    }
    std::vector<double> row;
    bool numeric = true;
    for (const auto& t : tokens) {
      char* end = nullptr;
      const double v = std::strtod(t.c_str(), &end);
      if (t.empty() || end == t.c_str() || *end != '\0') {
        numeric = false;
        break;
      }
      row.push_back(v);
    }
    const std::string where = "path file '" + file + "' line " + std::to_string(line_no) + ": ";
    if (!numeric) {
      if (!first_row) throw UsageError(where + "not numeric: '" + line + "'");
      for (auto t : tokens) {
        for (char& ch : t) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
        names.push_back(t);
      }
      first_row = false;
      continue;
    }
    if (first_row) {
      if (row.size() != 3 && row.size() != 4) {
        throw UsageError(where + "expected 3 (x,y,z) or 4 (x,y,z,yaw) columns, got " + std::to_string(row.size()));
      }
      names = {"x", "y", "z"};
      if (row.size() == 4) names.push_back("yaw");
      first_row = false;
    }
    if (row.size() != names.size()) {
      throw UsageError(where + std::to_string(row.size()) + " fields, expected " + std::to_string(names.size()));
    }
    for (double v : row) {
      if (!std::isfinite(v)) throw UsageError(where + "NaN or inf");
    }
    rows.push_back(row);
  }
  auto column = [&](const std::string& n) {
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (names[i] == n) return static_cast<int>(i);
    }
    return -1;
  };
  const int cx = column("x"), cy = column("y"), cz = column("z"), cyaw = column("yaw");
  for (const char* need : {"x", "y", "z"}) {
    if (column(need) < 0) throw UsageError("path file '" + file + "': missing column '" + need + "'");
  }
  if (rows.size() < 2) throw UsageError("path file '" + file + "': needs at least 2 points, found " + std::to_string(rows.size()));
  w.xyz.resize(static_cast<Eigen::Index>(rows.size()), 3);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    w.xyz(r, 0) = rows[i][static_cast<std::size_t>(cx)];
    w.xyz(r, 1) = rows[i][static_cast<std::size_t>(cy)];
    w.xyz(r, 2) = rows[i][static_cast<std::size_t>(cz)];
    if (cyaw >= 0) w.yaw.push_back(rows[i][static_cast<std::size_t>(cyaw)]);
  }
  return w;
}

Path make_path(const std::string& spec, double spacing, int closed_csv) {
  const auto colon = spec.find(':');
  const std::string name = spec.substr(0, colon);
  const std::string params = colon == std::string::npos ? std::string() : spec.substr(colon + 1);
  PathOptions options;
  options.spacing = spacing;
  if (name == "csv" || (colon == std::string::npos && (spec.find('/') != std::string::npos || spec.find('.') != std::string::npos))) {
    const std::string file = name == "csv" ? params : spec;
    if (file.empty()) throw UsageError("path 'csv:' needs a file name");
    const Waypoints w = read_path_csv(file);
    options.closed = closed_csv < 0 ? w.closed : closed_csv > 0;
    return Path(w.xyz, options, w.yaw);
  }
  options.closed = true;
  if (name == "ellipse") {
    const auto p = parse_params(name, params, {{"a", 8.0}, {"b", 4.0}, {"z", 1.0}});
    const double a = p.at("a"), b = p.at("b"), z = p.at("z");
    return Path::from_sampler([=](double t) { return Vector3d(a * std::cos(t), b * std::sin(t), z); }, 0.0, kTwoPi,
                              kSamplerPoints, options);
  }
  if (name == "hyperellipse") {
    const auto p = parse_params(name, params, {{"a", 6.0}, {"b", 6.0}, {"n", 4.0}, {"z", 1.8}});
    const double a = p.at("a"), b = p.at("b"), n = p.at("n"), z = p.at("z");
    if (!(n > 0.0)) throw UsageError("path 'hyperellipse': n must be > 0, got " + std::to_string(n));
    return Path::from_sampler(
        [=](double t) { return Vector3d(a * signed_pow(std::cos(t), 2.0 / n), b * signed_pow(std::sin(t), 2.0 / n), z); }, 0.0,
        kTwoPi, kSamplerPoints, options);
  }
  if (name == "lemniscate") {
    const auto p = parse_params(name, params, {{"a", 6.0}, {"z", 1.5}});
    const double a = p.at("a"), z = p.at("z");
    return Path::from_sampler([=](double t) { return Vector3d(a * std::cos(t), a * std::sin(t) * std::cos(t), z); }, 0.0,
                              kTwoPi, kSamplerPoints, options);
  }
  if (name == "helix") {
    const auto p = parse_params(name, params, {{"radius", 3.0}, {"pitch", 1.0}, {"turns", 3.0}, {"z0", 1.0}});
    const double r = p.at("radius"), pitch = p.at("pitch"), turns = p.at("turns"), z0 = p.at("z0");
    if (!(r > 0.0 && turns > 0.0)) throw UsageError("path 'helix': radius and turns must be > 0");
    options.closed = false;
    const int samples = std::max(2, static_cast<int>(400 * turns));
    // from_sampler spreads t over [t0, t1] inclusive on an open path.
    return Path::from_sampler(
        [=](double t) { return Vector3d(r * std::cos(t), r * std::sin(t), z0 + pitch * t / kTwoPi); }, 0.0, kTwoPi * turns,
        samples, options);
  }
  if (name == "line") {
    const auto p = parse_params(name, params, {{"length", 500.0}, {"z", 1.0}});
    options.closed = false;
    Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> xyz(2, 3);
    xyz << 0.0, 0.0, p.at("z"), p.at("length"), 0.0, p.at("z");
    return Path(xyz, options);
  }
  throw UsageError("unknown path '" + spec + "' (expected " + builtin_path_help() + ")");
}

}  // namespace quadpath::apps
