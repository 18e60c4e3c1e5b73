#pragma once
/// The one flag and config-file parser of quadpath's apps: `--name VALUE`, `--name=VALUE`, bare `--flag`, and
/// `--config FILE` with `name = value` lines (flags override the file wherever they stand). Every number is
/// checked against its documented range when it is parsed, before anything uses it.
#include <cstddef>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace quadpath::apps {

struct SchedulingOptions;

/// What the command line asked for.
enum class ParseResult { Run, Help, Version };

/// Answers --help (`help`) or --version (`version_line` and a newline) on stdout; true when `r` was one of them
/// (the program then exits 0), false for ParseResult::Run.
bool print_help_or_version(ParseResult r, const std::string& help, const std::string& version_line);

/// The allowed values of a number: [lo, hi], either end open.
struct Range {
  double lo;
  double hi;
  bool lo_open{false};
  bool hi_open{false};
  const char* unit{""};  ///< Printed after the range in errors ("Hz", "s").

  [[nodiscard]] bool contains(double v) const noexcept;
  /// "(0, 10000] Hz".
  [[nodiscard]] std::string text() const;
};

/// A number as the apps print it: the shortest form that reads back the same ("0.2", "1e+300").
[[nodiscard]] std::string format_number(double v);

/// Options of one app. Register them, then parse(); each setter runs when its option is seen.
class OptionParser {
 public:
  using Setter = std::function<void(const std::string& value)>;

  /// `allow_config`: accept --config FILE (at most kMaxConfigFileBytes, a regular file).
  explicit OptionParser(bool allow_config = true) : allow_config_(allow_config) {}

  /// --name VALUE: set(VALUE). The setter throws UsageError for a bad value.
  void add_value(const std::string& name, Setter set);
  /// --name alone (true), or --name=BOOL / `name = BOOL` (true/false, yes/no, on/off, 1/0): set(b).
  void add_switch(const std::string& name, std::function<void(bool)> set);
  /// A switch stored in `field`.
  void add_flag(const std::string& name, bool& field);
  /// A finite number within `range`.
  void add_number(const std::string& name, double& field, const Range& range);
  /// An integer within [lo, hi].
  void add_int(const std::string& name, int& field, long lo, long hi);
  /// A string of at most `max_length` characters.
  void add_string(const std::string& name, std::string& field, std::size_t max_length = 4096);
  /// Exactly `n` comma-separated finite numbers, each within `range`: set(values).
  void add_list(const std::string& name, std::size_t n, const Range& range,
                std::function<void(const std::vector<double>&)> set);
  /// One of `choices` (name -> what it sets).
  void add_choice(const std::string& name, std::map<std::string, std::function<void()>> choices);

  /// --realtime, --rt-priority N (1-99) and --cpu N (-1 = none), into `o` (app_util.hpp's SchedulingOptions).
  void add_scheduling(SchedulingOptions& o);

  /// Parses argv (argv[0] is the program). --help / --version win over everything; then the config file,
  /// then the flags. Throws UsageError naming the option, the value or the file and line.
  [[nodiscard]] ParseResult parse(int argc, const char* const* argv);

  /// Every registered option name (without the leading --), sorted.
  [[nodiscard]] std::vector<std::string> names() const;

 private:
  struct Option {
    bool takes_value;
    Setter set;
  };
  void add(const std::string& name, bool takes_value, Setter set);
  void apply(const std::string& key, const std::string& value, bool has_value, const std::string& where);
  void read_config(const std::string& file);

  bool allow_config_;
  std::map<std::string, Option> options_;
};

}  // namespace quadpath::apps
