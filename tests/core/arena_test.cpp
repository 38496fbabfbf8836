#include "topoplan/core/arena.h"

#include <gtest/gtest.h>

namespace tp {
namespace {

TEST(Arena, AlignsAndCounts) {
  Arena counting(nullptr, 0);
  EXPECT_EQ(counting.allocate(10), nullptr);
  EXPECT_EQ(counting.allocate(100), nullptr);
  EXPECT_EQ(counting.high_water(), 64u + 128u);
  AlignedBuffer mem = allocate_aligned(counting.high_water());
  Arena a(mem.get(), counting.high_water());
  void* p = a.allocate(10);
  void* q = a.allocate(100);
  ASSERT_NE(p, nullptr);
  ASSERT_NE(q, nullptr);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(q) % 64, 0u);
  EXPECT_EQ(static_cast<uint8_t*>(q) - static_cast<uint8_t*>(p), 64);
  EXPECT_EQ(a.allocate(1), nullptr);
  EXPECT_TRUE(a.exhausted());
  a.reset();
  EXPECT_FALSE(a.exhausted());
  EXPECT_EQ(a.allocate(10), p);
  const std::size_t mark = a.used();
  a.allocate(64);
  a.release_to(mark);
  EXPECT_EQ(a.used(), mark);
}

}  // namespace
}  // namespace tp
