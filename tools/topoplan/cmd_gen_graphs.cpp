// topoplan gen-graphs: synthetic planning graphs (src/train/synthetic_graphs.h documents the
// world, E*, D and the noise model of E) in seeded train / val / test splits.
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "data/directories.h"
#include "data/graph.h"
#include "topoplan/core/file_io.h"
#include "topoplan/core/rng.h"
#include "train/synthetic_graphs.h"

namespace {

using tp::train::SynthConfig;

// the seed of graph `index` of split `split` (0 train, 1 val, 2 test): disjoint streams
uint64_t graph_seed(uint64_t seed, int split, int index) {
  return tp::Rng(seed).split((uint64_t(split + 1) << 32) | uint32_t(index)).next_u64();
}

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
        "and DIR/manifest.json (the generator's parameters and seeds).\n");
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

  {
    tp::ErrorDetail d;
    if (tp::data::make_directories(out + "/json", &d) != TP_OK) return tp::cli::failure(cmd, d.text);
  }

  const char* names[3] = {"train", "val", "test"};
  nlohmann::json summary = nlohmann::json::object();
  int64_t total = counts[0] + counts[1] + counts[2], done = 0;
  tp::cli::Progress progress("gen-graphs", total, "graphs");
  for (int s = 0; s < 3; ++s) {
    tp::data::GraphFileWriter writer;
    tp::ErrorDetail d;
    const std::string path = out + "/" + names[s] + ".tpg";
    if (writer.open(path, &d) != TP_OK) return tp::cli::failure(cmd, d.text);
    double nodes = 0, edges = 0, hops = 0, pairs = 0, connected = 0;
    for (int i = 0; i < counts[s]; ++i) {
      const uint64_t gs = graph_seed(seed, s, i);
      tp::data::Graph g = tp::train::generate_graph(sc, gs);
      g.name = std::string(names[s]) + "_" + std::to_string(i);
      g.metadata["split"] = names[s];
      g.metadata["index"] = i;
      const tp::train::GraphTruth t = tp::train::compute_truth(g);
      bool conn = true;
      for (int v = 0; v < g.n; ++v) conn &= t.hops[std::size_t(v)] >= 0;
      connected += conn;
      nodes += g.n;
      for (float a : g.ground_truth_adjacency) edges += a;
      for (int h : t.hops)
        if (h >= 1) {
          hops += h;
          pairs += 1;
        }
      if (writer.append(g, &d) != TP_OK) return tp::cli::failure(cmd, d.text);
      if (i < examples && tp::data::write_graph_json(out + "/json/" + g.name + ".json", g, &d) != TP_OK)
        return tp::cli::failure(cmd, d.text);
      progress.update(++done);
    }
    if (writer.close(&d) != TP_OK) return tp::cli::failure(cmd, d.text);
    const double c = std::max(1, counts[s]);
    summary[names[s]] = {{"graphs", counts[s]},
                         {"path", path},
                         {"mean_nodes", nodes / c},
                         {"mean_directed_edges", edges / c},
                         {"mean_hops", pairs > 0 ? hops / pairs : 0.0},
                         {"connected_fraction", connected / c}};
  }
  progress.finish();
  nlohmann::json manifest = {
      {"generator", "topoplan gen-graphs (src/train/synthetic_graphs.h)"},
      {"seed", seed},
      {"graph_seed", "Rng(seed).split(((split + 1) << 32) | index).next_u64(), split 0 train 1 val 2 test"},
      {"config",
       {{"n_min", sc.n_min},
        {"n_max", sc.n_max},
        {"side_m", sc.side},
        {"max_range_m", sc.max_range},
        {"long_walls", sc.long_walls},
        {"stubs", sc.stubs},
        {"noise", sc.noise}}},
      {"splits", summary}};
  {
    const std::string text = manifest.dump(1) + "\n";
    tp::ErrorDetail d;
    if (tp::write_file_atomically(out + "/manifest.json", text.data(), text.size(), &d) != TP_OK)
      return tp::cli::failure(cmd, d.text);
  }
  if (args.has("json")) {
    std::printf("%s\n", manifest.dump().c_str());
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
                          run_gen_graphs};

}  // namespace
