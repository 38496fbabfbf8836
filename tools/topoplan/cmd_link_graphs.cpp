// topoplan link-graphs: the planner's graph sets from a gen-data set with learned links (issue
// 11, item 3): every world's graph with E from f_link on its stored node views and V from the
// encoder (src/train/learned_graphs.h), E* and D from the world, as DIR/{train,val,test}.tpg for
// train-planner and eval-planner.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "data/directories.h"
#include "sim/exploration_dataset.h"
#include "topoplan/core/file_io.h"
#include "topoplan/core/tpw.h"
#include "train/learned_graphs.h"

namespace {

int run_link_graphs(const std::vector<std::string>& argv) {
  const char* cmd = "link-graphs";
  tp::cli::Args args(argv, {"json", "help", "no-features"});
  const std::vector<std::string> known = {"data", "weights", "out", "max-worlds", "threads", "no-features", "json", "help"};
  if (args.has("help")) {
    std::printf(
        "usage: topoplan link-graphs --data DIR --weights LINK.tpw --out GDIR [--max-worlds W] [--threads 2]\n"
        "         [--no-features] [--json]\n"
        "Reads DIR/{train,val,test}.tpx (topoplan gen-data) and writes GDIR/{train,val,test}.tpg: per\n"
        "world its nodes (positions, headings), E from the link classifier on the node views (the\n"
        "runtime's tp::link_map_from_observations, E_ii = 0), V = the encoder's features (K per node;\n"
        "--no-features: none), E* (line of sight) as ground truth; and GDIR/link_graphs.json.\n");
    return 0;
  }
  const auto unknown = args.unknown(known);
  if (!unknown.empty()) return tp::cli::usage_error(cmd, "unknown option --" + unknown[0]);
  const std::string dir = args.get("data"), weights = args.get("weights"), out = args.get("out");
  if (dir.empty() || weights.empty() || out.empty())
    return tp::cli::usage_error(cmd, "--data DIR, --weights LINK.tpw and --out GDIR are required");
  const int64_t max_worlds = args.get_int("max-worlds", -1);
  const int threads = int(args.get_int("threads", 2));
  if (!args.ok()) return tp::cli::usage_error(cmd, args.error());
  if (threads < 1 || threads > 256) return tp::cli::usage_error(cmd, "--threads must be in 1..256");

  tp::ErrorDetail d;
  tp::WeightFile file;
  std::unique_ptr<tp::LinkClassifier> model;
  if (tp::WeightFile::open(weights.c_str(), &file, &d) != TP_OK || tp::LinkClassifier::load(file, &model, &d) != TP_OK)
    return tp::cli::failure(cmd, weights + ": " + d.text);
  if (tp::data::make_directories(out, &d) != TP_OK) return tp::cli::failure(cmd, d.text);
  nlohmann::json report = {{"command", "topoplan link-graphs"}, {"args", argv}, {"data", dir}, {"weights", weights},
                           {"features", !args.has("no-features")}, {"K", model->config().K}};
  for (int s = 0; s < tp::sim::kSplitCount; ++s) {
    const char* name = tp::sim::kSplitNames[s];
    std::unique_ptr<tp::cli::Progress> bar;
    auto progress = [&](int64_t done, int64_t total) {
      if (!bar) bar.reset(new tp::cli::Progress((std::string("link-graphs ") + name).c_str(), total, "graphs", 0));
      bar->update(done);
    };
    tp::train::LearnedGraphReport r;
    const std::string path = out + "/" + name + ".tpg";
    if (tp::train::write_learned_graph_set(*model, tp::sim::split_path(dir, s), path, !args.has("no-features"), threads,
                                           max_worlds, progress, &r, &d) != TP_OK)
      return tp::cli::failure(cmd, d.text);
    if (bar) bar->finish("", r.graphs);
    report[name] = r.to_json();
    if (!args.has("json"))
      std::printf("%-5s %6lld graphs  nodes %.1f  E* edges %.1f  E > 0.5 %.1f  %.1f s -> %s\n", name,
                  (long long)r.graphs, r.mean_nodes, r.mean_true_edges, r.mean_edges_above_half, r.seconds, path.c_str());
  }
  const std::string text = report.dump(1) + "\n";
  if (tp::write_file_atomically(out + "/link_graphs.json", text.data(), text.size(), &d) != TP_OK)
    return tp::cli::failure(cmd, d.text);
  if (args.has("json")) std::printf("%s\n", report.dump().c_str());
  return 0;
}

tp::cli::Registration reg{"link-graphs", "planner graph sets from gen-data with E from f_link and V from the encoder",
                          run_link_graphs};

}  // namespace
