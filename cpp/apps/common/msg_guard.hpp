#pragma once
/// Checks of a received datagram against the layout of its quadpath_msgs type, before the lcm-gen decoder
/// sees it. The generated C++ decoders trust their lengths: a path_t num_points near 2^28 makes them
/// allocate gigabytes and then read past the buffer (8 * n overflows their int size check), a negative
/// one or a string length <= 0 throws std::length_error, and a long string allocates. These checks read the
/// fingerprint and every length from the bytes, compare each with what is left of the datagram, and accept
/// only a datagram of exactly the size its lengths add up to. They allocate nothing and never throw.
#include <cstddef>
#include <cstdint>

namespace quadpath::apps {

/// The outcome of a check.
enum class WireCheck : uint8_t {
  Ok,         ///< The lengths fit the datagram exactly: the generated decoder may run.
  WrongType,  ///< Shorter than a fingerprint, or another type's fingerprint.
  Truncated,  ///< Shorter than its fixed part or than its lengths say.
  BadLength,  ///< A negative array length, or a string length <= 0.
  TooLarge,   ///< An array or string longer than the limit given.
  Oversized,  ///< Longer than its lengths say (bytes after the message).
};

/// "ok", "wrong type", "truncated", ...
[[nodiscard]] const char* to_string(WireCheck c) noexcept;

/// vehicle_state_t, whose `source` (the last field) may have at most `max_source_chars` characters.
[[nodiscard]] WireCheck check_vehicle_state(const void* data, std::size_t size, std::size_t max_source_chars) noexcept;

/// path_t with at most `max_points` points and a name of at most `max_name_chars` characters; the point
/// count read is stored in `num_points` (when the fingerprint and header are there).
[[nodiscard]] WireCheck check_path(const void* data, std::size_t size, int32_t max_points, std::size_t max_name_chars,
                                   int32_t& num_points) noexcept;

/// The largest datagram check_path() accepts with these limits: a buffer this size holds any path_t it passes [bytes].
[[nodiscard]] std::size_t max_path_bytes(int32_t max_points, std::size_t max_name_chars) noexcept;

/// battery_state_t (fixed size).
[[nodiscard]] WireCheck check_battery_state(const void* data, std::size_t size) noexcept;

/// velocity_command_t (fixed size).
[[nodiscard]] WireCheck check_velocity_command(const void* data, std::size_t size) noexcept;

}  // namespace quadpath::apps
