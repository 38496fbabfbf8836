// Float kernels of the runtime (reference semantics = PyTorch's). Fixed-point kernels will sit
// next to these under the same names in src/nn/ (int8 weights, int32 accumulators).
#pragma once

#include <cstddef>

#include "topoplan/core/arena.h"
#include "topoplan/core/mat_view.h"
#include "topoplan/nn/gemm.h"

namespace tp {

// Element-wise activations, in place, vectorised.
void relu_inplace(float* x, int64_t n);
void sigmoid_inplace(float* x, int64_t n);
void tanh_inplace(float* x, int64_t n);
// Row-wise softmax over the first `valid_cols` columns; columns >= valid_cols get 0.
void softmax_rows(MutMatView x, int valid_cols);

// Gated linear message of eq. (1) with the pair split W[n_i, n_j] = Wa n_i + Wb n_j:
//   m[i, j] = (src1[i] + dst1[j]) * sigmoid(src2[i] + dst2[j])
// src1/src2 carry the biases. Output row (j * rows_i + i) holds m[i, j] (j-major, so that the
// GRU over neighbours j reads one contiguous block of all sources per step).
// pair1 / pair2 (optional, the planner's pair_inputs): per-pair terms added inside the product
// and inside the gate, laid out as `out` (row j * src1.rows + i, src1.cols floats each).
void gated_pair_messages(MatView src1, MatView dst1, MatView src2, MatView dst2, MutMatView out,
                         const float* pair1 = nullptr, const float* pair2 = nullptr);

// One GRU layer (PyTorch semantics, gates r, z, n; reset applied to W_hn h + b_hn):
//   r = sigmoid(W_ir x + b_ir + W_hr h + b_hr)
//   z = sigmoid(W_iz x + b_iz + W_hz h + b_hz)
//   n = tanh(W_in x + b_in + r * (W_hn h + b_hn))
//   h' = (1 - z) * n + z * h
struct GruLayerWeights {
  MatView weight_ih;  // [3H x in]
  MatView weight_hh;  // [3H x H]
  const float* bias_ih = nullptr;  // [3H]
  const float* bias_hh = nullptr;  // [3H]
  int hidden() const { return weight_hh.cols; }
  int input() const { return weight_ih.cols; }
};

// Runs one GRU layer over a sequence of `steps` inputs for `batch` independent sequences. A oneDNN
// context on an AVX-512 CPU runs each step as one fused kernel (GemmContext::packed_gru_*);
// otherwise the input of all steps is projected first, then each step is a product + gru_gates().
// x: [steps * batch x in], step-major. h: [batch x H], initial state in, final state out.
// y (optional, may alias nothing): [steps * batch x H] outputs per step.
// Scratch comes from `arena` and is released before return.
// y may alias x when in == H (the input projection of all steps is done before the recurrence).
// proj_chunk > 0 projects the input `proj_chunk` steps at a time instead of all at once (so the
// product shapes do not depend on `steps`; a oneDNN context then needs no new primitive).
// If the arena cannot supply the scratch (about 3H * (steps + 1) * batch floats), h and y are left
// untouched; callers size their arena with gru_sequence_scratch_floats().
void gru_layer_sequence(GemmBackend backend, const GruLayerWeights& w, MatView x, int steps,
                        int batch, MutMatView h, MutMatView y, Arena& arena);
void gru_layer_sequence(GemmContext& context, const GruLayerWeights& w, MatView x, int steps,
                        int batch, MutMatView h, MutMatView y, Arena& arena, int proj_chunk = 0);
std::size_t gru_sequence_scratch_floats(int hidden, int steps, int batch, int proj_chunk = 0);
// One GRU cell step for `batch` rows: h <- GRU(x, h). Scratch: 6H * batch floats.
void gru_cell(GemmBackend backend, const GruLayerWeights& w, MatView x, MutMatView h, Arena& arena);
void gru_cell(GemmContext& context, const GruLayerWeights& w, MatView x, MutMatView h, Arena& arena);
// The element-wise part of a GRU step for `batch` rows: gi = W_i x + b_i and gh = W_h h + b_h
// ([batch x 3H] each, gates r, z, n), h_prev [batch x H] -> h_out (may alias h_prev).
void gru_gates(const float* gi, const float* gh, const float* h_prev, float* h_out, int batch,
               int hidden);

// 2-D convolution, NCHW with batch 1, no padding ("valid"), square stride; weight
// [out_c x in_c x kh x kw] (PyTorch), optional bias. Output [out_c x oh*ow].
struct Conv2dShape {
  int in_c = 0, in_h = 0, in_w = 0;
  int out_c = 0, kernel = 0, stride = 1;
  int out_h() const { return (in_h - kernel) / stride + 1; }
  int out_w() const { return (in_w - kernel) / stride + 1; }
};
// Scratch: conv2d_scratch_floats(shape) floats (the im2col matrix); output untouched if the
// arena cannot supply it.
void conv2d(GemmBackend backend, const Conv2dShape& shape, const float* input, const float* weight,
            const float* bias, float* output, Arena& arena);
void conv2d(GemmContext& context, const Conv2dShape& shape, const float* input, const float* weight,
            const float* bias, float* output, Arena& arena);
std::size_t conv2d_scratch_floats(const Conv2dShape& shape);

}  // namespace tp
