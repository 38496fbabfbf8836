// Counts heap allocations in the test_map executable, so tests can prove that the map and the
// planners allocate nothing after construction.
#include "alloc_counter.h"

#include <cstdlib>
#include <new>

namespace tp::test {
std::atomic<long> g_allocations{0};
}

void* operator new(std::size_t size) {
  tp::test::g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
