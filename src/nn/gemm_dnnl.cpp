// The oneDNN backend of GemmContext: one matmul primitive per shape, created on first use and
// kept for the life of the context (primitive creation is far dearer than a small product).
// Execution goes through the C API with argument arrays kept in the cache entry, so a cache hit
// allocates nothing.
#include <dlfcn.h>

#include <cstdint>
#include <cstring>
#include <string>
#include <unordered_map>
#include <vector>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define TP_HAVE_BF16_CONVERT 1
#endif

#include <oneapi/dnnl/dnnl.hpp>

#include "nn/gemm_dnnl.h"

namespace tp {

namespace {

struct GemmKey {
  int m, n, k, lda, ldb, ldc;
  bool trans_a, trans_b, accumulate, has_bias, bf16;
  const float* packed_from;  // the constant weight a packed copy was made of, else null
  bool operator==(const GemmKey& o) const {
    return m == o.m && n == o.n && k == o.k && lda == o.lda && ldb == o.ldb && ldc == o.ldc &&
           trans_a == o.trans_a && trans_b == o.trans_b && accumulate == o.accumulate &&
           has_bias == o.has_bias && bf16 == o.bf16 && packed_from == o.packed_from;
  }
};

struct GemmKeyHash {
  std::size_t operator()(const GemmKey& k) const {
    uint64_t h = 1469598103934665603ull;  // FNV-1a over the fields
    auto mix = [&h](uint64_t v) {
      h ^= v;
      h *= 1099511628211ull;
    };
    mix(uint64_t(uint32_t(k.m)));
    mix(uint64_t(uint32_t(k.n)));
    mix(uint64_t(uint32_t(k.k)));
    mix(uint64_t(uint32_t(k.lda)) << 32 | uint32_t(k.ldb));
    mix(uint64_t(uint32_t(k.ldc)));
    mix(uint64_t(k.trans_a) | uint64_t(k.trans_b) << 1 | uint64_t(k.accumulate) << 2 | uint64_t(k.has_bias) << 3 |
        uint64_t(k.bf16) << 4);
    mix(uint64_t(reinterpret_cast<uintptr_t>(k.packed_from)));
    return std::size_t(h);
  }
};

struct GemmEntry {
  GemmKey key;
  dnnl::matmul primitive;
  dnnl::memory src, weights, dst, bias;
  bool packed = false;  // weights hold a packed copy: their handle is never reset
  // bf16: A and B are rounded into these (contiguous, stored layout) before each product
  std::vector<uint16_t> a16, b16;
  dnnl_exec_arg_t args[4];
  int nargs = 0;
};

// The stored rows x cols matrix (row stride ld) to contiguous bf16, nearest even.
#if defined(TP_HAVE_BF16_CONVERT)
__attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16"))) void to_bf16_avx512(const float* src, int rows, int cols,
                                                                    int ld, uint16_t* dst) {
  for (int r = 0; r < rows; ++r) {
    const float* s = src + std::size_t(r) * std::size_t(ld);
    uint16_t* d = dst + std::size_t(r) * std::size_t(cols);
    int c = 0;
    for (; c + 16 <= cols; c += 16) {
      const __m256bh v = _mm512_cvtneps_pbh(_mm512_loadu_ps(s + c));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(d + c), reinterpret_cast<const __m256i&>(v));
    }
    if (c < cols) {
      const __mmask16 m = __mmask16((1u << (cols - c)) - 1u);
      const __m256bh v = _mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(m, s + c));
      _mm256_mask_storeu_epi16(d + c, m, reinterpret_cast<const __m256i&>(v));
    }
  }
}
#endif

void to_bf16_scalar(const float* src, int rows, int cols, int ld, uint16_t* dst) {
  for (int r = 0; r < rows; ++r) {
    const float* s = src + std::size_t(r) * std::size_t(ld);
    uint16_t* d = dst + std::size_t(r) * std::size_t(cols);
    for (int c = 0; c < cols; ++c) {
      const float x = round_to_bf16(s[c]);
      uint32_t bits;
      std::memcpy(&bits, &x, sizeof bits);
      d[c] = uint16_t(bits >> 16);
    }
  }
}

void to_bf16(const float* src, int rows, int cols, int ld, uint16_t* dst) {
#if defined(TP_HAVE_BF16_CONVERT)
  static const bool native = __builtin_cpu_supports("avx512bf16");
  if (native) {
    to_bf16_avx512(src, rows, cols, ld, dst);
    return;
  }
#endif
  to_bf16_scalar(src, rows, cols, ld, dst);
}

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

// A trainer on graphs of 12..32 nodes meets a few hundred shapes per worker; past this many the
// cache starts over (a miss only costs a primitive creation).
constexpr std::size_t kMaxEntries = 4096;

}  // namespace

class DnnlGemmCache {
 public:
  DnnlGemmCache() : engine_(dnnl::engine::kind::cpu, 0), stream_(engine_) {
    omp_get_ = reinterpret_cast<OmpGetFn>(dlsym(RTLD_DEFAULT, "omp_get_max_threads"));
    omp_set_ = reinterpret_cast<OmpSetFn>(dlsym(RTLD_DEFAULT, "omp_set_num_threads"));
    entries_.reserve(16);
  }

  bool run(const GemmArgs& g) {
    const bool bf16 = g.precision == GemmPrecision::Bf16;
    const GemmKey key{g.m,         g.n,       g.k,  g.lda, g.ldb, g.ldc, g.trans_a, g.trans_b, g.beta != 0.0f,
                      g.bias != nullptr, bf16, g.b_constant && !bf16 ? g.b : nullptr};
    OmpSingleThread guard(omp_get_, omp_set_);
    GemmEntry* e = find(key);
    if (e == nullptr) e = create(key);
    if (e == nullptr) return false;
    if (bf16) {
      to_bf16(g.a, g.trans_a ? g.k : g.m, g.trans_a ? g.m : g.k, g.lda, e->a16.data());
      to_bf16(g.b, g.trans_b ? g.n : g.k, g.trans_b ? g.k : g.n, g.ldb, e->b16.data());
    } else {
      e->src.set_data_handle(const_cast<float*>(g.a));
      if (!e->packed) e->weights.set_data_handle(const_cast<float*>(g.b));
    }
    e->dst.set_data_handle(g.c);
    if (g.bias != nullptr) e->bias.set_data_handle(const_cast<float*>(g.bias));
    if (dnnl_primitive_execute(e->primitive.get(), stream_.get(), e->nargs, e->args) != dnnl_success)
      return false;
    return dnnl_stream_wait(stream_.get()) == dnnl_success;
  }

  // A small bf16 product tells whether oneDNN has a native kernel for it on this CPU.
  bool bf16_native() {
    try {
      using dt = dnnl::memory::data_type;
      using dims = dnnl::memory::dims;
      dnnl::memory::desc a(dims{64, 64}, dt::bf16, dims{64, 1}), b(dims{64, 64}, dt::bf16, dims{64, 1}),
          c(dims{64, 64}, dt::f32, dims{64, 1});
      dnnl::matmul::primitive_desc pd(dnnl::matmul::desc(a, b, c), engine_);
      const std::string impl = pd.impl_info_str();
      return impl.find("amx") != std::string::npos || impl.find("bf16") != std::string::npos;
    } catch (const dnnl::error&) {
      return false;
    }
  }

  int size() const { return int(entries_.size()); }
  int64_t misses() const { return misses_; }

 private:
  GemmEntry* find(const GemmKey& key) {
    if (last_ < entries_.size() && entries_[last_].key == key) return &entries_[last_];
    const auto it = index_.find(key);
    if (it == index_.end()) return nullptr;
    last_ = it->second;
    return &entries_[last_];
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
      // bf16 inputs are the contiguous rounded copies: their row strides are the stored widths
      const dt in_type = key.bf16 ? dt::bf16 : dt::f32;
      const dnnl::memory::dim lda = key.bf16 ? (key.trans_a ? m : k) : key.lda;
      const dnnl::memory::dim ldb = key.bf16 ? (key.trans_b ? k : n) : key.ldb;
      dnnl::memory::desc src_md = key.trans_a ? dnnl::memory::desc(dims{m, k}, in_type, dims{1, lda})
                                              : dnnl::memory::desc(dims{m, k}, in_type, dims{lda, 1});
      dnnl::memory::desc wei_md = key.trans_b ? dnnl::memory::desc(dims{k, n}, in_type, dims{1, ldb})
                                              : dnnl::memory::desc(dims{k, n}, in_type, dims{ldb, 1});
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
      if (key.bf16) {
        // the handles point at the entry's own rounded copies for good
        e.a16.resize(std::size_t(m) * std::size_t(k));
        e.b16.resize(std::size_t(k) * std::size_t(n));
      }
      e.src = dnnl::memory(src_md, engine_, key.bf16 ? static_cast<void*>(e.a16.data()) : DNNL_MEMORY_NONE);
      if (key.bf16) {
        e.weights = dnnl::memory(wei_md, engine_, e.b16.data());
      } else if (key.packed_from != nullptr) {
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
    if (entries_.size() >= kMaxEntries) {
      entries_.clear();
      index_.clear();
    }
    index_.emplace(key, entries_.size());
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
  std::vector<GemmEntry> entries_;  // entries hold C handles and buffers that survive moves
  std::unordered_map<GemmKey, std::size_t, GemmKeyHash> index_;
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
bool dnnl_cache_bf16_native(DnnlGemmCache* cache) { return cache != nullptr && cache->bf16_native(); }

}  // namespace detail
}  // namespace tp
