// libFuzzer target: a .safetensors file (tp::data::parse_safetensors), as `topoplan convert` reads
// weights and train-planner --resume reads checkpoints: what parses goes on through the converter
// (safetensors_to_tpw, then the model check of the weights it builds) and through a tiny trainer's
// resume (every metadata field and tensor checked; the checksum is left out, as if fixed up).
// Seeds: safetensors written by convert and by a tiny train-planner run (tools/fuzz.sh).
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <vector>

#include "data/safetensors.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/policy.h"
#include "train/planner_trainer.h"

namespace {

// a tiny trainer: 8 synthetic graphs, batch 4, 1 thread, seed 1 (the seed checkpoints of
// tools/fuzz.sh are this trainer's, written by LLVMFuzzerInitialize)
tp::train::PlannerTrainOptions tiny_options() {
  tp::train::PlannerTrainOptions o;
  o.config.N = 8;
  o.config.K = 0;
  o.config.M = o.config.H = o.config.R = 8;
  o.config.steps = 2;
  o.config.use_visual = false;
  o.epochs = 2;
  o.batch = 4;
  o.threads = 1;
  o.validate = false;
  return o;
}

const std::vector<tp::train::PlanGraph>& graphs() {
  static const std::vector<tp::train::PlanGraph> g = [] {
    tp::train::SynthConfig sc;
    sc.n_min = 4;
    sc.n_max = 8;
    std::vector<tp::data::Graph> v;
    for (int k = 0; k < 8; ++k) v.push_back(tp::train::generate_graph(sc, 100 + uint64_t(k)));
    return tp::train::prepare_graphs(std::move(v));
  }();
  return g;
}

tp::train::PlannerTrainer& trainer() {
  static tp::train::PlannerTrainer t(tiny_options(), &graphs(), nullptr);
  return t;
}

}  // namespace

// TOPOPLAN_FUZZ_SEED_OUT=PATH: write the tiny trainer's checkpoint after 3 steps there (a seed)
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* out = std::getenv("TOPOPLAN_FUZZ_SEED_OUT")) {
    tp::train::PlannerTrainOptions o = tiny_options();
    o.checkpoint_path = out;
    o.stop_after_steps = 3;
    tp::train::PlannerTrainer t(o, &graphs(), nullptr);
    tp::ErrorDetail e;
    if (t.train(nullptr, nullptr, &e) != TP_OK) std::abort();
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  tp::data::SafeTensorsFile f;
  tp::ErrorDetail e;
  if (tp::data::parse_safetensors(data, size, &f, &e) != TP_OK) return 0;
  // weights: to .tpw bytes, read back (64-byte aligned, as the reader requires) and loaded
  tp::ModelKind kind;
  if (tp::data::model_kind_from_metadata(f, &kind, &e) == TP_OK) {
    tp::WeightWriter w(kind);
    if (tp::data::safetensors_to_tpw(f, &w, &e) == TP_OK) {
      const std::vector<uint8_t> bytes = w.serialize();
      const std::size_t padded = (bytes.size() + 63) & ~std::size_t(63);
      uint8_t* buf = static_cast<uint8_t*>(std::aligned_alloc(64, padded ? padded : 64));
      std::memcpy(buf, bytes.data(), bytes.size());
      tp::WeightFile file;
      if (tp::WeightFile::from_buffer(buf, bytes.size(), &file, &e) == TP_OK) {
        std::unique_ptr<tp::PlannerGnn> p;
        std::unique_ptr<tp::LinkClassifier> l;
        std::unique_ptr<tp::Policy> q;
        if (kind == tp::ModelKind::Planner) tp::PlannerGnn::load(file, &p, &e);
        if (kind == tp::ModelKind::LinkClassifier) tp::LinkClassifier::load(file, &l, &e);
        if (kind == tp::ModelKind::Policy) tp::Policy::load(file, &q, &e);
      }
      std::free(buf);
    }
  }
  // checkpoints: every field and tensor checked before anything changes
  tp::train::PlannerTrainer& t = trainer();
  if (t.resume_from(f, "fuzz.safetensors", &e) == TP_OK && (t.step() < 0 || t.epoch() > 2)) std::abort();
  return 0;
}
