#pragma once

#include <atomic>

namespace tp::test {
extern std::atomic<long> g_allocations;
inline long allocations() { return g_allocations.load(std::memory_order_relaxed); }
}  // namespace tp::test
