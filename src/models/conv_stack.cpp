#include "models/conv_stack.h"

#include <algorithm>

namespace tp::detail {

int conv_stack_side(int image) {
  int s = (image - 8) / 4 + 1;
  s = (s - 4) / 2 + 1;
  return s - 3 + 1;
}

ConvStackShape conv_stack_shape(int channels, int image, int out) {
  ConvStackShape s;
  s.conv[0] = Conv2dShape{channels, image, image, 32, 8, 4};
  s.conv[1] = Conv2dShape{32, s.conv[0].out_h(), s.conv[0].out_w(), 64, 4, 2};
  s.conv[2] = Conv2dShape{64, s.conv[1].out_h(), s.conv[1].out_w(), 64, 3, 1};
  s.flat = 64 * s.conv[2].out_h() * s.conv[2].out_w();
  s.out = out;
  return s;
}

double conv_stack_flops(const ConvStackShape& shape) {
  double f = 0.0;
  for (const Conv2dShape& c : shape.conv) {
    f += 2.0 * c.out_c * c.out_h() * c.out_w() * c.in_c * c.kernel * c.kernel;
  }
  return f + 2.0 * shape.flat * shape.out;
}

std::vector<TensorSlot> conv_stack_slots(const std::string& prefix, const ConvStackShape& shape,
                                         const float** conv_w, const float** conv_b, MatView* fc,
                                         const float** fc_b) {
  std::vector<TensorSlot> slots;
  for (int l = 0; l < 3; ++l) {
    const Conv2dShape& c = shape.conv[l];
    const std::string name = prefix + "conv" + std::to_string(l + 1);
    slots.push_back({name + ".weight", {c.out_c, c.in_c, c.kernel, c.kernel}, InitKind::Linear, &conv_w[l]});
    slots.push_back({name + ".bias", {c.out_c}, InitKind::Bias, &conv_b[l]});
  }
  slots.push_back({prefix + "fc.weight", {shape.out, shape.flat}, InitKind::Linear, fc});
  slots.push_back({prefix + "fc.bias", {shape.out}, InitKind::Bias, fc_b});
  return slots;
}

namespace {

std::size_t plane_floats(const Conv2dShape& c) { return std::size_t(c.out_c) * c.out_h() * c.out_w(); }
std::size_t rounded(std::size_t floats) {
  const std::size_t a = Arena::kAlignment;
  return (floats * sizeof(float) + a - 1) / a * a;
}

}  // namespace

std::size_t conv_stack_scratch_bytes(const ConvStackShape& shape) {
  // two activation planes alive at once plus the largest im2col matrix
  std::size_t col = 0;
  for (const Conv2dShape& c : shape.conv) col = std::max(col, rounded(conv2d_scratch_floats(c)));
  // (+ one alignment step per allocation, the arena may start unaligned)
  return rounded(plane_floats(shape.conv[0])) + rounded(plane_floats(shape.conv[1])) +
         rounded(plane_floats(shape.conv[2])) + col + 4 * Arena::kAlignment;
}

bool conv_stack_forward(GemmContext& gemm, const ConvStackShape& shape, const ConvStackWeights& w,
                        const float* obs, Arena& arena, float* out, ConvTap* tap) {
  if (!arena.has_room(conv_stack_scratch_bytes(shape))) {
    return false;
  }
  const std::size_t mark = arena.used();
  float* a1 = arena.floats(plane_floats(shape.conv[0]));
  float* a2 = arena.floats(plane_floats(shape.conv[1]));
  float* a3 = arena.floats(plane_floats(shape.conv[2]));
  const float* in = obs;
  float* planes[3] = {a1, a2, a3};
  for (int l = 0; l < 3; ++l) {
    conv2d(gemm, shape.conv[l], in, w.conv_w[l], w.conv_b[l], planes[l], arena);
    relu_inplace(planes[l], int64_t(plane_floats(shape.conv[l])));
    if (tap != nullptr) tap->values(ConvAct(l), planes[l], int64_t(plane_floats(shape.conv[l])));
    in = planes[l];
  }
  // the flattened CHW planes are the fc input, as PyTorch's reshape(1, -1)
  GemmArgs g;
  g.m = 1;
  g.n = shape.out;
  g.k = shape.flat;
  g.a = a3;
  g.lda = shape.flat;
  g.b = w.fc.data;
  g.ldb = shape.flat;
  g.c = out;
  g.ldc = shape.out;
  g.bias = w.fc_b;
  g.b_constant = true;
  gemm.run(g);
  relu_inplace(out, shape.out);
  if (tap != nullptr) tap->values(ConvAct::Feature, out, shape.out);
  arena.release_to(mark);
  return true;
}

}  // namespace tp::detail
