// Tests of integer models: a .tpw image in memory, and a file rebuilt with one tensor or
// hyper-parameter edited (the corrupt-file cases of every quantized model).
#pragma once

#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "topoplan/core/arena.h"
#include "topoplan/core/tpw.h"

namespace tp::test {

// A .tpw image in aligned memory and the file parsed from it.
struct Image {
  AlignedBuffer bytes;
  std::size_t size = 0;
  WeightFile file;
};

inline bool to_image(const WeightWriter& w, Image* out) {
  const std::vector<uint8_t> b = w.serialize();
  out->bytes = allocate_aligned(b.size());
  out->size = b.size();
  std::memcpy(out->bytes.get(), b.data(), b.size());
  return WeightFile::from_buffer(out->bytes.get(), out->size, &out->file, nullptr) == TP_OK;
}

struct Tensor {
  std::string name;
  DType dtype;
  std::vector<int64_t> shape;
  std::vector<uint8_t> data;
  std::vector<float> scale;  // empty: not quantized
  std::vector<int32_t> zero;
};

using Edit = std::function<void(std::vector<HParam>&, std::vector<Tensor>&)>;

inline bool rebuild(const WeightFile& f, const Edit& edit, Image* out) {
  std::vector<HParam> hp = f.hparams();
  std::vector<Tensor> ts;
  for (const TensorInfo& t : f.tensors()) {
    Tensor x{t.name, t.dtype, std::vector<int64_t>(t.shape, t.shape + t.ndim), {}, {}, {}};
    const uint8_t* p = static_cast<const uint8_t*>(t.data);
    x.data.assign(p, p + t.bytes);
    if (t.quant.channels > 0) {
      x.scale.assign(t.quant.scale, t.quant.scale + t.quant.channels);
      x.zero.assign(t.quant.zero_point, t.quant.zero_point + t.quant.channels);
    }
    ts.push_back(std::move(x));
  }
  edit(hp, ts);
  WeightWriter w(f.kind());
  for (const HParam& h : hp)
    if (w.set_hparam(h.key, h.value) != TP_OK) return false;
  for (const Tensor& t : ts) {
    const Status s = t.scale.empty() ? w.add_tensor(t.name, t.dtype, t.shape, t.data.data())
                                     : w.add_quantized(t.name, t.dtype, t.shape, t.data.data(), 0, t.scale.data(),
                                                       t.zero.data());
    if (s != TP_OK) return false;
  }
  return to_image(w, out);
}

inline Tensor* find(std::vector<Tensor>& ts, const std::string& name) {
  for (Tensor& t : ts)
    if (t.name == name) return &t;
  return nullptr;
}

inline float* f32(Tensor* t) { return reinterpret_cast<float*>(t->data.data()); }

}  // namespace tp::test
