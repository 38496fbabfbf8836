#include "train/conv_stack_tape.h"

#include "models/conv_stack.h"

namespace tp::train {

namespace {

Conv2dGeom layer_geom(const detail::ConvStackShape& shape, int l) {
  const Conv2dShape& s = shape.conv[l];
  return Conv2dGeom{s.in_c, s.in_h, s.in_w, s.out_c, s.kernel, s.stride};
}

}  // namespace

Var conv_stack_tape(Tape& tape, const ConvStackTapeParams& p, int channels, int image, int out, const float* obs,
                    int count, int stride, const float* first_im2col) {
  const detail::ConvStackShape shape = detail::conv_stack_shape(channels, image, out);
  // every image of the batch through one im2col and one product per layer (Tape::conv2d_rows)
  Var a = tape.constant(obs, count, channels * image * image, stride);
  for (int l = 0; l < 3; ++l)
    a = tape.relu(tape.conv2d_rows(a, layer_geom(shape, l), p.conv_w[l], p.conv_b[l], l == 0 ? first_im2col : nullptr));
  return tape.relu(tape.linear(a, p.fc, p.fc_b));
}

std::size_t conv_stack_im2col_floats(int channels, int image, int count) {
  return im2col_floats(layer_geom(detail::conv_stack_shape(channels, image, 1), 0), count);
}

void conv_stack_im2col(int channels, int image, const float* obs, int count, std::size_t stride, float* col) {
  im2col_rows(obs, stride, count, layer_geom(detail::conv_stack_shape(channels, image, 1), 0), col);
}

}  // namespace tp::train
