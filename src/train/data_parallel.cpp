#include "train/data_parallel.h"

#include <chrono>
#include <cstdlib>
#include <string>

namespace tp::train {
namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

DataParallel::DataParallel(dist::Communicator* comm, int threads)
    : own_(comm ? nullptr : dist::single_process()), comm_(comm ? comm : own_.get()), threads_(threads) {}

void DataParallel::begin_step() { step_start_ = now_s(); }

double DataParallel::end_step(const std::vector<float*>& grads, std::size_t n, const std::vector<double>& losses,
                              int items, int64_t step, const char* what) {
  ErrorDetail d;
  const double t0 = now_s();
  // (a barrier first: the time waiting for the slowest rank apart from the reduction's own)
  if (ranks() > 1 && comm_->barrier(&d) != TP_OK) abort(what, step, d);
  const double t1 = now_s();
  double loss = 0.0;
  if (sum_.run(*comm_, grads, n, grads[0], &d) != TP_OK || dist::ordered_sum(*comm_, losses, &loss, &d) != TP_OK)
    abort(what, step, d);
  const double t2 = now_s();
  // this rank's share of the batch: the positions q with q % W in [rank * T, rank * T + T)
  for (int q = 0; q < items; ++q)
    if (q % global_workers() / threads_ == rank()) ++timing_.items;
  ++timing_.steps;
  timing_.wait_s += t1 - t0;
  timing_.reduce_s += t2 - t1;
  timing_.step_s += t2 - step_start_;
  return loss;
}

void DataParallel::sum_in_order(const std::vector<float*>& local, const std::vector<int>& owners, std::size_t n,
                                float* out, int64_t step, const char* what) {
  ErrorDetail d;
  const double t0 = now_s();
  if (ranks() > 1 && comm_->barrier(&d) != TP_OK) abort(what, step, d);
  const double t1 = now_s();
  if (sum_.run(*comm_, local, owners, n, out, &d) != TP_OK) abort(what, step, d);
  timing_.wait_s += t1 - t0;
  timing_.reduce_s += now_s() - t1;
}

void DataParallel::finish_step(int64_t items) {
  ++timing_.steps;
  timing_.items += items;
  timing_.step_s += now_s() - step_start_;
}

bool DataParallel::stop_requested(const std::function<bool()>& should_stop) {
  if (!should_stop) return false;
  uint8_t stop = rank() == 0 && should_stop() ? 1 : 0;
  ErrorDetail d;
  if (comm_->broadcast(&stop, 1, 0, &d) != TP_OK) abort("stop decision", -1, d);
  return stop != 0;
}

void DataParallel::abort(const char* what, int64_t step, const ErrorDetail& d) {
  comm_->abort_job(1, std::string("topoplan: ") + what + (step >= 0 ? " step " + std::to_string(step) : "") +
                          ": " + d.text);
  std::abort();  // (abort_job does not return)
}

}  // namespace tp::train
