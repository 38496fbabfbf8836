// The ranks of a distributed job (the offline side only: data generation and training; the
// runtime never sees this). One interface, two implementations:
//   - the single process (always built): size 1, every collective a local copy;
//   - MPI (built when CMake finds MPI, TOPOPLAN_WITH_MPI): MPI_COMM_WORLD of `mpirun -np P`.
// A command opens the world once (open_world) and hands the communicator to the libraries; a
// library given none works as the single process does.
//
// Collectives are blocking and every rank calls them in the same order. MPI errors are returned
// (MPI_ERRORS_RETURN), not fatal: a failed collective is TP_ERR_IO naming the rank and the call,
// and the caller ends the job with abort_job() (a rank that stops calling would leave the others
// waiting). Open MPI's mpirun itself ends every rank when one dies (docs/scale-out.md).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "topoplan/core/error.h"

namespace tp::dist {

class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  // "single process" or "MPI (Open MPI v4.1.4)": for logs and run.json
  virtual std::string describe() const = 0;

  // Every rank sends send_counts[r] floats (consecutive in `send`, in rank order) to rank r and
  // receives recv_counts[r] floats from rank r (consecutive in `recv`, in rank order).
  virtual Status all_to_all(const float* send, const std::vector<int>& send_counts, float* recv,
                            const std::vector<int>& recv_counts, ErrorDetail* detail) = 0;
  // Every rank contributes counts[rank()] floats; `recv` receives every rank's, in rank order.
  virtual Status all_gather(const float* send, float* recv, const std::vector<int>& counts, ErrorDetail* detail) = 0;
  // The same for `count` doubles from every rank (recv: size() * count).
  virtual Status all_gather(const double* send, std::size_t count, double* recv, ErrorDetail* detail) = 0;
  // Every rank contributes `mine` (any length, bytes); (*all)[r] receives rank r's.
  virtual Status all_gather(const std::string& mine, std::vector<std::string>* all, ErrorDetail* detail) = 0;
  // `bytes` bytes of `data` from rank `root` to every rank.
  virtual Status broadcast(void* data, std::size_t bytes, int root, ErrorDetail* detail) = 0;
  virtual Status barrier(ErrorDetail* detail) = 0;
  // Ends every rank of the job with `code` (MPI_Abort), after `message` went to stderr; the single
  // process exits with `code`.
  [[noreturn]] virtual void abort_job(int code, const std::string& message) = 0;

  // A collective that waits longer than `seconds` for the other ranks ends this rank with a
  // message (then the launcher ends the job): a rank that hangs instead of dying is found.
  // 0: no limit (the default). The single process never waits.
  virtual void set_wait_limit(double seconds) { (void)seconds; }

  // Seconds spent inside collectives so far (waiting for other ranks included).
  double comm_seconds() const { return comm_seconds_; }

 protected:
  double comm_seconds_ = 0.0;
};

// The single process: rank 0 of 1.
std::unique_ptr<Communicator> single_process();

// True when this process was started by an MPI launcher (mpirun / mpiexec / srun), read from
// the launcher's environment (OMPI_COMM_WORLD_SIZE, PMIX_RANK, PMI_SIZE); *size (nullable) gets
// the job's size when the launcher says it (else 0).
bool launched_by_mpi(int* size);

// The job this process belongs to: MPI_COMM_WORLD when started by an MPI launcher and built with
// MPI, else the single process. Under a launcher with more than one rank in a build without MPI:
// TP_ERR_UNSUPPORTED (every rank would do the whole job). Call once per process (MPI_Init; the
// communicator's destructor calls MPI_Finalize).
Status open_world(std::unique_ptr<Communicator>* out, ErrorDetail* detail);

// Whether this build has the MPI communicator.
bool built_with_mpi();

}  // namespace tp::dist
