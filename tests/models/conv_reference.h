// Direct-loop reference of the AtariNet conv stack, in double (for the link and policy tests).
#pragma once

#include <algorithm>
#include <vector>

#include "topoplan/core/tpw.h"

namespace tp::test {

inline std::vector<double> ref_conv(const std::vector<double>& in, int c_in, int size, const float* w,
                                    const float* b, int c_out, int k, int stride, int* out_size) {
  const int o = (size - k) / stride + 1;
  *out_size = o;
  std::vector<double> out(std::size_t(c_out) * o * o);
  for (int co = 0; co < c_out; ++co)
    for (int y = 0; y < o; ++y)
      for (int x = 0; x < o; ++x) {
        double acc = b[co];
        for (int ci = 0; ci < c_in; ++ci)
          for (int ky = 0; ky < k; ++ky)
            for (int kx = 0; kx < k; ++kx)
              acc += double(w[((std::size_t(co) * c_in + ci) * k + ky) * k + kx]) *
                     in[(std::size_t(ci) * size + y * stride + ky) * size + x * stride + kx];
        out[(std::size_t(co) * o + y) * o + x] = std::max(acc, 0.0);
      }
  return out;
}

// prefix "" (policy) or "encoder." (link classifier); returns ReLU(fc(flatten(convs(obs))))
inline std::vector<double> ref_conv_stack(const WeightFile& f, const std::string& prefix, const float* obs,
                                          int channels, int image, int out) {
  auto t = [&](const std::string& n) { return f.find((prefix + n).c_str())->f32(); };
  std::vector<double> a(obs, obs + std::size_t(channels) * image * image);
  int s = image;
  a = ref_conv(a, channels, s, t("conv1.weight"), t("conv1.bias"), 32, 8, 4, &s);
  a = ref_conv(a, 32, s, t("conv2.weight"), t("conv2.bias"), 64, 4, 2, &s);
  a = ref_conv(a, 64, s, t("conv3.weight"), t("conv3.bias"), 64, 3, 1, &s);
  const float* w = t("fc.weight");
  const float* b = t("fc.bias");
  std::vector<double> z(out);
  for (int o = 0; o < out; ++o) {
    double acc = b[o];
    for (std::size_t p = 0; p < a.size(); ++p) acc += double(w[o * a.size() + p]) * a[p];
    z[o] = std::max(acc, 0.0);
  }
  return z;
}

}  // namespace tp::test
