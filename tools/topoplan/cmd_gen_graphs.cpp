// topoplan gen-graphs: synthetic planning graphs (src/train/synthetic_graphs.h documents the
// world, E*, D and the noise model of E) in seeded train / val / test splits.
#include <cmath>
#include <memory>
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "dist/communicator.h"
#include "train/synthetic_graph_set.h"

namespace {

using tp::train::SynthConfig;
using tp::train::SynthSetSpec;

int run_gen_graphs(const std::vector<std::string>& argv) {
  const char* cmd = "gen-graphs";
  tp::cli::Args args(argv, {"json", "help"});
  const std::vector<std::string> known = {"out",   "train", "val",   "test",  "seed",          "n-min", "n-max",
                                          "range", "walls", "stubs", "noise", "json-examples", "json",  "help"};
  if (args.has("help")) {
    std::printf(
        "usage: topoplan gen-graphs --out DIR [--train 4000] [--val 200] [--test 500] [--seed 1]\n"
        "         [--n-min 12] [--n-max 32] [--range 4] [--walls 3] [--stubs 2] [--noise 0.08]\n"
        "         [--json-examples 3] [--json]\n"
        "Writes DIR/{train,val,test}.tpg (binary graph sets), DIR/json/<split>_<i>.json examples\n"
        "and DIR/manifest.json (the generator's parameters and seeds). Under mpirun -np P rank r makes\n"
        "the graphs i %% P == r in DIR/shards/<r>-of-<P>, rank 0 interleaves them (same bytes).\n");
    return 0;
  }
  const auto unknown = args.unknown(known);
  if (!unknown.empty()) return tp::cli::usage_error(cmd, "unknown option --" + unknown[0]);
  const std::string out = args.get("out");
  if (out.empty()) return tp::cli::usage_error(cmd, "--out DIR is required");
  SynthConfig sc;
  const int counts[3] = {args.get_int32("train", 4000), args.get_int32("val", 200),
                         args.get_int32("test", 500)};
  const uint64_t seed = uint64_t(args.get_int("seed", 1));
  sc.n_min = args.get_int32("n-min", sc.n_min);
  sc.n_max = args.get_int32("n-max", sc.n_max);
  sc.max_range = float(args.get_double("range", sc.max_range));
  sc.long_walls = args.get_int32("walls", sc.long_walls);
  sc.stubs = args.get_int32("stubs", sc.stubs);
  sc.noise = float(args.get_double("noise", sc.noise));
  const int examples = args.get_int32("json-examples", 3);
  if (!args.ok()) return tp::cli::usage_error(cmd, args.error());
  if (sc.n_min < 2 || sc.n_max > 32 || sc.n_min > sc.n_max)
    return tp::cli::usage_error(cmd, "need 2 <= --n-min <= --n-max <= 32");
  for (int c : counts)
    if (c < 0 || c > 10000000) return tp::cli::usage_error(cmd, "split sizes must be in [0, 1e7]");
  if (!(sc.max_range > 0.f) || !(sc.noise >= 0.f) || sc.long_walls < 0 || sc.stubs < 0)
    return tp::cli::usage_error(cmd, "--range must be > 0, --noise >= 0, --walls/--stubs >= 0");

  std::unique_ptr<tp::dist::Communicator> world;
  tp::ErrorDetail d;
  if (tp::dist::open_world(&world, &d) != TP_OK) return tp::cli::failure(cmd, d.text);
  SynthSetSpec spec;
  spec.config = sc;
  spec.seed = seed;
  for (int s = 0; s < 3; ++s) spec.counts[s] = counts[s];
  spec.json_examples = examples;
  std::unique_ptr<tp::cli::Progress> progress;  // rank 0's share of the graphs
  const auto on_progress = [&](int64_t done, int64_t total) {
    if (!progress) progress.reset(new tp::cli::Progress("gen-graphs", total, "graphs"));
    progress->update(done);
  };
  const double t0 = tp::cli::now_seconds();
  nlohmann::json manifest, per_rank;
  if (tp::train::write_synthetic_set(spec, out, *world, on_progress, &manifest, &d, &per_rank) != TP_OK)
    return tp::cli::failure(cmd, d.text);
  if (progress) progress->finish();
  if (world->rank() != 0) return 0;
  const nlohmann::json& summary = manifest["splits"];
  const char* const* names = tp::train::kSynthSplitNames;
  if (args.has("json")) {
    nlohmann::json report = manifest;
    report["ranks"] = world->size();
    report["seconds"] = tp::cli::now_seconds() - t0;
    report["per_rank"] = per_rank;
    std::printf("%s\n", report.dump().c_str());
  } else {
    for (int s = 0; s < 3; ++s) {
      const auto& j = summary[names[s]];
      std::printf("%-5s %7d graphs  mean n %.1f  mean edges %.1f  mean hops %.2f  connected %.3f  -> %s\n", names[s],
                  counts[s], j["mean_nodes"].get<double>(), j["mean_directed_edges"].get<double>(),
                  j["mean_hops"].get<double>(), j["connected_fraction"].get<double>(), j["path"].get<std::string>().c_str());
    }
  }
  return 0;
}

tp::cli::Registration reg{"gen-graphs", "synthetic planning graphs (walls, doors, noisy E) in train/val/test splits",
                          run_gen_graphs, tp::cli::Ranks::Many};

}  // namespace
