// Reverse-mode automatic differentiation over row-major float matrices (the trainer's core).
//
// A Tape records operations as they run (define-by-run); backward() walks them in reverse and
// accumulates gradients. Every tensor is a strided row-major view {value, grad, rows, cols, ld},
// so column / row slices are free views whose gradients land directly in their parent.
//
// Memory: tape tensors, saved activations and backward scratch come from a chunked float arena
// owned by the tape. reset() keeps the memory: when a step needed more than one chunk the chunks
// are merged into one block sized by the high-water mark, so after the first (largest) step a
// training step allocates nothing (arena_blocks() == 1 and no growth, checked by a test).
//
// Parameters live outside the tape (param() binds a value buffer and a grad buffer), which lets
// the runtime's PlannerWeights be views over the same storage the optimizer updates.
// Pointers handed to loss ops (targets, weights, old log-probs...) must stay valid until backward.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <vector>

#include "topoplan/nn/gemm.h"

namespace tp::train {

// 64-byte aligned storage for every buffer the kernels read: Eigen's reductions peel to the
// data's alignment, so equal alignment everywhere keeps results bit-identical across runs.
template <typename T>
struct AlignedAllocator {
  using value_type = T;
  AlignedAllocator() = default;
  template <typename U>
  AlignedAllocator(const AlignedAllocator<U>&) {}
  T* allocate(std::size_t n) {
    void* p = std::aligned_alloc(64, ((n * sizeof(T) + 63) / 64) * 64);
    if (!p) throw std::bad_alloc();
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t) { std::free(p); }
  template <typename U>
  bool operator==(const AlignedAllocator<U>&) const { return true; }
  template <typename U>
  bool operator!=(const AlignedAllocator<U>&) const { return false; }
};
using FloatVec = std::vector<float, AlignedAllocator<float>>;

struct Var {
  int id = -1;
  bool valid() const { return id >= 0; }
};

struct TensorRef {
  float* v = nullptr;  // value
  float* g = nullptr;  // gradient (nullptr: no gradient flows here)
  int rows = 0, cols = 0, ld = 0;
  float* row(int r) const { return v + std::ptrdiff_t(r) * ld; }
  float* grow(int r) const { return g + std::ptrdiff_t(r) * ld; }
};

// Chunked float arena: grows by chunks during warm-up, merged into one block at reset().
class FloatArena {
 public:
  float* alloc(std::size_t count);  // 64-byte aligned, uninitialised
  float* alloc_zero(std::size_t count);
  void reset();
  std::size_t blocks() const { return blocks_.size(); }
  std::size_t capacity_floats() const;
  std::size_t high_water() const { return high_water_; }
  uint64_t growth_events() const { return growth_events_; }
  ~FloatArena();

 private:
  struct Block { float* base; std::size_t size; std::size_t used; };
  std::vector<Block> blocks_;
  std::size_t total_used_ = 0, high_water_ = 0;
  uint64_t growth_events_ = 0;
};

struct Conv2dGeom {
  int in_c = 0, in_h = 0, in_w = 0, out_c = 0, kernel = 0, stride = 1;
  int out_h() const { return (in_h - kernel) / stride + 1; }
  int out_w() const { return (in_w - kernel) / stride + 1; }
};

// The im2col matrix of conv2d_rows: N images (image r at input + r * row_stride, CHW) side by
// side, [in_c*k*k x N*oh*ow], im2col_floats(geom, N) floats. The one builder of that matrix.
std::size_t im2col_floats(const Conv2dGeom& geom, int N);
void im2col_rows(const float* input, std::size_t row_stride, int N, const Conv2dGeom& geom, float* col);

class Tape {
 public:
  Tape();
  // Forgets the recorded ops; keeps (and consolidates) memory for the next step.
  void reset();

  // Where the matrix products of linear, matmul and gru go (forward and backward, the GRU's
  // per-step recurrence included). Without a context (the default) the tape multiplies with
  // Eigen in fp32. With one, every product runs through it at `precision`: F32 (on a oneDNN
  // context: AVX-512 / AMX-era kernels picked at run time), or Bf16 — inputs rounded to
  // bfloat16, fp32 sums (AMX through oneDNN where present, see GemmPrecision). Values, gradients
  // and every other op stay fp32 either way. The context must outlive the tape's use of it and
  // belong to the tape's thread.
  void set_matmul(GemmContext* context, GemmPrecision precision);
  GemmPrecision matmul_precision() const { return precision_; }
  GemmContext* matmul_context() const { return gemm_; }

  // ---- leaves
  // A constant input (borrowed, never written). ld < 0 means ld = cols.
  Var constant(const float* data, int rows, int cols, int ld = -1);
  // A parameter with external value and gradient buffers (grad may be null = frozen).
  Var param(float* value, float* grad, int rows, int cols, int ld = -1);
  // A tape-owned zero constant.
  Var zeros(int rows, int cols);

  // ---- views (no copy; gradients flow into the parent)
  Var slice_rows(Var x, int r0, int r1);
  Var slice_cols(Var x, int c0, int c1);
  // A contiguous tensor (ld == cols) seen as rows x cols, same element order (a conv's CHW planes
  // as one flat row).
  Var reshape(Var x, int rows, int cols);

  // ---- linear algebra
  Var linear(Var x, Var w, Var b = Var{});  // x[m x k] w[n x k]^T + b[1 x n]
  Var matmul(Var a, Var b);                 // a[m x k] b[k x n]
  Var add(Var a, Var b);                    // same shape
  Var mul(Var a, Var b);                    // element-wise, same shape
  Var add_bias(Var x, Var b);               // x[m x n] + b[1 x n] broadcast over rows
  Var scale(Var x, float s);
  Var concat_cols(Var a, Var b);            // [a | b], same rows
  Var stack_rows(const Var* xs, int count);  // the rows of xs[0], xs[1], ... (same cols), in order
  // out row r = x row rows[r] (`rows` copied onto the tape; gradients scatter-add back).
  Var gather_rows(Var x, const int* rows, int count);

  // ---- activations
  Var relu(Var x);
  Var sigmoid(Var x);
  Var tanh(Var x);

  // ---- the planner's blocks
  // Gated pair message of eq. (1) with the pair split: out row (j*n + i) =
  //   (s1[i] + d1[j] + p1[j*n + i]) * sigmoid(s2[i] + d2[j] + p2[j*n + i]),
  // s, d [n x M]; the per-pair terms p1, p2 [n*n x M] (the planner's pair_inputs) are optional
  // (both or neither).
  Var gated_pair(Var s1, Var d1, Var s2, Var d2, Var p1 = Var{}, Var p2 = Var{});
  // One GRU layer (PyTorch semantics, gates r, z, n) over `steps` inputs of `batch` sequences:
  // x [steps*batch x in] step-major, h0 [batch x H]; returns y [steps*batch x H] (all hidden
  // states; the last `batch` rows are the final state).
  Var gru(Var x, Var h0, int steps, Var w_ih, Var w_hh, Var b_ih, Var b_hh);
  // Sums step blocks: out[i] = s * sum_t x[t*batch + i], x [steps*batch x D] -> [batch x D].
  Var sum_steps(Var x, int steps, float s);

  // ---- convolution: input [in_c x in_h*in_w] (one image), w [out_c x in_c*k*k], b [1 x out_c]
  // -> [out_c x oh*ow]; valid padding, square stride (the runtime's conv2d).
  Var conv2d(Var input, const Conv2dGeom& geom, Var w, Var b);
  // The same over a batch, one image per row: input [N x in_c*in_h*in_w] (CHW, any row stride)
  // -> [N x out_c*oh*ow] (CHW rows, ready for a linear layer). One im2col matrix and one product
  // for the whole batch (through the matmul context when set), so batches run at GEMM speed.
  // `im2col` (nullable): that matrix already built (im2col_rows of this input), which the tape
  // then reads instead of building its own; it must outlive backward(). The PPO epochs reuse the
  // first layer's, whose input (the observations) does not change between them.
  Var conv2d_rows(Var input, const Conv2dGeom& geom, Var w, Var b, const float* im2col = nullptr);

  // ---- losses and policy-gradient terms (scalars are 1 x 1)
  // Weighted softmax cross-entropy over the first `valid_cols` columns of each row:
  //   loss = (1/norm) sum_r weight[r] * -log softmax(logits[r])[target[r]]; weight 0 = masked row.
  Var softmax_xent(Var logits, int valid_cols, const int* targets, const float* weights, float norm);
  // The same with a target distribution per row (soft labels): target_dist holds rows x
  // valid_cols (a row usually sums to 1; an all-zero row adds nothing):
  //   loss = (1/norm) sum_r weight[r] * -sum_c q[r][c] log softmax(logits[r])[c].
  Var softmax_xent_soft(Var logits, int valid_cols, const float* target_dist, const float* weights, float norm);
  Var log_softmax(Var logits);      // row-wise over all columns
  Var entropy(Var logits);          // [rows x 1]: -sum p log p of softmax(logits[r])
  Var gather_cols(Var x, const int* cols);  // [rows x 1]: x[r, cols[r]]
  // PPO clipped surrogate (to minimise): -mean_r min(ratio*A, clip(ratio, 1-e, 1+e)*A),
  // ratio = exp(logp - old_logp); logp [rows x 1].
  Var ppo_clip(Var logp, const float* old_logp, const float* advantages, float clip_eps);
  // Value loss 0.5 * mean_r (v - returns)^2, v [rows x 1].
  Var value_loss(Var v, const float* returns);
  // Binary cross-entropy on logits [rows x 1] (f_link's loss): (1/norm) sum_r weight[r] *
  // (softplus(l_r) - target[r] * l_r), computed stably; weights nullable (1).
  Var bce_logits(Var logits, const float* targets, const float* weights, float norm);
  Var sum_all(Var x);   // 1 x 1
  Var mean_all(Var x);  // 1 x 1

  // Seeds d loss / d loss = 1 and runs the tape backwards. `loss` must be 1 x 1.
  void backward(Var loss);

  const TensorRef& ref(Var x) const { return tensors_[std::size_t(x.id)]; }
  float scalar(Var x) const { return ref(x).v[0]; }
  std::size_t num_ops() const { return nodes_.size(); }
  const FloatArena& arena() const { return arena_; }

 private:
  enum class Op : uint8_t {
    Leaf, View, Linear, Matmul, Add, Mul, AddBias, Scale, Concat, Relu, Sigmoid, Tanh, GatedPair, Gru,
    SumSteps, Conv2d, Conv2dRows, SoftmaxXent, LogSoftmax, Entropy, Gather, PpoClip, ValueLoss, SumAll, StackRows, GatherRows,
    BceLogits
  };
  struct Node {
    Op op = Op::Leaf;
    int out = -1;
    int in[6] = {-1, -1, -1, -1, -1, -1};
    int i0 = 0, i1 = 0;
    float f0 = 0.f, f1 = 0.f;
    const int* ip = nullptr;
    const float* fp0 = nullptr;
    const float* fp1 = nullptr;
    float* saved = nullptr;
    Conv2dGeom geom;
  };
  Var make(int rows, int cols, bool grad);
  // softmax_xent with one-hot targets (targets) or target distributions (target_dist)
  Var softmax_xent_rows(Var logits, int valid_cols, const int* targets, const float* target_dist, const float* weights,
                        float norm);
  // C[m x n] (+)= op(A) op(B) through gemm_ at precision_ (A is [k x m] when ta, B is [n x k] when tb).
  void product(float* c, int ldc, const float* a, int lda, bool ta, const float* b, int ldb, bool tb, int m, int n,
               int k, bool accumulate);
  bool needs_grad(Var x) const { return ref(x).g != nullptr; }
  Node& record(Op op, Var out);
  void backward_node(const Node& n);

  std::vector<TensorRef> tensors_;
  std::vector<Node> nodes_;
  std::vector<int> ints_;  // index lists of stack_rows / gather_rows (a node keeps offset, count)
  FloatArena arena_;
  GemmContext* gemm_ = nullptr;
  GemmPrecision precision_ = GemmPrecision::F32;
};

}  // namespace tp::train
