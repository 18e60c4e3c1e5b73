#pragma once
/// Bounded echoes of bad input: an error message quotes at most kMaxEchoBytes of a line, a value or a name it
/// refuses, so that a 60 MB line (issue 21) gives a one-line error, not a 60 MB one. Used by the core's readers
/// (speed tables, waypoint files, path specs) and the apps' option and config parsers.
#include <cstddef>
#include <string>
#include <string_view>

namespace quadpath {

/// The most bytes of a refused text an error message quotes.
inline constexpr std::size_t kMaxEchoBytes = 200;
/// The longest line the core's line-based readers (speed tables, waypoint CSV) take; a longer one is refused
/// before it is copied [bytes]. A row of five numbers needs about 120.
inline constexpr std::size_t kMaxLineBytes = 4096;

/// `text` itself when it has at most `max` bytes; else its first `max` bytes, then "... (N bytes)". Never
/// splits a UTF-8 sequence (it cuts before the lead byte).
[[nodiscard]] inline std::string excerpt(std::string_view text, std::size_t max = kMaxEchoBytes) {
  if (text.size() <= max) return std::string(text);
  std::size_t cut = max;
  while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0u) == 0x80u) --cut;  // a continuation byte
  return std::string(text.substr(0, cut)) + "... (" + std::to_string(text.size()) + " bytes)";
}

}  // namespace quadpath
