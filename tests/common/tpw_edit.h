// Tests of integer models: a .tpw image in memory, a file rebuilt with one tensor or
// hyper-parameter edited, and the check every quantized model's corrupt-file cases share.
#pragma once

#include <cstring>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "topoplan.h"
#include "topoplan/core/arena.h"
#include "topoplan/core/tpw.h"

namespace tp::test {

// A .tpw image in aligned memory and the file parsed from it (from serialized bytes or a writer).
struct Image {
  AlignedBuffer bytes;
  std::size_t size = 0;
  WeightFile file;
};

inline bool to_image(const std::vector<uint8_t>& b, Image* out) {
  out->bytes = allocate_aligned(b.size());
  out->size = b.size();
  std::memcpy(out->bytes.get(), b.data(), b.size());
  return WeightFile::from_buffer(out->bytes.get(), out->size, &out->file, nullptr) == TP_OK;
}
inline bool to_image(const WeightWriter& w, Image* out) { return to_image(w.serialize(), out); }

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

struct Corruption {
  const char* what;
  Status expect;
  Edit edit;
};

// Each case loads with its own status, leaves the output untouched, and the C API agrees.
template <typename Model>
void expect_refused(const WeightFile& good, const std::vector<Corruption>& cases) {
  for (const Corruption& c : cases) {
    Image bad;
    ASSERT_TRUE(rebuild(good, c.edit, &bad)) << c.what;
    std::unique_ptr<Model> out;
    ASSERT_EQ(Model::load(good, &out, nullptr), TP_OK);
    const Model* before = out.get();
    ErrorDetail d;
    EXPECT_EQ(Model::load(bad.file, &out, &d), c.expect) << c.what << ": " << d.text;
    EXPECT_EQ(out.get(), before) << c.what;
    EXPECT_GT(std::strlen(d.text), 0u) << c.what;
    tp_model* m = reinterpret_cast<tp_model*>(&d);
    EXPECT_EQ(tp_model_load_buffer(bad.bytes.get(), bad.size, &m, nullptr, 0), c.expect) << c.what;
    EXPECT_EQ(m, nullptr) << c.what;
  }
  Image same;
  ASSERT_TRUE(rebuild(good, [](std::vector<HParam>&, std::vector<Tensor>&) {}, &same));
  std::unique_ptr<Model> ok;
  EXPECT_EQ(Model::load(same.file, &ok, nullptr), TP_OK);
}

}  // namespace tp::test
