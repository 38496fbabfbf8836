// Worker threads owned by one object (a planner state, a trainer): no globals, threads made
// once by start(), nothing allocated by run(). The planner's passes and the trainer's batches
// both use it; the SpinBarrier lets the jobs of one run meet between the phases of a pass.
// Without threads (TP_HAS_THREADS 0, bare metal) a pool is the calling thread alone.
#pragma once

#include <cstdint>

#include "topoplan/core/platform.h"

#if TP_HAS_THREADS
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>
#endif

namespace tp {

#if TP_HAS_THREADS

// threads - 1 workers that sleep between runs; the calling thread is worker 0.
class WorkerPool {
 public:
  using Job = void (*)(void* context, int worker);

  WorkerPool() = default;
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // Starts threads - 1 workers (threads < 1 counts as 1) on a pool without workers; false on a
  // pool with workers, or, with none left running, when the system refuses a thread.
  bool start(int threads);
  int size() const { return int(threads_.size()) + 1; }

  // Runs job(context, t) for every worker t, worker 0 on the calling thread, and returns when
  // all are done. Both sides wait by spinning a little, then by sleeping: runs that follow each
  // other within microseconds (a planner pass's blocks, a batch of simulator steps) hand over
  // without a futex wake-up, and idle workers (a trainer between batches) sleep.
  void run(Job job, void* context);

 private:
  void loop(int worker, uint64_t seen);
  void stop();

  std::vector<std::thread> threads_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  Job job_ = nullptr;
  void* context_ = nullptr;
  std::atomic<uint64_t> generation_{0};
  bool stopping_ = false;
  std::atomic<int> pending_{0};
};

// Sense-reversing barrier for the `total` threads of one run; spins, then yields.
class SpinBarrier {
 public:
  void reset(int total);
  void wait();

 private:
  int total_ = 1;
  std::atomic<int> count_{0};
  std::atomic<int> phase_{0};
};

#else  // no threads: the same interface, every job on the caller

class WorkerPool {
 public:
  using Job = void (*)(void* context, int worker);
  // true for one thread (threads < 1 counts as 1), false for more
  bool start(int threads) { return threads <= 1; }
  int size() const { return 1; }
  void run(Job job, void* context) { job(context, 0); }
};

class SpinBarrier {
 public:
  void reset(int) {}
  void wait() {}
};

#endif

}  // namespace tp
