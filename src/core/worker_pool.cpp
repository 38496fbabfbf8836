#include "topoplan/core/worker_pool.h"

#if TP_HAS_THREADS

#if defined(__x86_64__) || defined(_M_X64)
#include <immintrin.h>
#endif

namespace tp {
namespace {

constexpr int kSpins = 20000;

inline void cpu_relax() {
#if defined(__x86_64__) || defined(_M_X64)
  _mm_pause();
#endif
}

}  // namespace

WorkerPool::~WorkerPool() { stop(); }

bool WorkerPool::start(int threads) {
  if (!threads_.empty()) return false;
  try {
    threads_.reserve(std::size_t(threads > 1 ? threads - 1 : 0));
    // a restarted pool's workers wait for the next run, not the last one
    const uint64_t current = generation_.load(std::memory_order_relaxed);
    for (int t = 1; t < threads; ++t) threads_.emplace_back([this, t, current] { loop(t, current); });
  } catch (...) {  // std::system_error, std::bad_alloc: the runtime lets no exception escape
    stop();
    return false;
  }
  return true;
}

void WorkerPool::run(Job job, void* context) {
  if (threads_.empty()) {
    job(context, 0);
    return;
  }
  // the job is published before the generation (release): a spinning worker that sees the new
  // generation reads it without the lock; one that sleeps is woken under the lock
  job_ = job;
  context_ = context;
  pending_.store(int(threads_.size()), std::memory_order_relaxed);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    generation_.fetch_add(1, std::memory_order_release);
  }
  wake_.notify_all();
  job(context, 0);
  for (int i = 0; i < kSpins && pending_.load(std::memory_order_acquire) != 0; ++i) cpu_relax();
  if (pending_.load(std::memory_order_acquire) != 0) {
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return pending_.load(std::memory_order_acquire) == 0; });
  }
}

void WorkerPool::loop(int worker, uint64_t seen) {
  for (;;) {
    Job job;
    void* context;
    // the next run usually comes within microseconds: watch for it before sleeping
    for (int i = 0; i < kSpins && generation_.load(std::memory_order_acquire) == seen; ++i) cpu_relax();
    if (generation_.load(std::memory_order_acquire) == seen) {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stopping_ || generation_.load(std::memory_order_relaxed) != seen; });
      if (stopping_) return;
    }
    seen = generation_.load(std::memory_order_acquire);
    job = job_;
    context = context_;
    job(context, worker);
    if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
      // under the lock, so that a caller between its check and its sleep cannot miss this
      std::lock_guard<std::mutex> lock(mutex_);
      done_.notify_one();
    }
  }
}

void WorkerPool::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  for (std::thread& t : threads_) t.join();
  threads_.clear();
  stopping_ = false;
}

void SpinBarrier::reset(int total) {
  total_ = total;
  count_.store(0);
}

void SpinBarrier::wait() {
  if (total_ <= 1) return;
  const int phase = phase_.load(std::memory_order_acquire);
  if (count_.fetch_add(1, std::memory_order_acq_rel) + 1 == total_) {
    count_.store(0, std::memory_order_relaxed);
    phase_.store(phase + 1, std::memory_order_release);
    return;
  }
  // spin briefly, then yield: the waits inside a pass are short, but the machine may be shared
  for (int i = 0; phase_.load(std::memory_order_acquire) == phase; ++i) {
    if (i < kSpins) cpu_relax();
    else std::this_thread::yield();
  }
}

}  // namespace tp

#endif  // TP_HAS_THREADS
