// Tests of the datagram checks run before the lcm-gen decoders (cpp/apps/msg_guard.hpp): every valid
// encoding accepted, every truncation and every bad length refused, and whatever is accepted decodes
// exactly, without an exception and within the limits.
#include "common/msg_guard.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "quadpath_msgs/path_t.hpp"
#include "quadpath_msgs/vehicle_state_t.hpp"
#include "quadpath_msgs/velocity_command_t.hpp"

using quadpath::apps::check_path;
using quadpath::apps::check_vehicle_state;
using quadpath::apps::check_velocity_command;
using quadpath::apps::WireCheck;

namespace {

constexpr std::size_t kSource = 255;
constexpr int32_t kMaxPoints = 1000;
constexpr std::size_t kName = 255;

template <typename Msg>
std::vector<uint8_t> encode(const Msg& m) {
  std::vector<uint8_t> b(static_cast<std::size_t>(m.getEncodedSize()));
  EXPECT_EQ(m.encode(b.data(), 0, static_cast<int>(b.size())), static_cast<int>(b.size()));
  return b;
}

std::vector<uint8_t> state(const std::string& source) {
  quadpath_msgs::vehicle_state_t s{};
  s.utime = 1700000000000000;
  s.seq = 42;
  s.position[0] = 1.0;
  s.source = source;
  return encode(s);
}

std::vector<uint8_t> path(int32_t n, const std::string& name) {
  quadpath_msgs::path_t p{};
  p.num_points = n;
  p.x.assign(static_cast<std::size_t>(n), 1.0);
  p.y.assign(static_cast<std::size_t>(n), 2.0);
  p.z.assign(static_cast<std::size_t>(n), 3.0);
  p.yaw.assign(static_cast<std::size_t>(n), 0.5);
  p.has_yaw = true;
  p.name = name;
  return encode(p);
}

void put_be32(std::vector<uint8_t>& b, std::size_t at, int32_t v) {
  const auto u = static_cast<uint32_t>(v);
  for (int i = 0; i < 4; ++i) b[at + static_cast<std::size_t>(i)] = static_cast<uint8_t>(u >> (24 - 8 * i));
}

WireCheck path_check(const std::vector<uint8_t>& b, int32_t max_points = kMaxPoints) {
  int32_t n = 0;
  return check_path(b.data(), b.size(), max_points, kName, n);
}

constexpr std::size_t kCountOffset = 16;  // fingerprint, utime

}  // namespace

TEST(MsgGuard, ValidEncodingsAreAccepted) {
  for (const std::string& src : {std::string(), std::string("s"), std::string(kSource, 'v')}) {
    const auto b = state(src);
    EXPECT_EQ(check_vehicle_state(b.data(), b.size(), kSource), WireCheck::Ok) << src.size();
  }
  for (int32_t n : {0, 1, 2, 7, kMaxPoints}) {
    for (const std::string& name : {std::string(), std::string("lcm:QUADPATH_REF"), std::string(kName, 'n')}) {
      const auto b = path(n, name);
      int32_t got = -1;
      EXPECT_EQ(check_path(b.data(), b.size(), kMaxPoints, kName, got), WireCheck::Ok) << n << " " << name.size();
      EXPECT_EQ(got, n);
    }
  }
  const auto c = encode(quadpath_msgs::velocity_command_t{});
  EXPECT_EQ(check_velocity_command(c.data(), c.size()), WireCheck::Ok);
}

TEST(MsgGuard, EveryTruncationIsRefused) {
  const auto s = state("harness");
  for (std::size_t k = 0; k < s.size(); ++k) EXPECT_NE(check_vehicle_state(s.data(), k, kSource), WireCheck::Ok) << k;
  const auto p = path(5, "name");
  for (std::size_t k = 0; k < p.size(); ++k) EXPECT_NE(path_check({p.begin(), p.begin() + static_cast<long>(k)}), WireCheck::Ok) << k;
  const auto c = encode(quadpath_msgs::velocity_command_t{});
  for (std::size_t k = 0; k < c.size(); ++k) EXPECT_NE(check_velocity_command(c.data(), k), WireCheck::Ok) << k;
}

TEST(MsgGuard, BytesAfterTheMessageAndOtherTypesAreRefused) {
  auto s = state("x");
  s.push_back(0);
  EXPECT_EQ(check_vehicle_state(s.data(), s.size(), kSource), WireCheck::Oversized);
  auto c = encode(quadpath_msgs::velocity_command_t{});
  c.push_back(0);
  EXPECT_EQ(check_velocity_command(c.data(), c.size()), WireCheck::Oversized);
  const auto p = path(2, "p");
  EXPECT_EQ(check_vehicle_state(p.data(), p.size(), kSource), WireCheck::WrongType);
  EXPECT_EQ(path_check(state("x")), WireCheck::WrongType);
  EXPECT_EQ(check_velocity_command(p.data(), p.size()), WireCheck::WrongType);
}

TEST(MsgGuard, StateSourceLengthsAreChecked) {
  auto b = state("harness");
  const std::size_t at = b.size() - std::string("harness").size() - 5;  // the int32 length before the characters
  put_be32(b, at, 0);  // the generated decoder throws std::length_error on this
  EXPECT_EQ(check_vehicle_state(b.data(), b.size(), kSource), WireCheck::BadLength);
  put_be32(b, at, -5);
  EXPECT_EQ(check_vehicle_state(b.data(), b.size(), kSource), WireCheck::BadLength);
  put_be32(b, at, 0x7FFFFFF0);
  EXPECT_EQ(check_vehicle_state(b.data(), b.size(), kSource), WireCheck::TooLarge);
  put_be32(b, at, 100);
  EXPECT_EQ(check_vehicle_state(b.data(), b.size(), kSource), WireCheck::Truncated);
  const auto big = state(std::string(kSource + 1, 'v'));  // well-formed, but decoding it would grow the string
  EXPECT_EQ(check_vehicle_state(big.data(), big.size(), kSource), WireCheck::TooLarge);
}

TEST(MsgGuard, PathPointCountsAreCheckedBeforeAnythingIsAllocated) {
  auto b = path(3, "p");
  put_be32(b, kCountOffset, 1 << 28);  // the crash of issue 8: 2 GB resized, then 8 * n overflows the int check
  EXPECT_EQ(path_check(b, 1 << 30), WireCheck::Truncated);
  EXPECT_EQ(path_check(b), WireCheck::TooLarge);
  put_be32(b, kCountOffset, -1);
  EXPECT_EQ(path_check(b), WireCheck::BadLength);
  put_be32(b, kCountOffset, 2147483647);
  EXPECT_EQ(path_check(b, 2147483647), WireCheck::Truncated);
  put_be32(b, kCountOffset, 4);  // one point more than sent
  EXPECT_EQ(path_check(b), WireCheck::Truncated);
  put_be32(b, kCountOffset, 2);  // one point fewer: the name length is read from inside the arrays
  EXPECT_NE(path_check(b), WireCheck::Ok);
  const auto over = path(kMaxPoints + 1, "p");
  EXPECT_EQ(path_check(over), WireCheck::TooLarge);
  const auto long_name = path(2, std::string(kName + 1, 'n'));
  EXPECT_EQ(path_check(long_name), WireCheck::TooLarge);
}

TEST(MsgGuard, TheLargestAcceptedPathIsExactlyTheBufferSizeGiven) {
  // quadpath-node stages a path_t that passed the check into a buffer of max_path_bytes() (path_builder.hpp).
  const auto largest = path(kMaxPoints, std::string(kName, 'n'));
  EXPECT_EQ(path_check(largest), WireCheck::Ok);
  EXPECT_EQ(largest.size(), quadpath::apps::max_path_bytes(kMaxPoints, kName));
  EXPECT_LT(path(kMaxPoints - 1, "p").size(), quadpath::apps::max_path_bytes(kMaxPoints, kName));
  EXPECT_EQ(path(0, "").size(), quadpath::apps::max_path_bytes(0, 0));
}

TEST(MsgGuard, WhateverIsAcceptedDecodesExactlyWithoutThrowing) {
  // Random corruption of valid messages (fixed seed): a datagram the check accepts must decode to exactly its
  // size with the generated decoder, and never throw.
  std::mt19937 rng(8);
  const auto s0 = state("harness");
  const auto p0 = path(4, "name");
  int accepted = 0;
  for (int k = 0; k < 20000; ++k) {
    auto s = s0;
    auto p = p0;
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips; ++f) {
      s[rng() % s.size()] = static_cast<uint8_t>(rng());
      p[rng() % p.size()] = static_cast<uint8_t>(rng());
    }
    if (check_vehicle_state(s.data(), s.size(), kSource) == WireCheck::Ok) {
      quadpath_msgs::vehicle_state_t m;
      int got = -1;
      EXPECT_NO_THROW(got = m.decode(s.data(), 0, static_cast<int>(s.size())));
      EXPECT_EQ(got, static_cast<int>(s.size()));
      EXPECT_LE(m.source.size(), kSource);
      ++accepted;
    }
    if (path_check(p) == WireCheck::Ok) {
      quadpath_msgs::path_t m;
      int got = -1;
      EXPECT_NO_THROW(got = m.decode(p.data(), 0, static_cast<int>(p.size())));
      EXPECT_EQ(got, static_cast<int>(p.size()));
      EXPECT_LE(m.num_points, kMaxPoints);
      ++accepted;
    }
  }
  EXPECT_GT(accepted, 1000);  // flips in the numbers keep most messages well-formed
}

TEST(MsgGuard, ChecksAllocateNothing) {
  const auto s = state("harness");
  const auto p = path(10, "name");
  const auto c = encode(quadpath_msgs::velocity_command_t{});
  (void)check_vehicle_state(s.data(), s.size(), kSource);  // first use of each type's hash
  (void)path_check(p);
  (void)check_velocity_command(c.data(), c.size());
  const std::size_t before = quadpath::test::allocation_count();
  for (int i = 0; i < 100; ++i) {
    (void)check_vehicle_state(s.data(), s.size(), kSource);
    (void)path_check(p);
    (void)check_velocity_command(c.data(), c.size());
  }
  EXPECT_EQ(quadpath::test::allocation_count(), before);
}
