#pragma once
// Counts global operator new calls in this test binary, so a test can prove a call allocates nothing.
#include <cstddef>

namespace quadpath::test {
/// Number of operator new calls since program start.
std::size_t allocation_count() noexcept;
}  // namespace quadpath::test
