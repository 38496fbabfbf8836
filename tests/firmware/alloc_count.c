/* Heap allocations counted on the board: the firmware links with --wrap for each allocator entry
 * the runtime can reach (operator new calls malloc; newlib's stdio uses its _r variants, which
 * are not the runtime's), and the heap's bytes in use (newlib's mallinfo). On the host neither
 * is kept (-1). */
#include <stddef.h>

#if defined(TOPOPLAN_COUNT_ALLOCATIONS)
#include <malloc.h>

static long allocations;
void* __real_malloc(size_t size);
void* __real_calloc(size_t count, size_t size);
void* __real_realloc(void* p, size_t size);
void* __real_memalign(size_t alignment, size_t size);
void* __wrap_malloc(size_t size) { ++allocations; return __real_malloc(size); }
void* __wrap_calloc(size_t count, size_t size) { ++allocations; return __real_calloc(count, size); }
void* __wrap_realloc(void* p, size_t size) { ++allocations; return __real_realloc(p, size); }
void* __wrap_memalign(size_t alignment, size_t size) { ++allocations; return __real_memalign(alignment, size); }
long firmware_allocations(void) { return allocations; }
long firmware_heap_bytes(void) { return (long)mallinfo().uordblks; }
#else
long firmware_allocations(void) { return -1; }
long firmware_heap_bytes(void) { return -1; }
#endif
