#include "topoplan/core/arena.h"

#include <cstdlib>
#if defined(TOPOPLAN_BARE_METAL)
#include <malloc.h>
#endif

namespace tp {

void* Arena::allocate(std::size_t bytes) {
  const std::size_t start = (used_ + kAlignment - 1) & ~(kAlignment - 1);
  const std::size_t rounded = (bytes + kAlignment - 1) & ~(kAlignment - 1);
  const std::size_t end = start + rounded;
  if (end > high_water_) high_water_ = end;
  if (base_ == nullptr || end > capacity_) {
    if (base_ != nullptr) exhausted_ = true;
    used_ = end;  // counting arenas keep counting
    return nullptr;
  }
  used_ = end;
  return base_ + start;
}

void AlignedFree::operator()(void* p) const { std::free(p); }

AlignedBuffer allocate_aligned(std::size_t bytes) {
  const std::size_t rounded = (bytes + Arena::kAlignment - 1) & ~(Arena::kAlignment - 1);
  const std::size_t size = rounded == 0 ? Arena::kAlignment : rounded;
#if defined(TOPOPLAN_BARE_METAL)
  void* p = memalign(Arena::kAlignment, size);  // newlib's aligned_alloc needs a posix_memalign it lacks
#else
  void* p = std::aligned_alloc(Arena::kAlignment, size);
#endif
  return AlignedBuffer(static_cast<uint8_t*>(p));
}

}  // namespace tp
