// The MPI communicator: MPI_COMM_WORLD with errors returned (MPI_ERRORS_RETURN), only the main
// thread calling MPI (MPI_THREAD_FUNNELED: the trainers' worker threads never do).
#include <mpi.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <thread>
#include <unistd.h>

#include "dist/communicator.h"

namespace tp::dist {
namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// the line a rank prints when the launcher ends it (mpirun sends SIGTERM to every rank once one
// died or the job was stopped); written with write(2), the one call a signal handler may make
char g_term_message[256];
std::size_t g_term_length = 0;
extern "C" void on_terminate(int sig) {
  if (g_term_length > 0) {
    ssize_t ignored = write(2, g_term_message, g_term_length);
    (void)ignored;
  }
  _exit(128 + sig);
}

class MpiWorld final : public Communicator {
 public:
  MpiWorld() {
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
    char version[MPI_MAX_LIBRARY_VERSION_STRING];
    int len = 0;
    MPI_Get_library_version(version, &len);
    library_.assign(version, std::size_t(len));
    const auto end = library_.find_first_of(",\n");
    if (end != std::string::npos) library_.resize(end);
    std::snprintf(g_term_message, sizeof(g_term_message),
                  "topoplan: rank %d of %d: ended by the MPI launcher (a rank died or the job was stopped); only "
                  "rank 0 writes checkpoints, each atomically, so the last one is intact: rerun with --resume\n",
                  rank_, size_);
    g_term_length = std::strlen(g_term_message);
    std::signal(SIGTERM, on_terminate);
  }
  ~MpiWorld() override {
    if (watchdog_.joinable()) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        quit_ = true;
      }
      wake_.notify_all();
      watchdog_.join();
    }
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (!finalized) MPI_Finalize();
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }
  std::string describe() const override { return "MPI (" + library_ + ")"; }
  void set_wait_limit(double seconds) override {
    limit_s_ = seconds;
    if (seconds > 0 && !watchdog_.joinable()) watchdog_ = std::thread([this]() { watch(); });
  }

  Status all_to_all(const float* send, const std::vector<int>& send_counts, float* recv,
                    const std::vector<int>& recv_counts, ErrorDetail* detail) override {
    if (int(send_counts.size()) != size_ || int(recv_counts.size()) != size_)
      return fail(detail, TP_ERR_SIZE_MISMATCH, "all_to_all: one count per rank");
    displacements(send_counts, &send_displs_);
    displacements(recv_counts, &recv_displs_);
    const double t0 = enter("MPI_Alltoallv");
    const int rc = MPI_Alltoallv(send, send_counts.data(), send_displs_.data(), MPI_FLOAT, recv, recv_counts.data(),
                                 recv_displs_.data(), MPI_FLOAT, MPI_COMM_WORLD);
    leave(t0);
    return check(rc, "MPI_Alltoallv", detail);
  }
  Status all_gather(const float* send, float* recv, const std::vector<int>& counts, ErrorDetail* detail) override {
    if (int(counts.size()) != size_) return fail(detail, TP_ERR_SIZE_MISMATCH, "all_gather: one count per rank");
    displacements(counts, &recv_displs_);
    const double t0 = enter("MPI_Allgatherv");
    const int rc = MPI_Allgatherv(send, counts[std::size_t(rank_)], MPI_FLOAT, recv, counts.data(),
                                  recv_displs_.data(), MPI_FLOAT, MPI_COMM_WORLD);
    leave(t0);
    return check(rc, "MPI_Allgatherv", detail);
  }
  Status all_gather(const double* send, std::size_t count, double* recv, ErrorDetail* detail) override {
    const double t0 = enter("MPI_Allgather");
    const int rc = MPI_Allgather(send, int(count), MPI_DOUBLE, recv, int(count), MPI_DOUBLE, MPI_COMM_WORLD);
    leave(t0);
    return check(rc, "MPI_Allgather", detail);
  }
  Status all_gather(const std::string& mine, std::vector<std::string>* all, ErrorDetail* detail) override {
    if (mine.size() > std::size_t(INT32_MAX))
      return fail(detail, TP_ERR_SIZE_OVERFLOW, "all_gather: %zu bytes pass MPI's int counts", mine.size());
    std::vector<int> sizes(static_cast<std::size_t>(size_));
    const int my_size = int(mine.size());
    double t0 = enter("MPI_Allgather");
    int rc = MPI_Allgather(&my_size, 1, MPI_INT, sizes.data(), 1, MPI_INT, MPI_COMM_WORLD);
    leave(t0);
    TP_RETURN_IF_ERROR(check(rc, "MPI_Allgather", detail));
    std::size_t total = 0;
    for (const int b : sizes) total += std::size_t(b);
    if (total > std::size_t(INT32_MAX))
      return fail(detail, TP_ERR_SIZE_OVERFLOW, "all_gather: %zu bytes in all pass MPI's int counts", total);
    displacements(sizes, &recv_displs_);
    std::string joined(total, '\0');
    t0 = enter("MPI_Allgatherv");
    rc = MPI_Allgatherv(mine.data(), my_size, MPI_BYTE, joined.data(), sizes.data(), recv_displs_.data(), MPI_BYTE,
                        MPI_COMM_WORLD);
    leave(t0);
    TP_RETURN_IF_ERROR(check(rc, "MPI_Allgatherv", detail));
    all->resize(std::size_t(size_));
    for (int r = 0; r < size_; ++r)
      (*all)[std::size_t(r)] = joined.substr(std::size_t(recv_displs_[std::size_t(r)]), std::size_t(sizes[std::size_t(r)]));
    return TP_OK;
  }
  Status broadcast(void* data, std::size_t bytes, int root, ErrorDetail* detail) override {
    const double t0 = enter("MPI_Bcast");
    const int rc = MPI_Bcast(data, int(bytes), MPI_BYTE, root, MPI_COMM_WORLD);
    leave(t0);
    return check(rc, "MPI_Bcast", detail);
  }
  Status barrier(ErrorDetail* detail) override {
    const double t0 = enter("MPI_Barrier");
    const int rc = MPI_Barrier(MPI_COMM_WORLD);
    leave(t0);
    return check(rc, "MPI_Barrier", detail);
  }
  [[noreturn]] void abort_job(int code, const std::string& message) override {
    std::fprintf(stderr, "%s\ntopoplan: rank %d of %d ends the MPI job (MPI_Abort)\n", message.c_str(), rank_, size_);
    std::fflush(stderr);
    MPI_Abort(MPI_COMM_WORLD, code);
    _exit(code);  // (MPI_Abort does not return)
  }

 private:
  static void displacements(const std::vector<int>& counts, std::vector<int>* displs) {
    displs->resize(counts.size());
    int at = 0;
    for (std::size_t r = 0; r < counts.size(); ++r) {
      (*displs)[r] = at;
      at += counts[r];
    }
  }
  // a collective's start and end, for the time spent and for the watchdog
  double enter(const char* call) {
    const double t = now_s();
    call_.store(call);
    since_.store(t);
    return t;
  }
  void leave(double t0) {
    since_.store(0.0);
    comm_seconds_ += now_s() - t0;
  }
  // (a thread of its own: the main thread is inside MPI when it matters) a collective waiting
  // past the limit ends this rank with a message; mpirun then ends the others
  void watch() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (!wake_.wait_for(lock, std::chrono::milliseconds(100), [this]() { return quit_; })) {
      const double since = since_.load();
      if (since > 0 && now_s() - since > limit_s_) {
        std::fprintf(stderr,
                     "topoplan: rank %d of %d: waited %.0f s in %s for the other ranks (the limit): a rank hangs or "
                     "is far slower; ending this rank so that the job ends; the last checkpoint (rank 0 writes "
                     "each atomically) is intact: rerun with --resume\n",
                     rank_, size_, now_s() - since, call_.load());
        std::fflush(stderr);
        _exit(1);
      }
    }
  }

  Status check(int rc, const char* call, ErrorDetail* detail) const {
    if (rc == MPI_SUCCESS) return TP_OK;
    char text[MPI_MAX_ERROR_STRING];
    int len = 0;
    MPI_Error_string(rc, text, &len);
    return fail(detail, TP_ERR_IO, "rank %d of %d: %s failed (%.*s): a rank is gone or unreachable", rank_, size_,
                call, len, text);
  }

  int rank_ = 0, size_ = 1;
  std::string library_;
  // the watchdog
  std::atomic<double> limit_s_{0.0};
  std::atomic<double> since_{0.0};  // when the current collective began; 0: none
  std::atomic<const char*> call_{""};
  std::thread watchdog_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool quit_ = false;
  std::vector<int> send_displs_, recv_displs_;
};

}  // namespace

Status open_mpi_world(std::unique_ptr<Communicator>* out, ErrorDetail* detail) {
  int initialized = 0;
  MPI_Initialized(&initialized);
  if (initialized) return fail(detail, TP_ERR_INVALID_ARGUMENT, "MPI is already initialised (open_world twice)");
  int provided = 0;
  if (MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided) != MPI_SUCCESS)
    return fail(detail, TP_ERR_IO, "MPI_Init_thread failed");
  // errors come back as codes (a message naming the rank and the call), not as an abort inside MPI
  MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
  out->reset(new MpiWorld());
  return TP_OK;
}

}  // namespace tp::dist
