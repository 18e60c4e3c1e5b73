#include "quadpath/core/path_spec.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <iomanip>
#include <sstream>

#include "quadpath/core/text_excerpt.hpp"

namespace quadpath {
namespace {

constexpr double kTwoPi = 6.283185307179586;
// Samples of the length-only pass that sizes a sampled shape before anything is allocated.
constexpr int kLengthProbeSamples = 4096;
// Dense samples of a sampled shape: at least this many, and at least this many per output point.
constexpr int kMinDenseSamples = 4000;
constexpr int kDenseSamplesPerPoint = 4;

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

std::string join(const std::vector<double>& v) {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? "," : "") + fmt(v[i]);
  return s;
}

const ShapeInfo* find_shape(const std::string& name) {
  for (const ShapeInfo& s : path_shapes()) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

std::string shape_names() {
  std::string s;
  for (const ShapeInfo& i : path_shapes()) s += i.name + ", ";
  return s + "csv:FILE, plan:FILE or a FILE name";
}

bool ends_with(const std::string& s, const std::string& tail) {
  if (s.size() < tail.size()) return false;
  return std::equal(tail.rbegin(), tail.rend(), s.rbegin(), [](char a, char b) {
    return std::tolower(static_cast<unsigned char>(a)) == std::tolower(static_cast<unsigned char>(b));
  });
}

double signed_pow(double v, double e) { return std::copysign(std::pow(std::fabs(v), e), v); }

/// The parameters of one shape, given or default, checked against its table.
class Params {
 public:
  Params(const ShapeInfo& shape, const ShapeParams& given) : shape_(shape), given_(given) {
    for (const auto& [key, values] : given) {
      const ShapeParam* p = info(key);
      if (p == nullptr) {
        std::string known;
        for (const ShapeParam& q : shape.params) known += (known.empty() ? "" : ", ") + q.key;
        throw error("unknown parameter '" + excerpt(key) + "' (known: " + known + ")");
      }
      const auto n = static_cast<int>(values.size());
      if (p->count > 0 && n != p->count) {
        throw error("'" + key + "' takes " + std::to_string(p->count) + (p->count == 1 ? " number" : " numbers") +
                    ", got " + std::to_string(n));
      }
      if (p->count == -3 && (n % 3 != 0 || n < 6)) {
        throw error("'" + key + "' takes x,y,z of at least 2 points (a multiple of 3 numbers), got " +
                    std::to_string(n) + " numbers");
      }
    }
  }
  [[nodiscard]] bool given(const std::string& key) const { return lookup(key) != nullptr; }
  [[nodiscard]] const std::vector<double>& values(const std::string& key) const {
    if (const auto* v = lookup(key)) return *v;
    return info(key)->value;
  }
  [[nodiscard]] double scalar(const std::string& key) const { return values(key).at(0); }
  [[nodiscard]] double positive(const std::string& key) const {
    const double v = scalar(key);
    if (!(std::isfinite(v) && v > 0.0)) throw error(key + " must be a positive finite number, got " + fmt(v));
    return v;
  }
  [[nodiscard]] PathSpecError error(const std::string& what) const {
    return PathSpecError("path '" + shape_.name + "': " + what);
  }

 private:
  [[nodiscard]] const ShapeParam* info(const std::string& key) const {
    for (const ShapeParam& p : shape_.params) {
      if (p.key == key) return &p;
    }
    return nullptr;
  }
  [[nodiscard]] const std::vector<double>* lookup(const std::string& key) const {
    for (const auto& kv : given_) {
      if (kv.first == key) return &kv.second;
    }
    return nullptr;
  }
  const ShapeInfo& shape_;
  const ShapeParams& given_;
};

/// A sampled shape: its length measured first without allocating (or given exactly), bounded by max_points,
/// then sampled densely enough for its point count.
Path sampled(const Params& p, const std::function<Vector3d(double)>& f, double t0, double t1, bool closed,
             double exact_length, const PathOptions& options) {
  double length = exact_length;
  if (!(length > 0.0)) {
    Vector3d prev = f(t0);
    length = 0.0;
    for (int i = 1; i <= kLengthProbeSamples; ++i) {
      const Vector3d q = f(t0 + (t1 - t0) * i / kLengthProbeSamples);
      length += (q - prev).norm();
      prev = q;
    }
  }
  const double points = std::ceil(length / options.spacing) + 1.0;
  if (!(points <= static_cast<double>(options.max_points))) {
    throw p.error("about " + fmt(points) + " points (length " + fmt(length) + " m at spacing " + fmt(options.spacing) +
                  " m), more than PathOptions.max_points = " + std::to_string(options.max_points) +
                  " (raise max_points or the spacing)");
  }
  PathOptions o = options;
  o.closed = closed;
  const int samples = std::max(kMinDenseSamples, kDenseSamplesPerPoint * static_cast<int>(points));
  return Path::from_sampler(f, t0, t1, samples, o);
}

}  // namespace

const std::vector<ShapeInfo>& path_shapes() {
  static const std::vector<ShapeInfo> shapes = {
      {"ellipse",
       "x = cx + a cos t, y = cy + b sin t at height z; closed (the paper's, Section VI-A)",
       {{"a", 1, {8.0}, "semi-axis along x [m]"},
        {"b", 1, {4.0}, "semi-axis along y [m]"},
        {"z", 1, {1.0}, "height [m]"},
        {"center", 2, {0.0, 0.0}, "centre x,y [m]"}}},
      {"hyperellipse",
       "x = cx + a sgn(cos t)|cos t|^(2/n), y = cy + b sgn(sin t)|sin t|^(2/n) at height z; closed (Section VI-A)",
       {{"a", 1, {6.0}, "semi-axis along x [m]"},
        {"b", 1, {6.0}, "semi-axis along y [m]"},
        {"n", 1, {4.0}, "exponent [-]"},
        {"z", 1, {1.8}, "height [m]"},
        {"center", 2, {0.0, 0.0}, "centre x,y [m]"}}},
      {"lemniscate",
       "figure-eight of Gerono x = cx + a cos t, y = cy + a sin t cos t at height z; closed, crosses itself",
       {{"a", 1, {6.0}, "half width [m]"}, {"z", 1, {1.5}, "height [m]"}, {"center", 2, {0.0, 0.0}, "centre x,y [m]"}}},
      {"helix",
       "x = cx + radius cos t, y = cy + radius sin t, z = z0 + pitch t / 2 pi over turns; open",
       {{"radius", 1, {3.0}, "[m]"},
        {"pitch", 1, {1.0}, "climb per turn [m]"},
        {"turns", 1, {3.0}, "[-]"},
        {"z0", 1, {1.0}, "start height [m]"},
        {"center", 2, {0.0, 0.0}, "centre x,y [m]"}}},
      {"line",
       "straight from start to end; open (Table I: 500 m). Or length along +x from (0, 0, z)",
       {{"start", 3, {0.0, 0.0, 1.0}, "x,y,z [m]"},
        {"end", 3, {500.0, 0.0, 1.0}, "x,y,z [m]"},
        {"length", 1, {}, "instead of start / end: end = (length, 0, z) [m]"},
        {"z", 1, {}, "instead of start / end: height of both ends (default 1) [m]"}}},
      {"polyline",
       "through waypoints x,y,z,x,y,z,...; corners rounded or flown stop-and-turn (--corner-radius, --stop-angle)",
       {{"points", -3, {}, "x,y,z of each waypoint, >= 2 [m]"}, {"closed", 1, {0.0}, "1 = closed"}}},
  };
  return shapes;
}

PathSpec parse_path_spec(const std::string& spec) {
  const std::string s = trim(spec);
  if (s.empty()) throw PathSpecError("empty path spec (expected " + shape_names() + ")");
  PathSpec out;
  const auto colon = s.find(':');
  const std::string head = trim(s.substr(0, colon));
  const std::string rest = colon == std::string::npos ? std::string() : s.substr(colon + 1);
  if (head == "csv" || head == "plan") {
    out.source = head == "csv" ? PathSource::CsvFile : PathSource::PlanFile;
    out.file = rest;
    if (out.file.empty()) throw PathSpecError("path '" + excerpt(s) + "' needs a file name");
    return out;
  }
  if (find_shape(head) == nullptr) {
    if (s.find('/') != std::string::npos || s.find('.') != std::string::npos) {
      out.source = ends_with(s, ".plan") ? PathSource::PlanFile : PathSource::CsvFile;
      out.file = s;
      return out;
    }
    throw PathSpecError("unknown path '" + excerpt(s) + "' (expected " + shape_names() + ")");
  }
  out.name = head;
  std::vector<double>* current = nullptr;
  std::string current_key;
  std::string::size_type pos = 0;
  while (colon != std::string::npos && pos <= rest.size()) {
    const auto comma = rest.find(',', pos);
    const std::string tok = trim(rest.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos));
    pos = comma == std::string::npos ? rest.size() + 1 : comma + 1;
    if (tok.empty()) continue;
    std::string value = tok;
    const auto eq = tok.find('=');
    if (eq != std::string::npos) {
      current_key = trim(tok.substr(0, eq));
      value = trim(tok.substr(eq + 1));
      if (current_key.empty()) throw PathSpecError("path '" + excerpt(s) + "': '" + excerpt(tok) + "' has no key");
      for (const auto& kv : out.params) {
        if (kv.first == current_key) throw PathSpecError("path '" + excerpt(s) + "': '" + excerpt(current_key) + "' is given twice");
      }
      out.params.emplace_back(current_key, std::vector<double>{});
      current = &out.params.back().second;
    } else if (current == nullptr) {
      throw PathSpecError("path '" + excerpt(s) + "': expected key=value, got '" + excerpt(tok) + "'");
    }
    char* end = nullptr;
    const double v = std::strtod(value.c_str(), &end);
    if (value.empty() || end == value.c_str() || *end != '\0' || !std::isfinite(v)) {
      throw PathSpecError("path '" + excerpt(s) + "': " + excerpt(current_key) + "=" + excerpt(value) + " is not a number");
    }
    current->push_back(v);
  }
  return out;
}

Path make_shape(const std::string& name, const ShapeParams& given, const PathOptions& options) {
  options.validate();
  const ShapeInfo* shape = find_shape(name);
  if (shape == nullptr) throw PathSpecError("unknown path '" + excerpt(name) + "' (expected " + shape_names() + ")");
  const Params p(*shape, given);
  const bool centred = name != "line" && name != "polyline";
  const std::vector<double> c = centred ? p.values("center") : std::vector<double>{0.0, 0.0};
  if (name == "ellipse") {
    const double a = p.positive("a"), b = p.positive("b"), z = p.scalar("z");
    return sampled(p, [=](double t) { return Vector3d(c[0] + a * std::cos(t), c[1] + b * std::sin(t), z); }, 0.0,
                   kTwoPi, true, 0.0, options);
  }
  if (name == "hyperellipse") {
    const double a = p.positive("a"), b = p.positive("b"), n = p.positive("n"), z = p.scalar("z");
    return sampled(
        p,
        [=](double t) {
          return Vector3d(c[0] + a * signed_pow(std::cos(t), 2.0 / n), c[1] + b * signed_pow(std::sin(t), 2.0 / n), z);
        },
        0.0, kTwoPi, true, 0.0, options);
  }
  if (name == "lemniscate") {
    const double a = p.positive("a"), z = p.scalar("z");
    return sampled(
        p, [=](double t) { return Vector3d(c[0] + a * std::cos(t), c[1] + a * std::sin(t) * std::cos(t), z); }, 0.0,
        kTwoPi, true, 0.0, options);
  }
  if (name == "helix") {
    const double r = p.positive("radius"), turns = p.positive("turns"), pitch = p.scalar("pitch"), z0 = p.scalar("z0");
    const double exact = turns * std::hypot(kTwoPi * r, pitch);
    return sampled(
        p, [=](double t) { return Vector3d(c[0] + r * std::cos(t), c[1] + r * std::sin(t), z0 + pitch * t / kTwoPi); },
        0.0, kTwoPi * turns, false, exact, options);
  }
  PathOptions o = options;
  if (name == "line") {
    const bool shorthand = p.given("length") || p.given("z");
    if (shorthand && (p.given("start") || p.given("end"))) throw p.error("give start / end or length / z, not both");
    PointRows xyz(2, 3);
    if (shorthand) {
      const double z = p.given("z") ? p.scalar("z") : 1.0;
      const double length = p.given("length") ? p.positive("length") : 500.0;
      xyz << 0.0, 0.0, z, length, 0.0, z;
    } else {
      const std::vector<double>& a = p.values("start");
      const std::vector<double>& b = p.values("end");
      xyz << a[0], a[1], a[2], b[0], b[1], b[2];
    }
    o.closed = false;
    return Path(xyz, o);
  }
  // polyline
  if (!p.given("points")) throw p.error("needs points=x,y,z,x,y,z,... (at least 2 waypoints)");
  const double closed = p.scalar("closed");
  if (closed != 0.0 && closed != 1.0) throw p.error("closed must be 0 or 1, got " + fmt(closed));
  const std::vector<double>& v = p.values("points");
  const auto n = static_cast<Eigen::Index>(v.size() / 3);
  if (n > options.max_points) {
    throw p.error(std::to_string(n) + " points, more than PathOptions.max_points = " +
                  std::to_string(options.max_points));
  }
  PointRows xyz(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) xyz.row(i) << v[3 * i], v[3 * i + 1], v[3 * i + 2];
  o.closed = closed == 1.0;
  return Path(xyz, o);
}

Waypoints read_waypoints(const PathSpec& spec, const PathOptions& options, const PathFileReader& read_file) {
  if (spec.source == PathSource::Shape) throw PathSpecError("path '" + spec.name + "' is a shape, not a file");
  if (!read_file) throw PathSpecError("path file '" + spec.file + "': no file reader given (the core reads no file)");
  options.validate();
  const std::string text = read_file(spec.file, options.max_file_bytes);
  if (text.size() > options.max_file_bytes) {
    throw PathSpecError("path file '" + spec.file + "' is larger than PathOptions.max_file_bytes = " +
                        std::to_string(options.max_file_bytes));
  }
  return spec.source == PathSource::PlanFile ? parse_qgc_plan(text, spec.file, options.max_points)
                                             : parse_waypoint_csv(text, spec.file, options.max_points);
}

Path make_path(const std::string& spec, const PathOptions& options, const PathFileReader& read_file, int closed) {
  const PathSpec ps = parse_path_spec(spec);
  if (ps.source == PathSource::Shape) return make_shape(ps.name, ps.params, options);
  const Waypoints w = read_waypoints(ps, options, read_file);
  return path_from_waypoints(w, options, closed, "path file '" + ps.file + "'");
}

std::string path_spec_help(const std::string& indent) {
  std::ostringstream h;
  h << indent << "SHAPE[:KEY=VALUE,...]; a point's numbers follow its key (line:start=0,0,1,end=10,0,1):\n";
  for (const ShapeInfo& s : path_shapes()) {
    std::string keys;
    for (const ShapeParam& p : s.params) {
      keys += (keys.empty() ? "" : " ") + p.key + "=" +
              (p.value.empty() ? (p.count == -3 ? std::string("X,Y,Z,...") : std::string("-")) : join(p.value));
    }
    h << indent << "  " << std::left << std::setw(13) << s.name << keys << "\n"
      << indent << "  " << std::setw(13) << "" << s.doc << "\n";
  }
  h << indent << "  " << std::setw(13) << "csv:FILE" << "CSV waypoints x,y,z[,yaw[,speed]] [m, rad, m/s], or a header\n"
    << indent << "  " << std::setw(13) << "" << "naming x, y, z, yaw | yaw_deg, speed; '# closed' closes it\n"
    << indent << "  " << std::setw(13) << "plan:FILE" << "QGroundControl .plan mission (lat/lon -> local ENU metres)\n"
    << indent << "  " << std::setw(13) << "FILE" << "a name with '/' or '.': a .plan if it ends so, else CSV\n";
  return h.str();
}

}  // namespace quadpath
