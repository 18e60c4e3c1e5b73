#include "common/msg_guard.hpp"

#include "quadpath_msgs/battery_state_t.hpp"
#include "quadpath_msgs/path_t.hpp"
#include "quadpath_msgs/vehicle_state_t.hpp"
#include "quadpath_msgs/velocity_command_t.hpp"

namespace quadpath::apps {
namespace {

constexpr std::size_t kFingerprintBytes = 8;
constexpr std::size_t kLengthBytes = 4;  // int32 length of an array or of a string (its NUL included)

int64_t read_be64(const uint8_t* b) noexcept {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | b[i];
  return static_cast<int64_t>(v);
}

int32_t read_be32(const uint8_t* b) noexcept {
  return static_cast<int32_t>((uint32_t{b[0]} << 24) | (uint32_t{b[1]} << 16) | (uint32_t{b[2]} << 8) | uint32_t{b[3]});
}

bool fingerprint_is(const uint8_t* b, std::size_t size, int64_t hash) noexcept {
  return size >= kFingerprintBytes && read_be64(b) == hash;
}

/// A string field that ends the message at `offset`: its length, then exactly that many bytes.
WireCheck check_last_string(const uint8_t* b, std::size_t size, std::size_t offset, std::size_t max_chars) noexcept {
  if (size < offset + kLengthBytes) return WireCheck::Truncated;
  const int32_t len = read_be32(b + offset);  // characters + NUL
  if (len <= 0) return WireCheck::BadLength;
  if (static_cast<std::size_t>(len) > max_chars + 1) return WireCheck::TooLarge;
  const std::size_t expected = offset + kLengthBytes + static_cast<std::size_t>(len);
  if (size < expected) return WireCheck::Truncated;
  return size == expected ? WireCheck::Ok : WireCheck::Oversized;
}

}  // namespace

const char* to_string(WireCheck c) noexcept {
  switch (c) {
    case WireCheck::Ok: return "ok";
    case WireCheck::WrongType: return "wrong type";
    case WireCheck::Truncated: return "truncated";
    case WireCheck::BadLength: return "bad length";
    case WireCheck::TooLarge: return "too large";
    case WireCheck::Oversized: return "bytes after the message";
  }
  return "unknown";
}

WireCheck check_vehicle_state(const void* data, std::size_t size, std::size_t max_source_chars) noexcept {
  const auto* b = static_cast<const uint8_t*>(data);
  if (!fingerprint_is(b, size, quadpath_msgs::vehicle_state_t::getHash())) return WireCheck::WrongType;
  // `source` is the last field (lcm_types/vehicle_state_t.lcm says so): everything before it has a fixed size,
  // the encoded size of a state with an empty source minus that string's length and NUL.
  const auto fixed = static_cast<std::size_t>(quadpath_msgs::vehicle_state_t().getEncodedSize()) - kLengthBytes - 1;
  return check_last_string(b, size, fixed, max_source_chars);
}

WireCheck check_path(const void* data, std::size_t size, int32_t max_points, std::size_t max_name_chars,
                     int32_t& num_points) noexcept {
  const auto* b = static_cast<const uint8_t*>(data);
  num_points = 0;
  if (!fingerprint_is(b, size, quadpath_msgs::path_t::getHash())) return WireCheck::WrongType;
  // Layout (lcm_types/path_t.lcm): fingerprint, int64 utime, int32 num_points, x, y, z [num_points] doubles,
  // has_yaw, yaw [num_points] doubles, closed, then `name`, the last field.
  constexpr std::size_t kCountOffset = kFingerprintBytes + sizeof(int64_t);
  constexpr std::size_t kArrays = 4;  // x, y, z, yaw
  if (size < kCountOffset + kLengthBytes) return WireCheck::Truncated;
  num_points = read_be32(b + kCountOffset);
  if (num_points < 0) return WireCheck::BadLength;
  if (num_points > max_points) return WireCheck::TooLarge;
  // The fixed part: an empty path's encoded size without its (empty) name string.
  const auto fixed = static_cast<std::size_t>(quadpath_msgs::path_t().getEncodedSize()) - kLengthBytes - 1;
  // num_points <= max_points (an int32): the product fits a size_t.
  const std::size_t name_offset = fixed + kArrays * sizeof(double) * static_cast<std::size_t>(num_points);
  return check_last_string(b, size, name_offset, max_name_chars);
}

std::size_t max_path_bytes(int32_t max_points, std::size_t max_name_chars) noexcept {
  const auto fixed = static_cast<std::size_t>(quadpath_msgs::path_t().getEncodedSize()) - kLengthBytes - 1;
  const std::size_t points = max_points > 0 ? static_cast<std::size_t>(max_points) : 0;
  return fixed + 4 * sizeof(double) * points + kLengthBytes + max_name_chars + 1;
}

WireCheck check_battery_state(const void* data, std::size_t size) noexcept {
  const auto* b = static_cast<const uint8_t*>(data);
  if (!fingerprint_is(b, size, quadpath_msgs::battery_state_t::getHash())) return WireCheck::WrongType;
  const auto expected = static_cast<std::size_t>(quadpath_msgs::battery_state_t().getEncodedSize());
  if (size < expected) return WireCheck::Truncated;
  return size == expected ? WireCheck::Ok : WireCheck::Oversized;
}

WireCheck check_velocity_command(const void* data, std::size_t size) noexcept {
  const auto* b = static_cast<const uint8_t*>(data);
  if (!fingerprint_is(b, size, quadpath_msgs::velocity_command_t::getHash())) return WireCheck::WrongType;
  const auto expected = static_cast<std::size_t>(quadpath_msgs::velocity_command_t().getEncodedSize());
  if (size < expected) return WireCheck::Truncated;
  return size == expected ? WireCheck::Ok : WireCheck::Oversized;
}

}  // namespace quadpath::apps
