#include "train/conv_stack_tape.h"

#include "models/conv_stack.h"

namespace tp::train {

Var conv_stack_tape(Tape& tape, const ConvStackTapeParams& p, int channels, int image, int out, const float* obs,
                    int count, int stride) {
  const detail::ConvStackShape shape = detail::conv_stack_shape(channels, image, out);
  // every image of the batch through one im2col and one product per layer (Tape::conv2d_rows)
  Var a = tape.constant(obs, count, channels * image * image, stride);
  for (int l = 0; l < 3; ++l) {
    const Conv2dShape& s = shape.conv[l];
    const Conv2dGeom g{s.in_c, s.in_h, s.in_w, s.out_c, s.kernel, s.stride};
    a = tape.relu(tape.conv2d_rows(a, g, p.conv_w[l], p.conv_b[l]));
  }
  return tape.relu(tape.linear(a, p.fc, p.fc_b));
}

}  // namespace tp::train
