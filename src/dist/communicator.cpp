#include "dist/communicator.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace tp::dist {

#if TOPOPLAN_HAVE_MPI
Status open_mpi_world(std::unique_ptr<Communicator>* out, ErrorDetail* detail);  // mpi_communicator.cpp
#endif

namespace {

class SingleProcess final : public Communicator {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  std::string describe() const override { return "single process"; }
  Status all_to_all(const float* send, const std::vector<int>& send_counts, float* recv,
                    const std::vector<int>& recv_counts, ErrorDetail* detail) override {
    if (send_counts.size() != 1 || recv_counts.size() != 1 || send_counts[0] != recv_counts[0])
      return fail(detail, TP_ERR_SIZE_MISMATCH, "all_to_all: one rank sends what it receives");
    if (send != recv) std::memmove(recv, send, std::size_t(send_counts[0]) * sizeof(float));
    return TP_OK;
  }
  Status all_gather(const float* send, float* recv, const std::vector<int>& counts, ErrorDetail* detail) override {
    if (counts.size() != 1) return fail(detail, TP_ERR_SIZE_MISMATCH, "all_gather: one count per rank");
    if (send != recv) std::memmove(recv, send, std::size_t(counts[0]) * sizeof(float));
    return TP_OK;
  }
  Status all_gather(const double* send, std::size_t count, double* recv, ErrorDetail*) override {
    if (send != recv) std::memmove(recv, send, count * sizeof(double));
    return TP_OK;
  }
  Status all_gather(const std::string& mine, std::vector<std::string>* all, ErrorDetail*) override {
    all->assign(1, mine);
    return TP_OK;
  }
  Status broadcast(void*, std::size_t, int root, ErrorDetail* detail) override {
    return root == 0 ? TP_OK : fail(detail, TP_ERR_INVALID_ARGUMENT, "broadcast from rank %d of 1", root);
  }
  Status barrier(ErrorDetail*) override { return TP_OK; }
  [[noreturn]] void abort_job(int code, const std::string& message) override {
    std::fprintf(stderr, "%s\n", message.c_str());
    std::exit(code);
  }
};

const char* env(const char* name) {
  const char* v = std::getenv(name);
  return v && *v ? v : nullptr;
}

}  // namespace

std::unique_ptr<Communicator> single_process() { return std::unique_ptr<Communicator>(new SingleProcess()); }

bool launched_by_mpi(int* size) {
  // Open MPI's mpirun, PMIx launchers (Open MPI 5, Slurm with PMIx), Hydra / Slurm PMI-1/2
  const char* n = env("OMPI_COMM_WORLD_SIZE");
  if (!n) n = env("PMI_SIZE");
  const bool launched = n || env("PMIX_RANK") || env("PMI_RANK");
  if (size) *size = n ? std::atoi(n) : 0;
  return launched;
}

bool built_with_mpi() {
#if TOPOPLAN_HAVE_MPI
  return true;
#else
  return false;
#endif
}

Status open_world(std::unique_ptr<Communicator>* out, ErrorDetail* detail) {
  int size = 0;
  if (!launched_by_mpi(&size)) {
    *out = single_process();
    return TP_OK;
  }
#if TOPOPLAN_HAVE_MPI
  return open_mpi_world(out, detail);
#else
  if (size > 1)
    return fail(detail, TP_ERR_UNSUPPORTED,
                "started by an MPI launcher with %d ranks, but this topoplan was built without MPI (install "
                "libopenmpi-dev and configure with -DTOPOPLAN_WITH_MPI=ON)",
                size);
  *out = single_process();
  return TP_OK;
#endif
}

}  // namespace tp::dist
