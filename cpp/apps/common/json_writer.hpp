#pragma once
/// The apps' statistics as JSON (--stats-json): one object, nested objects, numbers, strings, booleans.
#include <cstdint>
#include <string>

namespace quadpath::apps {

/// Builds one JSON object. Non-finite numbers are written as null (JSON has no NaN); strings are escaped.
class JsonWriter {
 public:
  JsonWriter();
  JsonWriter& field(const char* key, double value);
  JsonWriter& field(const char* key, int64_t value);
  JsonWriter& field(const char* key, int value) { return field(key, static_cast<int64_t>(value)); }
  JsonWriter& field(const char* key, bool value);
  JsonWriter& field(const char* key, const std::string& value);
  JsonWriter& field(const char* key, const char* value) { return field(key, std::string(value)); }
  /// Opens a nested object under `key`; close it with end().
  JsonWriter& begin(const char* key);
  JsonWriter& end();
  /// The document, every open object closed, with a final newline.
  [[nodiscard]] std::string str() const;

 private:
  void key(const char* k);
  std::string out_;
  int depth_{1};
  bool first_{true};
};

/// `text` as a JSON string literal, quotes included.
[[nodiscard]] std::string json_quote(const std::string& text);

}  // namespace quadpath::apps
