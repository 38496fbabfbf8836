// topoplan gen-data: exploration data sets from the simulator (src/sim/exploration_data.h says
// what one world holds, src/sim/exploration_dataset.h how a set is made, resumed, sharded and
// merged; the file format is docs/exploration-data.md), with the statistics of every split.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "dist/communicator.h"
#include "nav_cli.h"
#include "sim/exploration_dataset.h"
#include "sim/exploration_dataset_ranks.h"
#include "topoplan/core/file_io.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/models/policy.h"
#include "train/exploration_stats.h"

namespace {

using namespace tp;

bool parse_shard(const std::string& s, sim::ShardSpec* out) {
  const auto slash = s.find('/');
  if (slash == std::string::npos) return false;
  char* end = nullptr;
  const long i = std::strtol(s.c_str(), &end, 10);
  if (end != s.c_str() + slash) return false;
  const long n = std::strtol(s.c_str() + slash + 1, &end, 10);
  if (*end != '\0' || n < 1 || n > 100000 || i < 0 || i >= n) return false;
  *out = sim::ShardSpec{int(i), int(n)};
  return true;
}

// The statistics of every split of `dir`, written to dir/stats.json (no times: a pure function of
// the data, so shards merged and the unsharded run agree on it too).
int report_splits(const char* cmd, const std::string& dir, nlohmann::json* out) {
  nlohmann::json stats = nlohmann::json::object();
  for (int s = 0; s < sim::kSplitCount; ++s) {
    train::ExplorationStats st;
    ErrorDetail d;
    if (train::exploration_file_stats(sim::split_path(dir, s), &st, &d) != TP_OK) return cli::failure(cmd, d.text);
    stats[sim::kSplitNames[s]] = st.to_json();
  }
  const std::string text = stats.dump(1) + "\n";
  ErrorDetail d;
  if (write_file_atomically(dir + "/stats.json", text.data(), text.size(), &d) != TP_OK) return cli::failure(cmd, d.text);
  *out = stats;
  return 0;
}

void print_splits(const nlohmann::json& stats) {
  for (int s = 0; s < sim::kSplitCount; ++s) {
    const auto& j = stats[sim::kSplitNames[s]];
    std::printf("%-5s %6lld worlds  nodes %.1f  E* edges %.1f (degree %.2f)  connected %.3f  hops %.2f  pairs %lld "
                "(positive %.3f)  %.2f MB/world\n",
                sim::kSplitNames[s], (long long)j["worlds"].get<int64_t>(), j["mean_nodes"].get<double>(),
                j["mean_edges"].get<double>(), j["mean_degree"].get<double>(), j["connected_fraction"].get<double>(),
                j["mean_hops"].get<double>(), (long long)j["pairs"].get<int64_t>(), j["positive_fraction"].get<double>(),
                j["bytes_per_world"].get<double>() / 1e6);
    std::printf("      hops:");
    const auto& h = j["hops_histogram"];
    for (std::size_t k = 1; k < h.size(); ++k) std::printf(" %zu:%lld", k, (long long)h[k].get<int64_t>());
    std::printf("  unreachable:%lld\n      pairs:", (long long)j["unreachable_pairs"].get<int64_t>());
    for (const auto& kv : j["pairs_by_kind"].items())
      std::printf(" %s %lld", kv.key().c_str(), (long long)kv.value().get<int64_t>());
    std::printf("\n");
  }
}

int run_gen_data(const std::vector<std::string>& argv) {
  const char* cmd = "gen-data";
  cli::Args args(argv, {"json", "help", "merge"});
  const std::vector<std::string> known = {"out",   "train",  "val",     "test",         "seed",    "floorplan",
                                          "split", "rollouts", "m-per-px", "steps",      "nodes",   "node-spacing",
                                          "range", "image",  "threads", "shard",        "merge",   "stop-after", "explorer", "explorer-weights",
                                          "json",  "help"};
  if (args.has("help")) {
    std::printf(
        "usage: topoplan gen-data --out DIR [--train 800] [--val 100] [--test 100] [--seed 1]\n"
        "         [--floorplan FILE[,FILE...] [--split test] [--rollouts 1] [--m-per-px 0.05]]\n"
        "         [--steps 1200] [--nodes 32] [--node-spacing 1] [--range 4] [--image 64]\n"
        "         [--explorer frontier|learned [--explorer-weights F.tpw]] [--threads 2] [--shard i/n] [--json]\n"
        "       topoplan gen-data --merge --out DIR SHARD_DIR...\n"
        "Per world (a generated apartment, or a floor plan explored --rollouts times): a frontier\n"
        "exploration, N = --nodes nodes (eq. 7), each node's pose and RGB-D view, a target view per\n"
        "node, E* (2D line of sight within --range m) and balanced f_link pairs. Writes DIR/manifest.json,\n"
        "DIR/{train,val,test}.tpx and DIR/stats.json (docs/exploration-data.md). Deterministic: the\n"
        "bytes depend on the options only. Stopped, the same command continues where it was; --shard\n"
        "i/n makes the worlds w with w %% n == i, and --merge joins the shards into the unsharded files.\n"
        "--explorer learned walks with the explorative policy of train-explore (actions sampled from its\n"
        "softmax with the world's random stream, so a seed still gives one data set) instead of the\n"
        "frontier explorer: --explorer-weights, default the shipped weights/explore_embedded.tpw; the\n"
        "manifest records the file's CRC-32, so a continued run with other weights is refused.\n"
        "--stop-after K stops after K new worlds, as a killed run would (tests).\n"
        "Under mpirun -np P (docs/scale-out.md): rank r makes shard r/P in DIR/shards/<r>-of-<P>, rank 0\n"
        "merges them into DIR (the bytes of the single-process run); --shard is then refused.\n");
    return 0;
  }
  const auto unknown = args.unknown(known);
  if (!unknown.empty()) return cli::usage_error(cmd, "unknown option --" + unknown[0]);
  const std::string out = args.get("out");
  if (out.empty()) return cli::usage_error(cmd, "--out DIR is required");
  nlohmann::json stats;
  if (args.has("merge")) {
    if (args.positionals().empty()) return cli::usage_error(cmd, "--merge needs the shard directories");
    ErrorDetail d;
    if (sim::merge_datasets(args.positionals(), out, &d) != TP_OK) return cli::failure(cmd, d.text);
    if (const int rc = report_splits(cmd, out, &stats)) return rc;
    if (args.has("json")) std::printf("%s\n", nlohmann::json({{"dir", out}, {"splits", stats}}).dump().c_str());
    else print_splits(stats);
    return 0;
  }
  if (!args.positionals().empty()) return cli::usage_error(cmd, "unexpected argument " + args.positionals()[0]);

  sim::DatasetSpec spec;
  spec.seed = uint64_t(args.get_int("seed", 1));
  spec.floorplans = cli::split_list(args.get("floorplan"));
  if (spec.floorplans.empty()) {
    spec.counts[0] = int(args.get_int("train", 800));
    spec.counts[1] = int(args.get_int("val", 100));
    spec.counts[2] = int(args.get_int("test", 100));
  } else if (args.has("train") || args.has("val") || args.has("test")) {
    return cli::usage_error(cmd, "--floorplan puts every world in --split; --train/--val/--test are for apartments");
  }
  if (!sim::parse_split(args.get("split", "test"), &spec.floorplan_split))
    return cli::usage_error(cmd, "--split train|val|test");
  spec.rollouts = int(args.get_int("rollouts", 1));
  spec.m_per_px = float(args.get_double("m-per-px", 0.05));
  sim::ExplorationDataOptions& o = spec.data;
  o.map.steps = int(args.get_int("steps", o.map.steps));
  o.map.capacity = int(args.get_int("nodes", o.map.capacity));
  o.map.node_spacing = float(args.get_double("node-spacing", o.map.node_spacing));
  o.los_range = float(args.get_double("range", o.los_range));
  o.image = int(args.get_int("image", LinkConfig::embedded().image));
  sim::GenerateOptions go;
  go.threads = int(args.get_int("threads", 2));
  go.stop_after_worlds = args.get_int("stop-after", -1);
  spec.explorer = args.get("explorer", "frontier");
  if (spec.explorer != "frontier" && spec.explorer != "learned") return cli::usage_error(cmd, "--explorer frontier|learned");
  if (args.has("explorer-weights") && spec.explorer != "learned")
    return cli::usage_error(cmd, "--explorer-weights goes with --explorer learned");
  WeightFile explorer_file;
  std::unique_ptr<Policy> explorer_policy;
  if (spec.explorer == "learned") {
    std::vector<std::string> tried;
    const std::string path = args.has("explorer-weights") ? args.get("explorer-weights")
                                                          : cli::find_shipped_weights(cli::kShippedExplorerWeights, &tried);
    if (path.empty()) return cli::usage_error(cmd, "--explorer learned: no weights/explore_embedded.tpw found; give --explorer-weights");
    ErrorDetail d;
    if (WeightFile::open(path.c_str(), &explorer_file, &d) != TP_OK || Policy::load(explorer_file, &explorer_policy, &d) != TP_OK)
      return cli::failure(cmd, path + ": " + d.text);
    spec.explorer_weights_crc32 = explorer_file.crc32();  // the header's, verified on open
    go.explorer_policy = explorer_policy.get();
  }
  sim::ShardSpec shard;
  if (args.has("shard") && !parse_shard(args.get("shard"), &shard))
    return cli::usage_error(cmd, "--shard i/n with 0 <= i < n");
  if (!args.ok()) return cli::usage_error(cmd, args.error());
  if (go.threads < 1 || go.threads > 256) return cli::usage_error(cmd, "--threads must be in 1..256");
  std::unique_ptr<dist::Communicator> world;
  {
    ErrorDetail d;
    if (dist::open_world(&world, &d) != TP_OK) return cli::failure(cmd, d.text);
  }
  const int ranks = world->size();
  if (ranks > 1 && args.has("shard"))
    return cli::usage_error(cmd, "--shard i/n and mpirun -np " + std::to_string(ranks) +
                                     " exclude each other: under mpirun rank r makes shard r/" + std::to_string(ranks));
  if (ranks > 1) shard = sim::ShardSpec{0, 1};  // (what the merged directory holds)
  const bool rank0 = world->rank() == 0;
  {
    ErrorDetail d;
    if (sim::validate(spec, &d) != TP_OK) return cli::usage_error(cmd, d.text);
  }

  std::unique_ptr<cli::Progress> bar;  // made at the first report: the rate counts this run's worlds only
  go.on_progress = [&](int64_t done, int64_t total) {
    if (!rank0) return;  // progress from rank 0 only (its shard's)
    if (!bar) bar.reset(new cli::Progress("gen-data", total, "worlds", done));
    bar->update(done);
  };
  sim::GenerateReport r;
  std::vector<sim::GenerateReport> per_rank;
  ErrorDetail d;
  const Status s = ranks > 1 ? sim::generate_dataset_on_ranks(spec, out, go, *world, &r, &per_rank, &d)
                             : sim::generate_dataset(spec, shard, out, go, &r, &d);
  if (bar) bar->finish("", ranks > 1 ? per_rank[0].reused + per_rank[0].generated : r.reused + r.generated);
  if (s != TP_OK) return cli::failure(cmd, d.text);
  if (!rank0) return 0;
  nlohmann::json report = {{"dir", out},
                           {"complete", r.complete},
                           {"shard", {{"index", shard.index}, {"count", shard.count}}},
                           {"worlds", r.worlds},
                           {"generated", r.generated},
                           {"reused", r.reused},
                           {"threads", go.threads},
                           {"seconds", r.seconds},
                           {"worlds_per_s", r.seconds > 0 ? double(r.generated) / r.seconds : 0.0},
                           {"ranks", ranks}};
  if (ranks > 1) {
    nlohmann::json pr = nlohmann::json::array();
    for (std::size_t k = 0; k < per_rank.size(); ++k)
      pr.push_back({{"rank", k},
                    {"dir", sim::rank_shard_dir(out, int(k), ranks)},
                    {"worlds", per_rank[k].worlds},
                    {"generated", per_rank[k].generated},
                    {"reused", per_rank[k].reused},
                    {"seconds", per_rank[k].seconds},
                    {"worlds_per_s", per_rank[k].seconds > 0 ? double(per_rank[k].generated) / per_rank[k].seconds : 0.0}});
    report["per_rank"] = pr;
  }
  if (r.complete) {
    if (const int rc = report_splits(cmd, out, &stats)) return rc;
    report["bytes"] = r.bytes;
    report["bytes_per_world"] = r.worlds > 0 ? double(r.bytes) / double(r.worlds) : 0.0;
    report["splits"] = stats;
  }
  if (args.has("json")) {
    std::printf("%s\n", report.dump().c_str());
    return 0;
  }
  std::printf("%s: %lld worlds (%lld made now in %.1f s, %.2f worlds/s on %d threads, %lld from an earlier run)\n",
              r.complete ? "complete" : "stopped (run the same command to continue)", (long long)r.worlds,
              (long long)r.generated, r.seconds, report["worlds_per_s"].get<double>(), go.threads, (long long)r.reused);
  if (r.complete) {
    std::printf("%.1f MB in all, %.2f MB per world -> %s/{train,val,test}.tpx\n", double(r.bytes) / 1e6,
                report["bytes_per_world"].get<double>() / 1e6, out.c_str());
    print_splits(stats);
  }
  return 0;
}

cli::Registration reg{"gen-data", "exploration data sets: nodes, RGB-D views, E*, f_link pairs (resumable, sharded)",
                      run_gen_data, tp::cli::Ranks::Many};

}  // namespace
