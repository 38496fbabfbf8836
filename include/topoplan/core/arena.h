// Scratch memory sized up front: a bump allocator over one block (caller memory or owned).
// Every forward pass plans its scratch once (a dry run with a null base counts the bytes), so
// steady-state inference never allocates (TFLite Micro's arena, MuJoCo's stack).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>

#include "topoplan/core/mat_view.h"

namespace tp {

class Arena {
 public:
  static constexpr std::size_t kAlignment = 64;

  Arena() = default;
  // Uses caller memory; `base` must stay valid while the arena is used. A null base makes a
  // counting arena: allocations return null but `high_water()` tells how much they needed.
  Arena(void* base, std::size_t capacity) : base_(static_cast<uint8_t*>(base)), capacity_(capacity) {}

  // Returns 64-byte aligned memory or nullptr when the arena is exhausted (or counting).
  void* allocate(std::size_t bytes);
  float* floats(std::size_t count) { return static_cast<float*>(allocate(count * sizeof(float))); }
  MutMatView matrix(int rows, int cols) { return MutMatView{floats(std::size_t(rows) * cols), rows, cols}; }

  std::size_t used() const { return used_; }
  std::size_t high_water() const { return high_water_; }
  std::size_t capacity() const { return capacity_; }
  bool exhausted() const { return exhausted_; }
  bool counting() const { return base_ == nullptr; }
  // True when `bytes` more fit (a counting arena has no room): the check every network call
  // makes before it carves its scratch.
  bool has_room(std::size_t bytes) const {
    return !counting() && capacity_ >= used_ && capacity_ - used_ >= bytes;
  }
  // Frees everything allocated after `mark` (a value returned by used()).
  void release_to(std::size_t mark) { used_ = mark; }
  void reset() { used_ = 0; exhausted_ = false; }

 private:
  uint8_t* base_ = nullptr;
  std::size_t capacity_ = 0;
  std::size_t used_ = 0;
  std::size_t high_water_ = 0;
  bool exhausted_ = false;
};

// A heap block with 64-byte alignment, for states that own their memory.
struct AlignedFree {
  void operator()(void* p) const;
};
using AlignedBuffer = std::unique_ptr<uint8_t, AlignedFree>;
AlignedBuffer allocate_aligned(std::size_t bytes);

}  // namespace tp
