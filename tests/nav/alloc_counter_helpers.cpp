// Replaces the global operator new of test_nav to count allocations.
#include <cstdlib>
#include <new>

#include "alloc_counter.h"

namespace tp::test {
std::atomic<long> g_nav_allocations{0};
}

void* operator new(std::size_t size) {
  tp::test::g_nav_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
