#include "path_spec.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include "app_util.hpp"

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
  return "ellipse[:a=8,b=4,z=1] | hyperellipse[:a=6,b=6,n=4,z=1.8] | line[:length=10,z=1] | "
         "lemniscate[:a=4,z=1] | csv:FILE | FILE";
}

Waypoints read_path_csv(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw UsageError("cannot read path file '" + file + "': " + std::strerror(errno));
  std::vector<std::vector<double>> rows;
  std::string line;
  int line_no = 0;
  bool header_allowed = true;
  std::size_t columns = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    for (char& c : line) {
      if (c == ',' || c == ';' || c == '\t' || c == '\r') c = ' ';
    }
    std::stringstream ss(line);
    std::vector<std::string> tokens;
    std::string tok;
    while (ss >> tok) tokens.push_back(tok);
    if (tokens.empty()) continue;
    std::vector<double> row;
    bool numeric = true;
    for (const auto& t : tokens) {
      char* end = nullptr;
      const double v = std::strtod(t.c_str(), &end);
      if (end == t.c_str() || *end != '\0') {
        numeric = false;
        break;
      }
      row.push_back(v);
    }
    if (!numeric) {
      if (header_allowed) {
        header_allowed = false;
        continue;
      }
      throw UsageError("path file '" + file + "' line " + std::to_string(line_no) + ": not a number in '" + line + "'");
    }
    header_allowed = false;
    if (row.size() != 3 && row.size() != 4) {
      throw UsageError("path file '" + file + "' line " + std::to_string(line_no) + ": expected 3 (x,y,z) or 4 (x,y,z,yaw) columns, got " +
                       std::to_string(row.size()));
    }
    if (columns == 0) columns = row.size();
    if (row.size() != columns) {
      throw UsageError("path file '" + file + "' line " + std::to_string(line_no) + ": " + std::to_string(row.size()) +
                       " columns where earlier rows have " + std::to_string(columns));
    }
    for (double v : row) {
      if (!std::isfinite(v)) throw UsageError("path file '" + file + "' line " + std::to_string(line_no) + ": NaN or inf");
    }
    rows.push_back(row);
  }
  if (rows.size() < 2) throw UsageError("path file '" + file + "': needs at least 2 points, found " + std::to_string(rows.size()));
  Waypoints w;
  w.xyz.resize(static_cast<Eigen::Index>(rows.size()), 3);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    for (int j = 0; j < 3; ++j) w.xyz(static_cast<Eigen::Index>(i), j) = rows[i][static_cast<std::size_t>(j)];
    if (columns == 4) w.yaw.push_back(rows[i][3]);
  }
  return w;
}

Path make_path(const std::string& spec, double spacing, bool closed_csv) {
  const auto colon = spec.find(':');
  const std::string name = spec.substr(0, colon);
  const std::string params = colon == std::string::npos ? std::string() : spec.substr(colon + 1);
  PathOptions options;
  options.spacing = spacing;
  if (name == "csv" || (colon == std::string::npos && (spec.find('/') != std::string::npos || spec.find('.') != std::string::npos))) {
    const std::string file = name == "csv" ? params : spec;
    if (file.empty()) throw UsageError("path 'csv:' needs a file name");
    const Waypoints w = read_path_csv(file);
    options.closed = closed_csv;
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
    const auto p = parse_params(name, params, {{"a", 4.0}, {"z", 1.0}});
    const double a = p.at("a"), z = p.at("z");
    return Path::from_sampler([=](double t) { return Vector3d(a * std::sin(t), a * std::sin(t) * std::cos(t), z); }, 0.0,
                              kTwoPi, kSamplerPoints, options);
  }
  if (name == "line") {
    const auto p = parse_params(name, params, {{"length", 10.0}, {"z", 1.0}});
    options.closed = false;
    Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> xyz(2, 3);
    xyz << 0.0, 0.0, p.at("z"), p.at("length"), 0.0, p.at("z");
    return Path(xyz, options);
  }
  throw UsageError("unknown path '" + spec + "' (expected " + builtin_path_help() + ")");
}

}  // namespace quadpath::apps
