// Heap allocation counting for the test executables: malloc, calloc, realloc, the aligned
// allocators (and so operator new, Eigen and libraries) are interposed in every test binary, so
// a test can prove that a code path allocates nothing:
//
//   if (!tp::test::allocation_counting_available()) GTEST_SKIP() << "...";
//   const long before = tp::test::allocations();
//   ... hot path ...
//   EXPECT_EQ(tp::test::allocations(), before);
//
// Under AddressSanitizer (which owns malloc) counting is unavailable. Setting the environment
// variable TOPOPLAN_TRAP_ALLOCATION=1 inside a tp::test::TrapAllocations scope stops the
// program at the first allocation, for a debugger's backtrace.
#pragma once

namespace tp::test {

bool allocation_counting_available();
long allocations();  // malloc-family calls so far in this process
long frees();        // free() of non-null pointers so far
long allocated_bytes();  // bytes those calls asked for
long live_bytes();       // heap bytes held now (usable sizes of the blocks not freed)

// While alive (and TOPOPLAN_TRAP_ALLOCATION is set), an allocation traps.
class TrapAllocations {
 public:
  TrapAllocations();
  ~TrapAllocations();
};

}  // namespace tp::test
