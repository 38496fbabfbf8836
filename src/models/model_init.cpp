#include "topoplan/models/model_init.h"

#include <cmath>

#include <Eigen/QR>

#include "topoplan/map/edge_calibration.h"

namespace tp {

void orthogonal_matrix(int rows, int cols, Rng& rng, float* out) {
  // QR of the tall orientation, then transpose back when the matrix is wide
  const bool wide = rows < cols;
  const int tall = wide ? cols : rows, narrow = wide ? rows : cols;
  Eigen::MatrixXd g(tall, narrow);
  for (int c = 0; c < narrow; ++c)
    for (int r = 0; r < tall; ++r) g(r, c) = rng.normal();
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(g);
  Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(tall, narrow);
  const Eigen::MatrixXd R = qr.matrixQR().topRows(narrow).triangularView<Eigen::Upper>();
  for (int c = 0; c < narrow; ++c) {
    if (R(c, c) < 0.0) q.col(c) *= -1.0;
  }
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) out[std::size_t(r) * cols + c] = float(wide ? q(c, r) : q(r, c));
}

void init_tensor(const TensorSpec& spec, Rng& rng, std::vector<float>* out) {
  int64_t count = 1;
  for (int64_t d : spec.shape) count *= d;
  out->assign(std::size_t(count), 0.0f);
  const int rows = spec.shape.empty() ? 1 : int(spec.shape[0]);
  const int cols = rows == 0 ? 0 : int(count / rows);
  switch (spec.init) {
    case InitKind::Linear:
      orthogonal_matrix(rows, cols, rng, out->data());
      break;
    case InitKind::Bias:
      for (float& v : *out) v = 0.1f;
      break;
    case InitKind::GruInput: {
      const float bound = float(std::sqrt(6.0 / double(rows + cols)));
      for (float& v : *out) v = rng.uniform(-bound, bound);
      break;
    }
    case InitKind::GruHidden: {
      const int H = rows / 3;
      for (int gate = 0; gate < 3; ++gate) {
        orthogonal_matrix(H, cols, rng, out->data() + std::size_t(gate) * H * cols);
      }
      break;
    }
    case InitKind::GruBias:
      break;
    case InitKind::EdgeCalibration:
      if (count > kEdgeCalibrationLogitSum) (*out)[kEdgeCalibrationLogitSum] = 0.5f;
      break;
  }
}

Status init_weights(const ModelSpec& spec, uint64_t seed, WeightWriter* writer, ErrorDetail* detail) {
  if (writer == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no writer");
  for (const HParam& p : spec.hparams) TP_RETURN_IF_ERROR(writer->set_hparam(p.key, p.value, detail));
  Rng rng(seed);
  std::vector<float> values;
  for (const TensorSpec& t : spec.tensors) {
    init_tensor(t, rng, &values);
    TP_RETURN_IF_ERROR(writer->add_f32(t.name, t.shape, values.data(), detail));
  }
  return TP_OK;
}

}  // namespace tp
