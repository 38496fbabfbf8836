// Random initial weights for any ModelSpec, as the authors initialise their networks:
//   Linear / conv weights  orthogonal (gain 1; a conv weight is seen as [out, in * kh * kw])
//   Linear / conv biases   0.1
//   GRU weight_ih          Xavier uniform over the whole [3H x in] matrix
//   GRU weight_hh          orthogonal, each of the three [H x H] gate blocks on its own
//   GRU biases             0
// Deterministic for a seed (tp::Rng only), so `topoplan init` and the trainer agree.
#pragma once

#include <cstdint>
#include <vector>

#include "topoplan/core/error.h"
#include "topoplan/core/rng.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/model_spec.h"

namespace tp {

// Fills `out` with product(shape) values for one tensor.
void init_tensor(const TensorSpec& spec, Rng& rng, std::vector<float>* out);

// A rows x cols matrix with orthonormal rows (rows <= cols) or columns (rows > cols), from the
// QR factorisation of a standard normal matrix with the signs of R's diagonal folded in.
void orthogonal_matrix(int rows, int cols, Rng& rng, float* out);

// Adds the spec's hyper-parameters and every tensor, initialised in spec order from one Rng
// seeded with `seed`.
Status init_weights(const ModelSpec& spec, uint64_t seed, WeightWriter* writer, ErrorDetail* detail);

}  // namespace tp
