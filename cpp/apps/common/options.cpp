#include "common/options.hpp"

#include <sched.h>

#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "common/app_util.hpp"
#include "common/files.hpp"
#include "quadpath/core/text_excerpt.hpp"

namespace quadpath::apps {
namespace {

bool parse_bool(const std::string& v, const std::string& what) {
  if (v == "1" || v == "true" || v == "yes" || v == "on") return true;
  if (v == "0" || v == "false" || v == "no" || v == "off") return false;
  throw UsageError(what + ": expected true or false, got '" + excerpt(v) + "'");
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  const auto e = s.find_last_not_of(" \t\r");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

}  // namespace

bool Range::contains(double v) const noexcept {
  if (!std::isfinite(v)) return false;
  const bool above = lo_open ? v > lo : v >= lo;
  const bool below = hi_open ? v < hi : v <= hi;
  return above && below;
}

std::string Range::text() const {
  std::string t = std::string(lo_open ? "(" : "[") + format_number(lo) + ", " + format_number(hi) + (hi_open ? ")" : "]");
  if (unit[0] != '\0') t += std::string(" ") + unit;
  return t;
}

std::string format_number(double v) {
  char buf[32];
  for (int precision = 6; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof(buf), "%.*g", precision, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

void OptionParser::add(const std::string& name, bool takes_value, Setter set) {
  if (!options_.emplace(name, Option{takes_value, std::move(set)}).second) {
    throw std::logic_error("option --" + name + " registered twice");
  }
}

void OptionParser::add_value(const std::string& name, Setter set) { add(name, true, std::move(set)); }

void OptionParser::add_switch(const std::string& name, std::function<void(bool)> set) {
  add(name, false, [name, set = std::move(set)](const std::string& v) { set(v.empty() ? true : parse_bool(v, "--" + name)); });
}

void OptionParser::add_flag(const std::string& name, bool& field) {
  add_switch(name, [&field](bool b) { field = b; });
}

void OptionParser::add_scheduling(SchedulingOptions& o) {
  add_flag("realtime", o.realtime);
  add_int("rt-priority", o.rt_priority, 1, 99);
  add_int("cpu", o.cpu, -1, CPU_SETSIZE - 1);
}

void OptionParser::add_number(const std::string& name, double& field, const Range& range) {
  add_value(name, [&field, name, range](const std::string& v) {
    const double x = parse_double(v, "--" + name);
    if (!range.contains(x)) throw UsageError("--" + name + " must be in " + range.text() + ", got " + excerpt(v));
    field = x;
  });
}

void OptionParser::add_int(const std::string& name, int& field, long lo, long hi) {
  add_value(name, [&field, name, lo, hi](const std::string& v) {
    const long x = parse_int(v, "--" + name);
    if (x < lo || x > hi) {
      throw UsageError("--" + name + " must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + excerpt(v));
    }
    field = static_cast<int>(x);
  });
}

void OptionParser::add_string(const std::string& name, std::string& field, std::size_t max_length) {
  add_value(name, [&field, name, max_length](const std::string& v) {
    if (v.size() > max_length) {
      throw UsageError("--" + name + ": at most " + std::to_string(max_length) + " characters, got " + std::to_string(v.size()));
    }
    field = v;
  });
}

void OptionParser::add_list(const std::string& name, std::size_t n, const Range& range,
                            std::function<void(const std::vector<double>&)> set) {
  add_value(name, [name, n, range, set = std::move(set)](const std::string& v) {
    const auto values = parse_list(v, n, "--" + name);
    for (double x : values) {
      if (!range.contains(x)) throw UsageError("--" + name + ": each value must be in " + range.text() + ", got '" + excerpt(v) + "'");
    }
    set(values);
  });
}

void OptionParser::add_choice(const std::string& name, std::map<std::string, std::function<void()>> choices) {
  add_value(name, [name, choices = std::move(choices)](const std::string& v) {
    const auto it = choices.find(v);
    if (it == choices.end()) {
      std::string known;
      for (const auto& kv : choices) known += (known.empty() ? "" : ", ") + kv.first;
      throw UsageError("--" + name + ": expected one of " + known + ", got '" + excerpt(v) + "'");
    }
    it->second();
  });
}

std::vector<std::string> OptionParser::names() const {
  std::vector<std::string> n;
  for (const auto& kv : options_) n.push_back(kv.first);
  return n;
}

void OptionParser::apply(const std::string& key, const std::string& value, bool has_value, const std::string& where) {
  auto it = options_.find(key);
  if (it == options_.end()) throw UsageError(where + "unknown option '" + excerpt(key) + "' (see --help)");
  if (it->second.takes_value && !has_value) throw UsageError(where + "option --" + key + " needs a value");
  if (where.empty()) return it->second.set(value);
  try {
    it->second.set(value);
  } catch (const UsageError& e) {
    throw UsageError(where + e.what());  // a bad value in a config file: its file and line first
  }
}

void OptionParser::read_config(const std::string& file) {
  std::istringstream in(read_user_file(file, kMaxConfigFileBytes, "config file"));
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string where = "config file '" + file + "' line " + std::to_string(line_no) + ": ";
    if (line.size() > kMaxConfigLineBytes) {
      throw UsageError(where + "longer than " + std::to_string(kMaxConfigLineBytes) + " bytes: '" + excerpt(line) + "'");
    }
    if (line.find('\0') != std::string::npos) throw UsageError(where + "a NUL byte: not a text file");
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    if (trim(line).empty()) continue;
    const auto eq = line.find('=');
    if (eq == std::string::npos) throw UsageError(where + "expected key = value");
    const std::string key = trim(line.substr(0, eq));
    if (key == "config") throw UsageError(where + "a config file cannot include another");
    apply(key, trim(line.substr(eq + 1)), true, where);
  }
}

ParseResult OptionParser::parse(int argc, const char* const* argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  for (const auto& a : args) {
    if (a == "--help" || a == "-h") return ParseResult::Help;
    if (a == "--version") return ParseResult::Version;
  }
  // The config file first, so flags override it.
  for (std::size_t i = 0; i < args.size(); ++i) {
    const bool spaced = args[i] == "--config";
    const bool joined = args[i].rfind("--config=", 0) == 0;
    if (!spaced && !joined) continue;
    if (!allow_config_) throw UsageError("unknown option '--config' (see --help)");
    if (spaced && i + 1 >= args.size()) throw UsageError("option --config needs a value");
    read_config(spaced ? args[i + 1] : args[i].substr(9));
  }
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a.rfind("--", 0) != 0) throw UsageError("unexpected argument '" + excerpt(a) + "' (options start with --; see --help)");
    const std::string key = a.substr(2);
    if (key == "config") {
      ++i;
      continue;
    }
    if (key.rfind("config=", 0) == 0) continue;
    const auto eq = key.find('=');
    if (eq != std::string::npos) {
      apply(key.substr(0, eq), key.substr(eq + 1), true, "");
      continue;
    }
    auto it = options_.find(key);
    if (it == options_.end()) throw UsageError("unknown option '" + excerpt(a) + "' (see --help)");
    if (it->second.takes_value) {
      if (i + 1 >= args.size()) throw UsageError("option " + a + " needs a value");
      it->second.set(args[++i]);
    } else {
      it->second.set("");
    }
  }
  return ParseResult::Run;
}

bool print_help_or_version(ParseResult r, const std::string& help, const std::string& version_line) {
  if (r == ParseResult::Help) std::fputs(help.c_str(), stdout);
  if (r == ParseResult::Version) std::printf("%s\n", version_line.c_str());
  return r != ParseResult::Run;
}

}  // namespace quadpath::apps
