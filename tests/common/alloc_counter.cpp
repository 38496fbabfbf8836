#include "common/alloc_counter.h"

#include <atomic>
#include <cstddef>
#include <cstdlib>

#include <malloc.h>

// the sanitizers bring their own malloc: no interposition (the counting tests skip themselves)
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define TOPOPLAN_INTERPOSE_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define TOPOPLAN_INTERPOSE_MALLOC 0
#endif
#endif
#ifndef TOPOPLAN_INTERPOSE_MALLOC
#define TOPOPLAN_INTERPOSE_MALLOC 1
#endif

namespace {
std::atomic<long> g_allocations{0};
std::atomic<long> g_frees{0};
std::atomic<long> g_bytes{0};
std::atomic<long> g_live{0};  // usable bytes of the blocks not freed yet
std::atomic<int> g_trap_depth{0};

void count_allocation(size_t bytes) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  g_bytes.fetch_add(long(bytes), std::memory_order_relaxed);
  if (g_trap_depth.load(std::memory_order_relaxed) > 0) {
    static const bool trap = std::getenv("TOPOPLAN_TRAP_ALLOCATION") != nullptr;
    if (trap) __builtin_trap();
  }
}
}  // namespace

namespace tp::test {
bool allocation_counting_available() { return TOPOPLAN_INTERPOSE_MALLOC != 0; }
long allocations() { return g_allocations.load(std::memory_order_relaxed); }
long frees() { return g_frees.load(std::memory_order_relaxed); }
long allocated_bytes() { return g_bytes.load(std::memory_order_relaxed); }
long live_bytes() { return g_live.load(std::memory_order_relaxed); }
TrapAllocations::TrapAllocations() { g_trap_depth.fetch_add(1); }
TrapAllocations::~TrapAllocations() { g_trap_depth.fetch_sub(1); }
}  // namespace tp::test

#if TOPOPLAN_INTERPOSE_MALLOC
// glibc lets a program define the malloc family; the __libc_ entry points are the real ones
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void __libc_free(void*);

static void* live(void* p) {
  if (p != nullptr) g_live.fetch_add(long(malloc_usable_size(p)), std::memory_order_relaxed);
  return p;
}
void* malloc(size_t n) {
  count_allocation(n);
  return live(__libc_malloc(n));
}
void* calloc(size_t a, size_t b) {
  count_allocation(a * b);
  return live(__libc_calloc(a, b));
}
void* realloc(void* p, size_t n) {
  count_allocation(n);
  if (p != nullptr) g_live.fetch_sub(long(malloc_usable_size(p)), std::memory_order_relaxed);
  return live(__libc_realloc(p, n));
}
void* aligned_alloc(size_t align, size_t n) {
  count_allocation(n);
  return live(__libc_memalign(align, n));
}
void* memalign(size_t align, size_t n) {
  count_allocation(n);
  return live(__libc_memalign(align, n));
}
int posix_memalign(void** out, size_t align, size_t n) {
  count_allocation(n);
  *out = live(__libc_memalign(align, n));
  return *out ? 0 : 12;  // ENOMEM
}
void free(void* p) {
  if (p != nullptr) {
    g_frees.fetch_add(1, std::memory_order_relaxed);
    g_live.fetch_sub(long(malloc_usable_size(p)), std::memory_order_relaxed);
  }
  __libc_free(p);
}
}
#endif
