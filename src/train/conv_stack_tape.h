// The AtariNet conv stack (models/conv_stack.h: conv 32 8x8/4, conv 64 4x4/2, conv 64 3x3/1, a
// ReLU after each, flatten in C, H, W order, fc + ReLU) on the autodiff tape, over a batch of
// observations, one per row: the one tape version of the runtime's conv_stack_forward, shared by
// the link classifier's encoder and the policy.
#pragma once

#include "train/autograd.h"

namespace tp::train {

struct ConvStackTapeParams {
  Var conv_w[3], conv_b[3], fc, fc_b;
};

// `count` observations of channels x image x image floats (CHW), observation r at
// obs + r * stride (stride >= channels * image * image): [count x out] features.
// `first_im2col` (nullable): the first conv's im2col of these observations (conv_stack_im2col),
// read in place of the tape building it; it must outlive the tape's backward().
Var conv_stack_tape(Tape& tape, const ConvStackTapeParams& p, int channels, int image, int out, const float* obs,
                    int count, int stride, const float* first_im2col = nullptr);

// The first conv's im2col of `count` observations (as conv_stack_tape reads them):
// conv_stack_im2col_floats floats at `col`.
std::size_t conv_stack_im2col_floats(int channels, int image, int count);
void conv_stack_im2col(int channels, int image, const float* obs, int count, std::size_t stride, float* col);

}  // namespace tp::train
