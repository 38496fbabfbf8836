// dist::OrderedSum: element by element the left fold over every worker of every rank in global
// worker order (rank * T + t), the bits one process with P*T threads gets. One binary for the
// single process (ctest runs it as every suite) and for `mpirun -np P` (ctest runs it on 2 and 3
// ranks too when MPI is built): every rank makes every worker's buffer from one seed, so each can
// compute the expected fold alone.
#include <gtest/gtest.h>

#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "dist/communicator.h"
#include "dist/ordered_sum.h"
#include "topoplan/core/rng.h"

namespace tp::dist {
namespace {

Communicator* g_world = nullptr;  // the job this binary runs in (main)

// worker w's buffer: values of many magnitudes, so the order of the additions shows in the bits
std::vector<float> worker_buffer(int w, std::size_t n) {
  Rng rng = Rng(7).split(uint64_t(w));
  std::vector<float> b(n);
  for (float& x : b) x = (rng.uniform() - 0.5f) * float(1 << (rng.below(24)));
  return b;
}

std::vector<float> left_fold(int workers, std::size_t n) {
  std::vector<float> sum = worker_buffer(0, n);
  for (int w = 1; w < workers; ++w) {
    const std::vector<float> b = worker_buffer(w, n);
    for (std::size_t i = 0; i < n; ++i) sum[i] += b[i];
  }
  return sum;
}

void expect_fold(int threads, std::size_t n) {
  Communicator& comm = *g_world;
  const int W = comm.size() * threads;
  std::vector<std::vector<float>> mine;
  std::vector<float*> local;
  for (int t = 0; t < threads; ++t) mine.push_back(worker_buffer(comm.rank() * threads + t, n));
  for (auto& b : mine) local.push_back(b.data());
  OrderedSum sum;
  std::vector<float> out(n, -1.f);
  ErrorDetail d;
  ASSERT_EQ(sum.run(comm, local, n, out.data(), &d), TP_OK) << d.text;
  const std::vector<float> want = left_fold(W, n);
  EXPECT_EQ(0, std::memcmp(out.data(), want.data(), n * sizeof(float))) << "rank " << comm.rank() << " of " << comm.size();
  // in place (the trainers sum into their first buffer), and again with the buffers reused
  ASSERT_EQ(sum.run(comm, local, n, local[0], &d), TP_OK) << d.text;
  EXPECT_EQ(0, std::memcmp(local[0], want.data(), n * sizeof(float)));
}

TEST(OrderedSum, IsTheLeftFoldInGlobalWorkerOrder) {
  for (int threads : {1, 2, 3})
    for (std::size_t n : {std::size_t(1), std::size_t(2), std::size_t(7), std::size_t(1000)}) {
      SCOPED_TRACE(testing::Message() << threads << " threads, " << n << " floats");
      expect_fold(threads, n);
    }
}

// An explicit global order whose owners interleave (PPO's chunks, dealt by environment): piece k
// lives on rank owners[k], a rank may own none; the result is the left fold over k.
TEST(OrderedSum, AnExplicitOrderWithInterleavedOwnersIsItsLeftFold) {
  Communicator& comm = *g_world;
  const int P = comm.size();
  for (uint64_t trial = 0; trial < 12; ++trial) {
    Rng rng = Rng(11).split(trial);
    const int K = 1 + int(rng.below(9));
    std::vector<int> owners(static_cast<std::size_t>(K));
    // trial 0: every piece on the last rank (the others send nothing); then random owners
    for (int& o : owners) o = trial == 0 ? P - 1 : int(rng.below(uint32_t(P)));
    for (std::size_t n : {std::size_t(1), std::size_t(5), std::size_t(333)}) {
      SCOPED_TRACE(testing::Message() << "trial " << trial << ", " << K << " pieces, " << n << " floats");
      std::vector<std::vector<float>> mine;
      std::vector<float*> local;
      for (int k = 0; k < K; ++k)
        if (owners[std::size_t(k)] == comm.rank()) mine.push_back(worker_buffer(k, n));
      for (auto& b : mine) local.push_back(b.data());
      OrderedSum sum;
      std::vector<float> out(n, -1.f);
      ErrorDetail d;
      ASSERT_EQ(sum.run(comm, local, owners, n, out.data(), &d), TP_OK) << d.text;
      const std::vector<float> want = left_fold(K, n);
      EXPECT_EQ(0, std::memcmp(out.data(), want.data(), n * sizeof(float))) << "rank " << comm.rank();
    }
  }
  // an order that gives this rank another number of buffers than it holds is refused
  OrderedSum sum;
  std::vector<float> b = worker_buffer(0, 4), out(4);
  ErrorDetail d;
  EXPECT_EQ(sum.run(comm, {b.data(), b.data()}, std::vector<int>(1, comm.rank()), 4, out.data(), &d),
            TP_ERR_SIZE_MISMATCH);
  EXPECT_EQ(sum.run(comm, {}, std::vector<int>(1, P), 4, out.data(), &d), TP_ERR_INVALID_ARGUMENT);
}

TEST(Communicator, GathersBytesOfEveryLengthInRankOrder) {
  Communicator& comm = *g_world;
  // rank r sends r * 3 bytes (rank 0 none), with zero bytes inside
  std::string mine;
  for (int i = 0; i < comm.rank() * 3; ++i) mine.push_back(char(i % 2 ? comm.rank() : 0));
  std::vector<std::string> all;
  ErrorDetail d;
  ASSERT_EQ(comm.all_gather(mine, &all, &d), TP_OK) << d.text;
  ASSERT_EQ(int(all.size()), comm.size());
  for (int r = 0; r < comm.size(); ++r) {
    ASSERT_EQ(all[std::size_t(r)].size(), std::size_t(r) * 3) << r;
    for (std::size_t i = 0; i < all[std::size_t(r)].size(); ++i)
      EXPECT_EQ(all[std::size_t(r)][i], char(i % 2 ? r : 0));
  }
}

TEST(OrderedSum, TheOrderShowsInTheBits) {
  // the check above could not fail if every order gave the same bits: here one does not
  const std::size_t n = 1000;
  std::vector<float> forward = left_fold(4, n), backward = worker_buffer(3, n);
  for (int w = 2; w >= 0; --w) {
    const std::vector<float> b = worker_buffer(w, n);
    for (std::size_t i = 0; i < n; ++i) backward[i] += b[i];
  }
  EXPECT_NE(0, std::memcmp(forward.data(), backward.data(), n * sizeof(float)));
}

TEST(OrderedSum, LossesSumInWorkerOrderOnEveryRank) {
  Communicator& comm = *g_world;
  const std::vector<double> mine = {1.0 + comm.rank(), 0.5};
  double sum = 0.0;
  ErrorDetail d;
  ASSERT_EQ(ordered_sum(comm, mine, &sum, &d), TP_OK) << d.text;
  double want = 0.0;
  for (int r = 0; r < comm.size(); ++r) want += (1.0 + r) + 0.5;
  EXPECT_EQ(sum, want);
}

TEST(SingleProcess, IsRankZeroOfOne) {
  const auto one = single_process();
  EXPECT_EQ(one->rank(), 0);
  EXPECT_EQ(one->size(), 1);
  float x[3] = {1, 2, 3}, y[3] = {};
  ErrorDetail d;
  EXPECT_EQ(one->all_gather(x, y, {3}, &d), TP_OK);
  EXPECT_EQ(y[2], 3.f);
  EXPECT_NE(one->all_gather(x, y, {1, 2}, &d), TP_OK);  // one count per rank
  EXPECT_NE(one->broadcast(x, 4, 1, &d), TP_OK);         // no rank 1
}

}  // namespace
}  // namespace tp::dist

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  std::unique_ptr<tp::dist::Communicator> world;
  tp::ErrorDetail d;
  if (tp::dist::open_world(&world, &d) != TP_OK) {
    std::fprintf(stderr, "%s\n", d.text);
    return 1;
  }
  tp::dist::g_world = world.get();
  // every rank runs every test; rank 0 alone prints (the others' failures still fail the job)
  if (world->rank() != 0) {
    auto& listeners = ::testing::UnitTest::GetInstance()->listeners();
    delete listeners.Release(listeners.default_result_printer());
  }
  return RUN_ALL_TESTS();
}
