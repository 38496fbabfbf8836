// The one tensor view type of the runtime: a row-major float matrix that does not own its data.
// Weights loaded from a .tpw file, the trainer's parameters and scratch memory are all seen
// through it; `eigen()` gives an Eigen::Map for the kernels.
#pragma once

#include <cstdint>

#include <Eigen/Core>

namespace tp {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMap = Eigen::Map<RowMatrix>;
using ConstRowMap = Eigen::Map<const RowMatrix>;
using VecMap = Eigen::Map<Eigen::VectorXf>;
using ConstVecMap = Eigen::Map<const Eigen::VectorXf>;

struct MatView {
  const float* data = nullptr;
  int rows = 0;
  int cols = 0;  // a vector is a 1 x n or n x 1 view; bias vectors are stored as rows = 1

  int64_t size() const { return int64_t(rows) * cols; }
  ConstRowMap eigen() const { return ConstRowMap(data, rows, cols); }
  const float* row(int r) const { return data + int64_t(r) * cols; }
};

struct MutMatView {
  float* data = nullptr;
  int rows = 0;
  int cols = 0;

  int64_t size() const { return int64_t(rows) * cols; }
  RowMap eigen() const { return RowMap(data, rows, cols); }
  float* row(int r) const { return data + int64_t(r) * cols; }
  operator MatView() const { return MatView{data, rows, cols}; }
};

}  // namespace tp
