#include "common/json_writer.hpp"

#include <cmath>
#include <cstdio>

#include "common/options.hpp"

namespace quadpath::apps {

std::string json_quote(const std::string& text) {
  std::string q = "\"";
  for (const char c : text) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      q += '\\';
      q += c;
    } else if (c == '\n') {
      q += "\\n";
    } else if (c == '\t') {
      q += "\\t";
    } else if (u < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\u%04x", u);
      q += buf;
    } else {
      q += c;
    }
  }
  return q + "\"";
}

JsonWriter::JsonWriter() : out_("{") {}

void JsonWriter::key(const char* k) {
  out_ += first_ ? "\n" : ",\n";
  out_.append(static_cast<std::size_t>(2 * depth_), ' ');
  out_ += json_quote(k) + ": ";
  first_ = false;
}

JsonWriter& JsonWriter::field(const char* k, double value) {
  key(k);
  out_ += std::isfinite(value) ? format_number(value) : "null";
  return *this;
}

JsonWriter& JsonWriter::field(const char* k, int64_t value) {
  key(k);
  out_ += std::to_string(value);
  return *this;
}

JsonWriter& JsonWriter::field(const char* k, bool value) {
  key(k);
  out_ += value ? "true" : "false";
  return *this;
}

JsonWriter& JsonWriter::field(const char* k, const std::string& value) {
  key(k);
  out_ += json_quote(value);
  return *this;
}

JsonWriter& JsonWriter::begin(const char* k) {
  key(k);
  out_ += "{";
  ++depth_;
  first_ = true;
  return *this;
}

JsonWriter& JsonWriter::end() {
  if (depth_ <= 1) return *this;
  --depth_;
  if (!first_) {
    out_ += "\n";
    out_.append(static_cast<std::size_t>(2 * depth_), ' ');
  }
  out_ += "}";
  first_ = false;
  return *this;
}

std::string JsonWriter::str() const {
  JsonWriter closed = *this;
  while (closed.depth_ > 1) closed.end();
  return closed.out_ + (closed.first_ ? "}\n" : "\n}\n");
}

}  // namespace quadpath::apps
