// WorkerPool / SpinBarrier: every worker runs each job once, the caller as worker 0, sleeping
// workers wake for the next run, runs of far-apart workers finish, and a run allocates nothing.
#include "topoplan/core/worker_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "common/alloc_counter.h"

namespace tp {
namespace {

struct Counts {
  std::vector<std::atomic<int>> runs;
  std::thread::id caller;
  bool caller_is_worker0 = false;
  explicit Counts(int n) : runs(std::size_t(n)) {}
};

void count_job(void* context, int worker) {
  auto* c = static_cast<Counts*>(context);
  c->runs[std::size_t(worker)].fetch_add(1);
  if (worker == 0) c->caller_is_worker0 = std::this_thread::get_id() == c->caller;
}

TEST(WorkerPool, EveryWorkerRunsEachJobOnceTheCallerIsWorkerZero) {
  for (int threads : {0, 1, 2, 3}) {
    WorkerPool pool;
    ASSERT_TRUE(pool.start(threads));
    const int size = threads < 1 ? 1 : threads;
    EXPECT_EQ(pool.size(), size);
    if (size > 1) {
      EXPECT_FALSE(pool.start(threads)) << "a pool with workers starts no second set";
    }
    Counts counts(size);
    counts.caller = std::this_thread::get_id();
    for (int r = 0; r < 200; ++r) pool.run(count_job, &counts);
    for (int t = 0; t < size; ++t) EXPECT_EQ(counts.runs[std::size_t(t)].load(), 200) << t;
    EXPECT_TRUE(counts.caller_is_worker0);
  }
}

TEST(WorkerPool, WorkersThatFellAsleepWakeForEachRun) {
  WorkerPool pool;
  ASSERT_TRUE(pool.start(3));
  Counts counts(3);
  counts.caller = std::this_thread::get_id();
  for (int r = 0; r < 5; ++r) {
    // long past the spin: the workers are asleep on the condition variable when the run comes
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    pool.run(count_job, &counts);
    for (int t = 0; t < 3; ++t) ASSERT_EQ(counts.runs[std::size_t(t)].load(), r + 1) << "worker " << t << ", run " << r;
  }
}

struct Phases {
  SpinBarrier barrier;
  std::atomic<int> first{0};
  std::atomic<int> seen_after{0};
  int total = 0;
};

void slow_worker_job(void* context, int worker) {
  auto* p = static_cast<Phases*>(context);
  // worker 1 comes late: the others meet it at the barrier, the caller then sleeps in run()
  if (worker == 1) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  p->first.fetch_add(1);
  p->barrier.wait();
  p->seen_after.fetch_add(p->first.load() == p->total ? 1 : 0);
  if (worker == 1) std::this_thread::sleep_for(std::chrono::milliseconds(5));
}

TEST(WorkerPool, BarrierSeparatesPhasesAndLateWorkersFinish) {
  WorkerPool pool;
  ASSERT_TRUE(pool.start(3));
  Phases p;
  p.total = 3;
  p.barrier.reset(3);
  for (int r = 0; r < 5; ++r) {
    p.first = 0;
    p.seen_after = 0;
    pool.run(slow_worker_job, &p);
    EXPECT_EQ(p.seen_after.load(), 3) << "a worker passed the barrier before all had arrived";
  }
}

void nothing(void*, int) {}

TEST(WorkerPool, RunAllocatesNothing) {
  if (!test::allocation_counting_available()) GTEST_SKIP() << "allocation counting unavailable";
  WorkerPool pool;
  ASSERT_TRUE(pool.start(2));
  pool.run(nothing, nullptr);
  const long before = test::allocations();
  for (int r = 0; r < 100; ++r) pool.run(nothing, nullptr);
  EXPECT_EQ(test::allocations(), before);
}

}  // namespace
}  // namespace tp
