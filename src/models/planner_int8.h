// The integer planner's tables (weights repacked as contiguous blocks: int8, int16, or int16
// split into two int8 halves; integer biases, one requantization per output channel, derived and
// checked at load) and its forward pass
// (topoplan/models/planner_quant.h gives the formats). Used by PlannerGnn when the file is
// quantized; the state's memory comes from its arena, so a pass allocates nothing.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "models/quant_layer.h"
#include "topoplan/core/arena.h"
#include "topoplan/core/worker_pool.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/planner_quant.h"
#include "topoplan/nn/qkernels.h"

namespace tp {

// One input segment of a pair projection (planner_pair_segments): reads x (columns x_col ..)
// or r; int16 weights.
struct PairSegmentLayer {
  QuantLayerWide layer;
  int x_col = 0;
  bool node_state = false;
};

struct PlannerInt8 {
  // the pair split of eq. (1), q = W1 n_i, W2 n_i, W1 n_j, W2 n_j, each by input segment (the
  // first segment of n_i carries the bias)
  std::vector<PairSegmentLayer> pair[4];
  QuantLayerSplit gru_ih[kPlannerMaxGruLayers];  // int16 weights
  QuantLayer gru_hh[kPlannerMaxGruLayers];        // int8 weights
  QuantLayerSplit mlp0, mlp2, head;               // int16 weights
  float act[kPlannerActCount] = {};  // the activations' scales (int16, symmetric)
  fixed::Requant message;  // gate value (int16) x gate (Q0.15) -> message (int16)
  std::vector<float> head_symbolic;  // symbolic_inputs: the votes' weights beta (float, head.symbolic)
  std::vector<float> edge_calibration;  // edge_calibration: its weights (float, edge_calibration.weight)
  fixed::QuantPath path = fixed::QuantPath::Best;

  // Everything derived from a quantized file: its tensors checked (validate_tensors against
  // planner_int8_spec), then TP_ERR_BAD_QUANTIZATION for an activation scale that is not positive
  // and finite, a requantization multiplier outside make_requant's range or a bias that does not
  // fit the accumulator; TP_ERR_UNSUPPORTED for an aggregation other than GRU or M, H, R > 256.
  // `out` is only written on success.
  static Status from_file(const PlannerConfig& config, const WeightFile& file, std::shared_ptr<const PlannerInt8>* out,
                          ErrorDetail* detail);
};

// One worker's block of nodes i (rows i0 .. i0 + rows - 1, PlannerGnn's split) and its memory.
struct PlannerInt8Block {
  int i0 = 0, rows = 0;
  int16_t* msgs = nullptr;      // [rows x M]: m_ij of one neighbour j, row i - i0
  int16_t* gi = nullptr;        // [rows x 3H]: a layer's input projection of those
  int16_t* gh = nullptr;        // [rows x 3H]
  int16_t* mlp16 = nullptr;     // [rows x R]
  int16_t* logits16 = nullptr;  // [rows x N]
  int32_t* split = nullptr;     // [2 * kSplitRows x max(3H, R, N)], linear_q12_s16_split's
};

// The state memory of the integer forward: what the blocks share (each writes its own rows)
// and one PlannerInt8Block per worker.
struct PlannerInt8Scratch {
  int16_t* x16 = nullptr;          // [N x X]
  int32_t* xpart[4] = {};          // x-part of each pair projection [N x M]
  int32_t* proj[2][4] = {};        // [step parity][src1, src2, dst1, dst2] [N x M]
  int16_t* r16 = nullptr;          // [N x R]
  int16_t* h[kPlannerMaxGruLayers] = {};  // [N x H] Q0.15
  float* logits = nullptr;         // [N x N]
  std::vector<PlannerInt8Block> blocks;
};

// Carves the scratch from `arena` (a counting arena gives the size) for blocks whose i0 and rows
// the caller has set; false when the arena is too small.
bool carve_int8(const PlannerConfig& config, Arena& arena, PlannerInt8Scratch* s);

// Block b's part of one pass over the n valid nodes of x ([N x X] floats, rows >= n zero):
// its rows of the probabilities (and optionally logits), n x n in all, as PlannerGnn::forward
// documents. Every block of the scratch runs it at once, one per worker, and each waits at
// `barrier` once per step, after its rows of the step's pair projections: the messages of its
// rows read every node's. The projections alternate between two buffers by step, so a block
// that starts the next step never overwrites what a slower one still reads. A row's integers do
// not depend on the blocks: any number of workers gives the same bits.
// logits[i][j] += g * sum_k beta_k hop_k(i)_j for i < rows, j < cols (symbolic_inputs: the methods'
// votes, planner_gnn.h), the sum over k first, in k order, as the trainer's tape sums it; the
// float and the integer passes both add them this way, after the head.
void planner_symbolic_votes(const PlannerConfig& config, const float* beta, const float* x, int ldx, int rows,
                            int cols, float* logits, int ldl);
void planner_int8_block(const PlannerInt8& q, const PlannerConfig& config, PlannerInt8Scratch& s, int b,
                        SpinBarrier& barrier, const float* x, int n, float* out_probs, float* out_logits);

}  // namespace tp
