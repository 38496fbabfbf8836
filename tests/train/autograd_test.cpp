// Every autodiff op against central finite differences, in float.
// eps = 2e-3; an analytic gradient entry g passes when |g - fd| <= 4e-3 + 2e-2 * |fd|
// (float round-off of the loss over 2*eps is ~1e-4 here; curvature error is O(eps^2)).
#include "train/autograd.h"

#include <cmath>
#include <functional>
#include <vector>

#include <gtest/gtest.h>

#include "topoplan/core/rng.h"

namespace tp::train {
namespace {

struct Param {
  std::vector<float> v, g;
  int rows, cols;
  Param(int r, int c, Rng& rng, float lo = -1.f, float hi = 1.f) : v(std::size_t(r) * c), g(v.size()), rows(r), cols(c) {
    for (auto& x : v) x = rng.uniform(lo, hi);
  }
};

using Build = std::function<Var(Tape&, const std::vector<Var>&)>;

// loss = sum(out * proj) with a fixed random projection, so every output entry matters
float run(Tape& tape, std::vector<Param>& ps, const Build& f, const std::vector<float>& proj,
          bool grad) {
  tape.reset();
  std::vector<Var> vars;
  for (auto& p : ps) {
    if (grad) std::fill(p.g.begin(), p.g.end(), 0.f);
    vars.push_back(tape.param(p.v.data(), p.g.data(), p.rows, p.cols));
  }
  Var out = f(tape, vars);
  const TensorRef o = tape.ref(out);
  Var loss = out;
  if (o.rows * o.cols != 1) {
    EXPECT_EQ(proj.size(), std::size_t(o.rows) * o.cols);
    Var pr = tape.constant(proj.data(), o.rows, o.cols);
    loss = tape.sum_all(tape.mul(out, pr));
  }
  if (grad) tape.backward(loss);
  return tape.scalar(loss);
}

void check_grad(std::vector<Param> ps, const Build& f, uint64_t seed = 7) {
  Tape tape;
  Rng rng(seed);
  // output size from a dry run
  std::vector<float> proj;
  {
    tape.reset();
    std::vector<Var> vars;
    for (auto& p : ps) vars.push_back(tape.param(p.v.data(), nullptr, p.rows, p.cols));
    const TensorRef o = tape.ref(f(tape, vars));
    proj.resize(std::size_t(o.rows) * o.cols);
    for (auto& x : proj) x = rng.uniform(-1.f, 1.f);
  }
  run(tape, ps, f, proj, true);
  std::vector<std::vector<float>> analytic;
  for (auto& p : ps) analytic.push_back(p.g);
  const float eps = 2e-3f;
  int checked = 0;
  for (std::size_t k = 0; k < ps.size(); ++k) {
    for (std::size_t e = 0; e < ps[k].v.size(); ++e) {
      const float keep = ps[k].v[e];
      ps[k].v[e] = keep + eps;
      const double up = run(tape, ps, f, proj, false);
      ps[k].v[e] = keep - eps;
      const double dn = run(tape, ps, f, proj, false);
      ps[k].v[e] = keep;
      const double fd = (up - dn) / (2.0 * eps);
      const double g = analytic[k][e];
      ASSERT_LE(std::fabs(g - fd), 4e-3 + 2e-2 * std::fabs(fd))
          << "param " << k << " entry " << e << " analytic " << g << " fd " << fd;
      ++checked;
    }
  }
  EXPECT_GT(checked, 0);
}

TEST(Autograd, Linear) {
  Rng r(1);
  check_grad({Param(3, 4, r), Param(5, 4, r), Param(1, 5, r)},
             [](Tape& t, const std::vector<Var>& v) { return t.linear(v[0], v[1], v[2]); });
}

TEST(Autograd, LinearOnColumnSlice) {
  // the pair split: a weight column block seen with the parent's stride
  Rng r(2);
  check_grad({Param(3, 4, r), Param(5, 8, r)}, [](Tape& t, const std::vector<Var>& v) {
    return t.add(t.linear(v[0], t.slice_cols(v[1], 0, 4)), t.linear(v[0], t.slice_cols(v[1], 4, 8)));
  });
}

TEST(Autograd, MatmulAddMulScaleBias) {
  Rng r(3);
  check_grad({Param(3, 4, r), Param(4, 2, r), Param(3, 2, r), Param(1, 2, r)},
             [](Tape& t, const std::vector<Var>& v) {
               Var m = t.matmul(v[0], v[1]);
               return t.scale(t.add_bias(t.mul(t.add(m, v[2]), v[2]), v[3]), 0.7f);
             });
}

TEST(Autograd, ConcatSliceRows) {
  Rng r(4);
  check_grad({Param(3, 2, r), Param(3, 3, r)}, [](Tape& t, const std::vector<Var>& v) {
    Var c = t.concat_cols(v[0], v[1]);
    return t.concat_cols(t.slice_rows(c, 1, 3), t.slice_rows(c, 0, 2));
  });
}

TEST(Autograd, Activations) {
  Rng r(5);
  // relu inputs kept away from the kink
  Param p(4, 5, r);
  for (auto& x : p.v) x = (x >= 0 ? 0.1f : -0.1f) + x;
  check_grad({p}, [](Tape& t, const std::vector<Var>& v) {
    return t.concat_cols(t.relu(v[0]), t.concat_cols(t.sigmoid(v[0]), t.tanh(v[0])));
  });
}

TEST(Autograd, GatedPair) {
  Rng r(6);
  check_grad({Param(3, 4, r), Param(3, 4, r), Param(3, 4, r), Param(3, 4, r)},
             [](Tape& t, const std::vector<Var>& v) { return t.gated_pair(v[0], v[1], v[2], v[3]); });
}

// with the per-pair terms of the planner's pair_inputs: gradients into them and into s, d
TEST(Autograd, GatedPairWithPairTerms) {
  Rng r(16);
  check_grad({Param(3, 4, r), Param(3, 4, r), Param(3, 4, r), Param(3, 4, r), Param(9, 4, r), Param(9, 4, r)},
             [](Tape& t, const std::vector<Var>& v) { return t.gated_pair(v[0], v[1], v[2], v[3], v[4], v[5]); });
}

TEST(Autograd, GruStackedOverSteps) {
  // two stacked layers, 3 steps, batch 2, hidden 3; gradients into every input and weight
  Rng r(7);
  const int in = 4, h = 3, steps = 3, batch = 2;
  check_grad({Param(steps * batch, in, r), Param(batch, h, r), Param(3 * h, in, r), Param(3 * h, h, r),
              Param(1, 3 * h, r), Param(1, 3 * h, r), Param(3 * h, h, r), Param(3 * h, h, r),
              Param(1, 3 * h, r), Param(1, 3 * h, r)},
             [&](Tape& t, const std::vector<Var>& v) {
               Var y0 = t.gru(v[0], v[1], steps, v[2], v[3], v[4], v[5]);
               Var y1 = t.gru(y0, t.slice_rows(y0, (steps - 1) * batch, steps * batch), steps, v[6],
                              v[7], v[8], v[9]);
               return y1;
             });
}

// Products through a GemmContext: in fp32 they match the tape's own Eigen products; with bf16
// products (rounded inputs, fp32 sums) the loss and every gradient of
// a linear -> matmul -> 2-layer GRU chain stay within bf16 accuracy of the fp32 tape, on each
// backend (oneDNN: native AMX / AVX512-BF16 where present; Eigen: emulated), and the rounding is
// really applied (the results differ). Measured here: gradients within 4.5e-3 (relative L2).
TEST(Autograd, Bf16ProductsTrackFloat) {
  const int in = 24, h = 32, steps = 5, batch = 6;
  Build chain = [&](Tape& t, const std::vector<Var>& v) {
    Var x = t.tanh(t.linear(v[0], v[1], v[2]));                   // [steps*batch x in]
    Var m = t.matmul(x, v[3]);                                     // [steps*batch x in]
    Var y0 = t.gru(m, v[4], steps, v[5], v[6], v[7], v[8]);
    return t.gru(y0, t.slice_rows(y0, (steps - 1) * batch, steps * batch), steps, v[9], v[10], v[11], v[12]);
  };
  for (GemmBackend backend : {GemmBackend::Eigen, GemmBackend::Dnnl}) {
    if (!gemm_backend_available(backend)) continue;
    // weights at an initialiser's scale (+-1/sqrt(fan-in)): larger random recurrent weights make
    // the GRU chaotic, and any rounding, fp32 included, then grows step after step
    Rng r(11);
    const float wi = 1.f / std::sqrt(float(in)), wh = 1.f / std::sqrt(float(h));
    std::vector<Param> ps{Param(steps * batch, in, r),     Param(in, in, r, -wi, wi),    Param(1, in, r, -wi, wi),
                          Param(in, in, r, -wi, wi),       Param(batch, h, r),           Param(3 * h, in, r, -wi, wi),
                          Param(3 * h, h, r, -wh, wh),     Param(1, 3 * h, r, -wh, wh),  Param(1, 3 * h, r, -wh, wh),
                          Param(3 * h, h, r, -wh, wh),     Param(3 * h, h, r, -wh, wh),  Param(1, 3 * h, r, -wh, wh),
                          Param(1, 3 * h, r, -wh, wh)};
    std::vector<float> proj(std::size_t(steps) * batch * h);
    for (auto& x : proj) x = r.uniform(-1.f, 1.f);
    Tape f32;
    const float loss32 = run(f32, ps, chain, proj, true);
    std::vector<std::vector<float>> g32;
    for (auto& p : ps) g32.push_back(p.g);
    // fp32 through the context: the same numbers up to summation order
    GemmContext context(backend);
    Tape through;
    through.set_matmul(&context, GemmPrecision::F32);
    EXPECT_NEAR(run(through, ps, chain, proj, true), loss32, 1e-5 * (1 + std::fabs(loss32)));
    for (std::size_t k = 0; k < ps.size(); ++k) {
      for (std::size_t e = 0; e < ps[k].g.size(); ++e)
        ASSERT_NEAR(ps[k].g[e], g32[k][e], 1e-4 * (1 + std::fabs(g32[k][e]))) << "param " << k;
    }
    Tape bf;
    bf.set_matmul(&context, GemmPrecision::Bf16);
    EXPECT_EQ(bf.matmul_precision(), GemmPrecision::Bf16);
    const float loss16 = run(bf, ps, chain, proj, true);
    EXPECT_NEAR(loss16, loss32, 2e-2 * (1 + std::fabs(loss32))) << gemm_backend_name(backend);
    EXPECT_NE(loss16, loss32) << "bf16 rounding was not applied";
    for (std::size_t k = 0; k < ps.size(); ++k) {
      double err = 0, norm = 0;
      for (std::size_t e = 0; e < ps[k].g.size(); ++e) {
        err += double(ps[k].g[e] - g32[k][e]) * (ps[k].g[e] - g32[k][e]);
        norm += double(g32[k][e]) * g32[k][e];
      }
      EXPECT_LT(std::sqrt(err), 1e-2 * std::sqrt(norm) + 1e-6)
          << gemm_backend_name(backend) << " param " << k;
    }
  }
}

TEST(Autograd, SumSteps) {
  Rng r(8);
  check_grad({Param(6, 3, r)}, [](Tape& t, const std::vector<Var>& v) { return t.sum_steps(v[0], 3, 0.5f); });
}

TEST(Autograd, Conv2d) {
  Rng r(9);
  Conv2dGeom g;
  g.in_c = 2;
  g.in_h = 5;
  g.in_w = 6;
  g.out_c = 3;
  g.kernel = 3;
  g.stride = 2;
  check_grad({Param(2, 30, r), Param(3, 2 * 9, r), Param(1, 3, r)},
             [g](Tape& t, const std::vector<Var>& v) { return t.conv2d(v[0], g, v[1], v[2]); });
}

TEST(Autograd, ConvReshapeStackRows) {
  // the link encoder's shape of things: conv planes flattened to one row each, rows stacked
  Rng r(15);
  Conv2dGeom g;
  g.in_c = 2;
  g.in_h = 4;
  g.in_w = 4;
  g.out_c = 2;
  g.kernel = 2;
  g.stride = 2;
  check_grad({Param(2, 16, r), Param(2, 16, r), Param(2, 2 * 4, r), Param(1, 2, r), Param(3, 8, r)},
             [g](Tape& t, const std::vector<Var>& v) {
               Var flat[3] = {t.reshape(t.conv2d(v[0], g, v[2], v[3]), 1, 8),
                              t.reshape(t.conv2d(v[1], g, v[2], v[3]), 1, 8), t.slice_rows(v[4], 1, 2)};
               return t.linear(t.stack_rows(flat, 3), v[4]);
             });
}

TEST(Autograd, GatherRowsRepeated) {
  Rng r(16);
  static const int rows[5] = {2, 0, 2, 1, 2};  // row 2 three times: its gradient sums
  check_grad({Param(3, 4, r), Param(2, 4, r)}, [](Tape& t, const std::vector<Var>& v) {
    return t.linear(t.gather_rows(v[0], rows, 5), v[1]);
  });
}

TEST(Autograd, BinaryCrossEntropyOnLogits) {
  Rng r(17);
  static const float targets[6] = {1.f, 0.f, 1.f, 0.f, 1.f, 0.f};
  static const float weights[6] = {1.f, 2.f, 0.f, 0.5f, 1.f, 1.f};
  Param p(6, 1, r, -3.f, 3.f);
  p.v[4] = 40.f;  // far in the tails: stable, no overflow
  p.v[5] = -40.f;
  check_grad({p}, [](Tape& t, const std::vector<Var>& v) { return t.bce_logits(v[0], targets, weights, 3.f); });
  check_grad({p}, [](Tape& t, const std::vector<Var>& v) { return t.bce_logits(v[0], targets, nullptr, 6.f); });
  // the value: softplus(l) - t l, averaged
  Tape t;
  const float l[2] = {0.f, 2.f}, y[2] = {1.f, 0.f};
  Var loss = t.bce_logits(t.constant(l, 2, 1), y, nullptr, 2.f);
  EXPECT_NEAR(t.scalar(loss), 0.5 * (std::log(2.0) + std::log1p(std::exp(2.0))), 1e-6);
}

TEST(Autograd, WeightedMaskedSoftmaxXent) {
  Rng r(10);
  static const int targets[4] = {0, 2, 1, 2};
  static const float weights[4] = {1.f, 0.f, 2.5f, 0.3f};  // row 1 masked
  Param p(4, 5, r, -2.f, 2.f);
  check_grad({p}, [](Tape& t, const std::vector<Var>& v) {
    return t.softmax_xent(v[0], 3, targets, weights, 2.f);
  });
  // the masked row and the columns past valid_cols get no gradient
  Tape t;
  std::vector<float> g(p.v.size(), 0.f);
  Var l = t.param(p.v.data(), g.data(), 4, 5);
  t.backward(t.softmax_xent(l, 3, targets, weights, 2.f));
  for (int c = 0; c < 5; ++c) EXPECT_EQ(g[5 + c], 0.f);
  for (int rr = 0; rr < 4; ++rr) EXPECT_EQ(g[rr * 5 + 3], 0.f);
}

TEST(Autograd, SoftTargetSoftmaxXent) {
  Rng r(13);
  // rows x valid_cols (3): a spread row, a one-hot row, a masked row, a row of mass 0.5
  static const float dist[4 * 3] = {0.2f, 0.5f, 0.3f, 0.f, 0.f, 1.f, 0.4f, 0.6f, 0.f, 0.f, 0.5f, 0.f};
  static const float weights[4] = {1.f, 2.f, 0.f, 0.7f};
  Param p(4, 5, r, -2.f, 2.f);
  check_grad({p}, [](Tape& t, const std::vector<Var>& v) {
    return t.softmax_xent_soft(v[0], 3, dist, weights, 1.5f);
  });
  // one-hot rows give the hard loss and (to rounding) its gradient
  static const int targets[4] = {1, 2, 0, 1};
  static const float onehot[4 * 3] = {0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f};
  std::vector<float> g_hard(p.v.size(), 0.f), g_soft(p.v.size(), 0.f);
  Tape th, ts;
  Var lh = th.softmax_xent(th.param(p.v.data(), g_hard.data(), 4, 5), 3, targets, weights, 1.5f);
  Var ls = ts.softmax_xent_soft(ts.param(p.v.data(), g_soft.data(), 4, 5), 3, onehot, weights, 1.5f);
  EXPECT_EQ(th.scalar(lh), ts.scalar(ls));
  th.backward(lh);
  ts.backward(ls);
  for (std::size_t k = 0; k < g_hard.size(); ++k) EXPECT_NEAR(g_hard[k], g_soft[k], 1e-6) << k;
  // the value: -sum_c q_c log softmax_c, here for one row of two columns
  Tape t;
  const float l[2] = {0.f, 1.f}, q[2] = {0.25f, 0.75f};
  const double lse = std::log(1.0 + std::exp(1.0));
  EXPECT_NEAR(t.scalar(t.softmax_xent_soft(t.constant(l, 1, 2), 2, q, nullptr, 1.f)), 0.25 * lse + 0.75 * (lse - 1.0),
              1e-6);
}

TEST(Autograd, LogSoftmaxEntropyGather) {
  Rng r(11);
  static const int cols[3] = {1, 0, 3};
  check_grad({Param(3, 4, r, -2.f, 2.f)}, [](Tape& t, const std::vector<Var>& v) {
    return t.concat_cols(t.log_softmax(v[0]), t.concat_cols(t.entropy(v[0]), t.gather_cols(v[0], cols)));
  });
}

TEST(Autograd, PpoClipAndValueLoss) {
  Rng r(12);
  // ratios chosen on both sides of the clip range, away from its edges
  static const float old_logp[4] = {-1.0f, -1.0f, -1.0f, -1.0f};
  static const float adv[4] = {1.0f, -0.5f, 2.0f, -1.5f};
  static const float ret[4] = {0.5f, -0.2f, 1.0f, 0.0f};
  Param p(4, 1, r);
  p.v = {-1.02f, -0.7f, -1.5f, -1.01f};  // ratios 0.98, 1.35, 0.61, 0.99
  check_grad({p}, [](Tape& t, const std::vector<Var>& v) {
    return t.add(t.ppo_clip(v[0], old_logp, adv, 0.1f), t.value_loss(v[0], ret));
  });
  // clipped rows carry no policy gradient: ratio 1.35 with A < 0 is not clipped (pessimistic),
  // ratio 0.61 with A > 0 is not clipped either; ratio 1.35 with A > 0 would be.
  Tape t;
  std::vector<float> g(4, 0.f);
  float lp[1] = {-0.7f};
  static const float a1[1] = {1.0f};
  Var l = t.param(lp, g.data(), 1, 1);
  t.backward(t.ppo_clip(l, old_logp, a1, 0.1f));
  EXPECT_EQ(g[0], 0.f);
}

TEST(Autograd, MeanAll) {
  Rng r(13);
  check_grad({Param(3, 3, r)}, [](Tape& t, const std::vector<Var>& v) { return t.mean_all(t.tanh(v[0])); });
}

TEST(Autograd, NoAllocationAfterWarmup) {
  Rng r(14);
  std::vector<float> x(64 * 32), w(96 * 32), g(w.size());
  for (auto& v : x) v = r.uniform(-1, 1);
  for (auto& v : w) v = r.uniform(-1, 1);
  Tape t;
  uint64_t growth_after_warmup = 0;
  for (int step = 0; step < 5; ++step) {
    t.reset();
    if (step == 2) growth_after_warmup = t.arena().growth_events();
    Var X = t.constant(x.data(), 64, 32);
    Var W = t.param(w.data(), g.data(), 96, 32);
    Var y = t.tanh(t.linear(X, W));
    for (int k = 0; k < 100; ++k) y = t.sigmoid(t.add(y, y));  // > one chunk of tape memory
    t.backward(t.mean_all(y));
  }
  EXPECT_EQ(t.arena().blocks(), 1u);
  EXPECT_EQ(t.arena().growth_events(), growth_after_warmup);
}

}  // namespace
}  // namespace tp::train
