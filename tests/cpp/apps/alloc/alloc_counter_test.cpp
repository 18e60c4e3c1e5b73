// alloc_counter.cpp: every heap entry point of the counting thread is counted, the aligned ones included
// (a loop allocation through aligned_alloc or an over-aligned new must not go unseen).
#include <gtest/gtest.h>
#include <malloc.h>

#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <thread>

namespace quadpath::apps {
extern std::atomic<int64_t> g_heap_allocations;
extern thread_local bool g_count_allocations;
}  // namespace quadpath::apps

namespace {

using quadpath::apps::g_count_allocations;
using quadpath::apps::g_heap_allocations;

void* volatile g_sink = nullptr;  // keeps the compiler from eliding an allocation it can see freed

struct alignas(64) OverAligned {
  double v[8];
};

template <typename F>
int64_t counted(F&& f) {
  const int64_t before = g_heap_allocations.load();
  g_count_allocations = true;
  f();
  g_count_allocations = false;
  return g_heap_allocations.load() - before;
}

TEST(AllocCounter, CountsMallocCallocRealloc) {
  EXPECT_EQ(counted([] { g_sink = std::malloc(16); }), 1);
  std::free(g_sink);
  EXPECT_EQ(counted([] { g_sink = std::calloc(4, 8); }), 1);
  EXPECT_EQ(counted([] { g_sink = std::realloc(g_sink, 4096); }), 1);
  std::free(g_sink);
}

TEST(AllocCounter, CountsTheAlignedEntryPoints) {
  EXPECT_EQ(counted([] { g_sink = std::aligned_alloc(64, 128); }), 1);
  ASSERT_NE(g_sink, nullptr);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(g_sink) % 64, 0u);
  std::free(g_sink);
  void* p = nullptr;
  EXPECT_EQ(counted([&p] { EXPECT_EQ(posix_memalign(&p, 128, 256), 0); }), 1);
  ASSERT_NE(p, nullptr);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(p) % 128, 0u);
  std::free(p);
  void* q = nullptr;
  EXPECT_EQ(posix_memalign(&q, 3, 16), EINVAL);  // not a power of two
  EXPECT_EQ(counted([] { g_sink = memalign(256, 64); }), 1);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(g_sink) % 256, 0u);
  std::free(g_sink);
}

TEST(AllocCounter, CountsPlainAndAlignedOperatorNew) {
  EXPECT_EQ(counted([] { g_sink = new int(3); }), 1);
  delete static_cast<int*>(g_sink);
  EXPECT_EQ(counted([] { g_sink = new OverAligned(); }), 1);  // operator new(size_t, align_val_t)
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(g_sink) % 64, 0u);
  delete static_cast<OverAligned*>(g_sink);
  EXPECT_EQ(counted([] { g_sink = new OverAligned[3]; }), 1);
  delete[] static_cast<OverAligned*>(g_sink);
}

TEST(AllocCounter, OnlyTheCountingThreadCounts) {
  std::atomic<int> stage{0};
  std::thread t([&stage] {
    while (stage.load() == 0) {
    }
    for (int i = 0; i < 100; ++i) {
      void* p = std::malloc(32);
      g_sink = p;
      std::free(p);
    }
    stage.store(2);
  });
  // The other thread allocates 100 times while this one counts: none of them is this thread's.
  const int64_t n = counted([&stage] {
    stage.store(1);
    while (stage.load() != 2) {
    }
  });
  t.join();
  EXPECT_EQ(n, 0);
}

}  // namespace
