// Internal: the AtariNet conv stack shared by the link classifier's encoder and the policy:
//   [C x S x S] -> conv 32 8x8/4 -> ReLU -> conv 64 4x4/2 -> ReLU -> conv 64 3x3/1 -> ReLU
//   -> flatten (C, H, W order) -> Linear(out) -> ReLU
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "topoplan/core/arena.h"
#include "topoplan/core/mat_view.h"
#include "topoplan/models/conv_quant.h"
#include "topoplan/models/model_spec.h"
#include "topoplan/nn/kernels.h"

namespace tp::detail {

struct ConvStackShape {
  Conv2dShape conv[3];
  int flat = 0;  // 64 * side^2
  int out = 0;   // fc width
};

ConvStackShape conv_stack_shape(int channels, int image, int out);
// Side of the last conv output for a square input (< 1 when the image is too small).
int conv_stack_side(int image);
double conv_stack_flops(const ConvStackShape& shape);
// Bytes of arena scratch conv_stack_forward needs.
std::size_t conv_stack_scratch_bytes(const ConvStackShape& shape);

struct ConvStackWeights {
  const float* const* conv_w;  // [3]
  const float* const* conv_b;  // [3]
  MatView fc;
  const float* fc_b;
};

// The stack's tensors in file order, <prefix>conv1..3 then <prefix>fc (.weight, .bias each),
// bound to conv_w[3], conv_b[3], fc and fc_b.
std::vector<TensorSlot> conv_stack_slots(const std::string& prefix, const ConvStackShape& shape,
                                         const float** conv_w, const float** conv_b, MatView* fc,
                                         const float** fc_b);

// Writes shape.out features; false if the arena is too small (nothing written then). A tap
// (nullable) is shown each plane and the features after their ReLU.
bool conv_stack_forward(GemmContext& gemm, const ConvStackShape& shape, const ConvStackWeights& w,
                        const float* obs, Arena& arena, float* out, ConvTap* tap = nullptr);

}  // namespace tp::detail
