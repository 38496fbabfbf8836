// A fixed pool of worker threads created once; run() executes fn(ctx, worker) on every worker
// (worker 0 is the calling thread) and returns when all are done. No allocation per run().
#pragma once

#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

namespace tp::train {

class ThreadPool {
 public:
  using Fn = void (*)(void* ctx, int worker);
  explicit ThreadPool(int threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int size() const { return threads_; }
  void run(Fn fn, void* ctx);

 private:
  void loop(int worker);
  int threads_;
  std::vector<std::thread> workers_;
  std::mutex mu_;
  std::condition_variable start_cv_, done_cv_;
  Fn fn_ = nullptr;
  void* ctx_ = nullptr;
  unsigned long generation_ = 0;
  int pending_ = 0;
  bool stop_ = false;
};

}  // namespace tp::train
