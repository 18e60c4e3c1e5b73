#include "quadpath/models/model_spec.hpp"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <stdexcept>
#include <utility>
#include <vector>

#include "quadpath/core/text_excerpt.hpp"

namespace quadpath {
namespace {

/// The paper's pack capacity, the base the NsCAPACITY form scales resistances from [Ah].
constexpr double kBaseCapacity = 1.05;

using Setter = std::function<void(double)>;
struct Field {
  const char* name;
  Setter set;
};

std::string trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

std::vector<std::string> split(const std::string& spec) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= spec.size()) {
    const std::size_t comma = spec.find(',', start);
    const std::string item = trim(spec.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (!item.empty()) out.push_back(item);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

double number(const std::string& what, const std::string& text) {
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(v)) {
    throw std::invalid_argument(what + ": '" + excerpt(text) + "' is not a finite number");
  }
  return v;
}

std::string names(const std::vector<Field>& a, const std::vector<Field>& b = {}) {
  std::string out;
  for (const auto* list : {&a, &b}) {
    for (const Field& f : *list) out += (out.empty() ? "" : ", ") + std::string(f.name);
  }
  return out;
}

/// Applies `FIELD=VALUE` items to `own` fields; items naming a field of `other` are skipped; a first item
/// without '=' is a preset name handed to `preset`.
void apply(const std::string& kind, const std::string& spec, const std::vector<Field>& own,
           const std::vector<Field>& other, const std::function<bool(const std::string&)>& preset) {
  const std::vector<std::string> items = split(spec);
  if (items.empty()) throw std::invalid_argument(kind + " spec is empty");
  for (std::size_t i = 0; i < items.size(); ++i) {
    const std::string& item = items[i];
    const std::size_t eq = item.find('=');
    if (eq == std::string::npos) {
      if (i == 0 && preset(item)) continue;
      throw std::invalid_argument(kind + " spec '" + excerpt(spec) + "': '" + excerpt(item) + "' is " +
                                  (i == 0 ? "no preset" : "not FIELD=VALUE (a preset comes first)") +
                                  "; fields: " + names(own, other));
    }
    const std::string key = trim(item.substr(0, eq));
    const std::string where = kind + " spec '" + excerpt(spec) + "': " + excerpt(key);
    bool done = false;
    for (const Field& f : own) {
      if (key == f.name) {
        f.set(number(where, trim(item.substr(eq + 1))));
        done = true;
        break;
      }
    }
    if (done) continue;
    for (const Field& f : other) {
      if (key == f.name) {
        (void)number(where, trim(item.substr(eq + 1)));
        done = true;
        break;
      }
    }
    if (!done) throw std::invalid_argument(where + " is no field; fields: " + names(own, other));
  }
}

int whole(const std::string& field, double v) {
  if (v != std::floor(v) || v < 1.0 || v > 1000.0) {
    throw std::invalid_argument(field + " must be a whole number in [1, 1000], got " + std::to_string(v));
  }
  return static_cast<int>(v);
}

std::vector<Field> battery_fields(BatteryParams& p) {
  return {{"series_cells", [&p](double v) { p.series_cells = whole("series_cells", v); }},
          {"capacity", [&p](double v) { p.capacity = v; }},
          {"capacity_mah", [&p](double v) { p.capacity = v / 1000.0; }},
          {"r0", [&p](double v) { p.r0 = v; }},
          {"rc1_resistance", [&p](double v) { p.rc_resistance[0] = v; }},
          {"rc2_resistance", [&p](double v) { p.rc_resistance[1] = v; }},
          {"rc1_time_constant", [&p](double v) { p.rc_time_constant[0] = v; }},
          {"rc2_time_constant", [&p](double v) { p.rc_time_constant[1] = v; }},
          {"initial_soc", [&p](double v) { p.initial_soc = v; }},
          {"cutoff_cell_voltage", [&p](double v) { p.cutoff_cell_voltage = v; }}};
}

std::vector<Field> vehicle_fields(VehicleParams& p) {
  return {{"mass", [&p](double v) { p.mass = v; }},
          {"gravity", [&p](double v) { p.gravity = v; }},
          {"air_density", [&p](double v) { p.air_density = v; }},
          {"rotor_drag", [&p](double v) { p.rotor_drag = v; }},
          {"body_drag_area", [&p](double v) { p.body_drag_area = v; }},
          {"max_thrust", [&p](double v) { p.max_thrust = v; }},
          {"attitude_time_constant", [&p](double v) { p.attitude_time_constant = v; }},
          {"max_tilt", [&p](double v) { p.max_tilt = v; }},
          {"max_tilt_rate", [&p](double v) { p.max_tilt_rate = v; }},
          {"vertical_time_constant", [&p](double v) { p.vertical_time_constant = v; }},
          {"max_vertical_speed", [&p](double v) { p.max_vertical_speed = v; }},
          {"yaw_time_constant", [&p](double v) { p.yaw_time_constant = v; }},
          {"max_yaw_rate", [&p](double v) { p.max_yaw_rate = v; }},
          {"velocity_noise_std", [&p](double v) { p.velocity_noise_std = v; }}};
}

std::vector<Field> power_fields(PowerParams& p) {
  return {{"rotor_count", [&p](double v) { p.rotor_count = whole("rotor_count", v); }},
          {"rotor_radius", [&p](double v) { p.rotor_radius = v; }},
          {"induced_power_factor", [&p](double v) { p.induced_power_factor = v; }},
          {"profile_power_hover", [&p](double v) { p.profile_power_hover = v; }},
          {"tip_speed", [&p](double v) { p.tip_speed = v; }},
          {"profile_advance_factor", [&p](double v) { p.profile_advance_factor = v; }},
          {"motor_efficiency", [&p](double v) { p.motor_efficiency = v; }},
          {"esc_efficiency", [&p](double v) { p.esc_efficiency = v; }},
          {"avionics_power", [&p](double v) { p.avionics_power = v; }}};
}

/// "4s5000" -> (4, 5.0 Ah); false when the item is not of that form.
bool cells_and_capacity(const std::string& item, int& cells, double& capacity) {
  const std::size_t s = item.find_first_of("sS");
  if (s == 0 || s == std::string::npos || s + 1 >= item.size()) return false;
  for (std::size_t i = 0; i < item.size(); ++i) {
    if (i != s && !std::isdigit(static_cast<unsigned char>(item[i]))) return false;
  }
  cells = whole("series_cells", number("battery spec", item.substr(0, s)));
  const double mah = number("battery spec", item.substr(s + 1));
  if (!(mah > 0.0)) throw std::invalid_argument("battery spec '" + excerpt(item) + "': capacity must be > 0 mAh");
  capacity = mah / 1000.0;
  return true;
}

}  // namespace

BatteryParams battery_from_spec(const std::string& spec) {
  BatteryParams p;
  apply("battery", spec, battery_fields(p), {}, [&p](const std::string& name) {
    int cells = 0;
    double capacity = 0.0;
    if (cells_and_capacity(name, cells, capacity)) {
      const double scale = kBaseCapacity / capacity;  // models.md section 4: R scales as 1/capacity [E]
      p.series_cells = cells;
      p.capacity = capacity;
      p.r0 *= scale;
      for (double& r : p.rc_resistance) r *= scale;
      return true;
    }
    try {
      p = battery_preset(name);
      return true;
    } catch (const std::invalid_argument&) {
      return false;
    }
  });
  p.validate();
  return p;
}

VehicleParams vehicle_from_spec(const std::string& spec) {
  VehicleParams v;
  PowerParams unused;
  apply("vehicle", spec, vehicle_fields(v), power_fields(unused), [&v](const std::string& name) {
    try {
      v = vehicle_preset(name);
      return true;
    } catch (const std::invalid_argument&) {
      return false;
    }
  });
  v.validate();
  return v;
}

PowerParams power_from_spec(const std::string& spec) {
  PowerParams p;
  VehicleParams unused;
  apply("vehicle", spec, power_fields(p), vehicle_fields(unused), [&p](const std::string& name) {
    try {
      p = power_preset(name);
      return true;
    } catch (const std::invalid_argument&) {
      return false;
    }
  });
  p.validate();
  return p;
}

std::string spec_from_text(const std::string& text) {
  std::string out;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t nl = text.find('\n', start);
    if (nl == std::string::npos) nl = text.size();
    std::string line = text.substr(start, nl - start);
    const std::size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    line = trim(line);
    if (!line.empty()) out += (out.empty() ? "" : ",") + line;
    start = nl + 1;
  }
  return out;
}

}  // namespace quadpath
