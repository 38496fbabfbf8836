// The oneDNN backend of GemmContext: one matmul primitive per shape, created on first use and
// kept for the life of the context (primitive creation is far dearer than a small product).
// Execution goes through the C API with argument arrays kept in the cache entry, so a cache hit
// allocates nothing.
#include <dlfcn.h>

#include <cstring>
#include <vector>

#include <oneapi/dnnl/dnnl.hpp>

#include "nn/gemm_dnnl.h"

namespace tp {

namespace {

struct GemmKey {
  int m, n, k, lda, ldb, ldc;
  bool trans_b, accumulate, has_bias;
  const float* packed_from;  // the constant weight a packed copy was made of, else null
  bool operator==(const GemmKey& o) const {
    return m == o.m && n == o.n && k == o.k && lda == o.lda && ldb == o.ldb && ldc == o.ldc &&
           trans_b == o.trans_b && accumulate == o.accumulate && has_bias == o.has_bias &&
           packed_from == o.packed_from;
  }
};

struct GemmEntry {
  GemmKey key;
  dnnl::matmul primitive;
  dnnl::memory src, weights, dst, bias;
  bool packed = false;  // weights hold a packed copy: their handle is never reset
  dnnl_exec_arg_t args[4];
  int nargs = 0;
};

using OmpGetFn = int (*)();
using OmpSetFn = void (*)(int);

// Keeps oneDNN's OpenMP runtime on one thread for the products of this context: a state's
// threads are its own workers, each running single-threaded products.
class OmpSingleThread {
 public:
  OmpSingleThread(OmpGetFn get, OmpSetFn set) : set_(set) {
    if (get != nullptr && set != nullptr) {
      previous_ = get();
      if (previous_ != 1) set(1);
    }
  }
  ~OmpSingleThread() {
    if (set_ != nullptr && previous_ > 1) set_(previous_);
  }

 private:
  OmpSetFn set_ = nullptr;
  int previous_ = 1;
};

constexpr std::size_t kMaxEntries = 128;

}  // namespace

class DnnlGemmCache {
 public:
  DnnlGemmCache() : engine_(dnnl::engine::kind::cpu, 0), stream_(engine_) {
    omp_get_ = reinterpret_cast<OmpGetFn>(dlsym(RTLD_DEFAULT, "omp_get_max_threads"));
    omp_set_ = reinterpret_cast<OmpSetFn>(dlsym(RTLD_DEFAULT, "omp_set_num_threads"));
    entries_.reserve(16);
  }

  bool run(const GemmArgs& g) {
    const GemmKey key{g.m, g.n, g.k, g.lda, g.ldb, g.ldc, g.trans_b, g.beta != 0.0f, g.bias != nullptr,
                      g.b_constant ? g.b : nullptr};
    OmpSingleThread guard(omp_get_, omp_set_);
    GemmEntry* e = find(key);
    if (e == nullptr) e = create(key);
    if (e == nullptr) return false;
    e->src.set_data_handle(const_cast<float*>(g.a));
    if (!e->packed) e->weights.set_data_handle(const_cast<float*>(g.b));
    e->dst.set_data_handle(g.c);
    if (g.bias != nullptr) e->bias.set_data_handle(const_cast<float*>(g.bias));
    if (dnnl_primitive_execute(e->primitive.get(), stream_.get(), e->nargs, e->args) != dnnl_success)
      return false;
    return dnnl_stream_wait(stream_.get()) == dnnl_success;
  }

  int size() const { return int(entries_.size()); }
  int64_t misses() const { return misses_; }

 private:
  GemmEntry* find(const GemmKey& key) {
    if (last_ < entries_.size() && entries_[last_].key == key) return &entries_[last_];
    for (std::size_t i = 0; i < entries_.size(); ++i) {
      if (entries_[i].key == key) {
        last_ = i;
        return &entries_[i];
      }
    }
    return nullptr;
  }

  GemmEntry* create(const GemmKey& key) {
    ++misses_;
    using dt = dnnl::memory::data_type;
    using dims = dnnl::memory::dims;
    const dnnl::memory::dim m = key.m, n = key.n, k = key.k;
    GemmEntry e;
    e.key = key;
    // dnnl and its C++ wrapper report failures by exceptions: none may leave the runtime
    try {
      dnnl::memory::desc src_md(dims{m, k}, dt::f32, dims{key.lda, 1});
      dnnl::memory::desc wei_md = key.trans_b ? dnnl::memory::desc(dims{k, n}, dt::f32, dims{1, key.ldb})
                                              : dnnl::memory::desc(dims{k, n}, dt::f32, dims{key.ldb, 1});
      dnnl::memory::desc dst_md(dims{m, n}, dt::f32, dims{key.ldc, 1});
      dnnl::memory::desc bias_md(dims{1, n}, dt::f32, dims{n, 1});
      dnnl::primitive_attr attr;
      if (key.accumulate) {
        dnnl::post_ops ops;
        ops.append_sum(1.0f);
        attr.set_post_ops(ops);
      }
      // a constant weight lets oneDNN choose its layout: packed once here, not at every call
      const dnnl::memory::desc any_md(dims{k, n}, dt::f32, dnnl::memory::format_tag::any);
      const dnnl::memory::desc& chosen_md = key.packed_from != nullptr ? any_md : wei_md;
      auto desc = key.has_bias ? dnnl::matmul::desc(src_md, chosen_md, bias_md, dst_md)
                               : dnnl::matmul::desc(src_md, chosen_md, dst_md);
      dnnl::matmul::primitive_desc pd(desc, attr, engine_);
      e.primitive = dnnl::matmul(pd);
      e.src = dnnl::memory(src_md, engine_, DNNL_MEMORY_NONE);
      if (key.packed_from != nullptr) {
        dnnl::memory user(wei_md, engine_, const_cast<float*>(key.packed_from));
        e.weights = dnnl::memory(pd.weights_desc(), engine_);
        dnnl::reorder(user, e.weights).execute(stream_, user, e.weights);
        stream_.wait();
        e.packed = true;
      } else {
        e.weights = dnnl::memory(wei_md, engine_, DNNL_MEMORY_NONE);
      }
      e.dst = dnnl::memory(dst_md, engine_, DNNL_MEMORY_NONE);
      if (key.has_bias) e.bias = dnnl::memory(bias_md, engine_, DNNL_MEMORY_NONE);
    } catch (const dnnl::error&) {
      return nullptr;
    }
    if (entries_.size() >= kMaxEntries) entries_.erase(entries_.begin());
    entries_.push_back(std::move(e));
    GemmEntry& s = entries_.back();
    s.nargs = 0;
    s.args[s.nargs++] = {DNNL_ARG_SRC, s.src.get()};
    s.args[s.nargs++] = {DNNL_ARG_WEIGHTS, s.weights.get()};
    s.args[s.nargs++] = {DNNL_ARG_DST, s.dst.get()};
    if (key.has_bias) s.args[s.nargs++] = {DNNL_ARG_BIAS, s.bias.get()};
    last_ = entries_.size() - 1;
    return &s;
  }

  dnnl::engine engine_;
  dnnl::stream stream_;
  OmpGetFn omp_get_ = nullptr;
  OmpSetFn omp_set_ = nullptr;
  std::vector<GemmEntry> entries_;
  std::size_t last_ = 0;
  int64_t misses_ = 0;
};

namespace detail {

DnnlGemmCache* dnnl_cache_create() {
  try {
    return new DnnlGemmCache();
  } catch (...) {
    return nullptr;
  }
}

void dnnl_cache_destroy(DnnlGemmCache* cache) { delete cache; }

bool dnnl_cache_run(DnnlGemmCache* cache, const GemmArgs& args) { return cache->run(args); }

int dnnl_cache_size(const DnnlGemmCache* cache) { return cache == nullptr ? 0 : cache->size(); }
int64_t dnnl_cache_misses(const DnnlGemmCache* cache) { return cache == nullptr ? 0 : cache->misses(); }

}  // namespace detail
}  // namespace tp
