// Heap allocation counter of the test_nav executable (see alloc_counter_helpers.cpp), so tests
// can prove that a navigation step allocates nothing.
#pragma once

#include <atomic>

namespace tp::test {
extern std::atomic<long> g_nav_allocations;
inline long nav_allocations() { return g_nav_allocations.load(std::memory_order_relaxed); }
}  // namespace tp::test
