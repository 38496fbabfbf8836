// What `topoplan demo` and `topoplan eval-nav` share: their common options (worlds, maps,
// episodes, navigator, local controller), the models they load (planner, f_link, local policy,
// found in weights/ when not given), the worlds they prepare and the JSON of an episode.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "data/graph.h"
#include "sim/nav_episode.h"
#include "sim/nav_setup.h"
#include "topoplan/cli.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/models/planner_gnn.h"

namespace tp::cli {

// the planner trained on synthetic noise-model graphs (graph files, maps with --noise-links)
inline constexpr const char* kShippedPlannerWeights = "weights/planner_probs_embedded.tpw";
// the planner trained on simulator maps with f_link's E (what the navigation maps hold by default)
inline constexpr const char* kShippedSimPlannerWeights = "weights/planner_sim_embedded.tpw";
inline constexpr const char* kShippedLinkWeights = "weights/link_embedded.tpw";
inline constexpr const char* kShippedPolicyWeights = "weights/policy_embedded.tpw";
inline constexpr const char* kShippedImageGoalWeights = "weights/policy_imagegoal_embedded.tpw";
inline constexpr const char* kShippedExplorerWeights = "weights/explore_embedded.tpw";  // gen-data --explorer learned

// A shipped file wherever the program runs from: the current directory, the source tree the
// program was built from, next to the program (build/bin/topoplan -> build/bin/../../weights).
// Empty when none exists; `tried` gets every path looked at.
std::string find_shipped_weights(const char* shipped, std::vector<std::string>* tried);

// What differs between the commands.
struct NavCliDefaults {
  int worlds = 1;  // without floor plans (with them: one world per plan)
  int episodes = 10;
  const char* controller = "pursuit";  // or "policy" (the shipped policy unless --policy)
  bool replan_list = false;            // --replan-steps takes a list (a sweep of m)
};

struct NavCli {
  uint64_t seed = 1;
  int worlds = 1;
  std::vector<std::string> floorplans;  // world w is plan w mod count
  sim::NavWorldSetup setup;             // setup.link is set when link weights load
  sim::NavRunOptions run;               // run.navigator.replan_steps = replan_steps[0]
  std::vector<int> replan_steps;        // m, in the order given
  std::string controller;               // "pursuit", "policy" or "policy-sampled"
  // the models (the weight files outlive what reads them)
  std::string planner_weights, link_weights, policy_weights;  // empty: none
  WeightFile planner_file, link_file, policy_file;
  std::unique_ptr<PlannerGnn> planner;
  std::unique_ptr<PlannerState> planner_state;
  std::unique_ptr<LinkClassifier> link;
  sim::LearnedController learned;
  std::string planner_missing;  // where planner weights were looked for, when none were found

  // the agent every run uses (the planner, when loaded; the policy or the pursuit controller)
  sim::NavAgent agent() {
    return learned.policy ? learned.agent(planner.get(), planner_state.get())
                          : sim::NavAgent{planner.get(), planner_state.get()};
  }
  // world w's setup (its floor plan) and seed
  sim::NavWorldSetup world_setup(int w) const;
  uint64_t world_seed(int w) const { return seed + uint64_t(w); }
};

// The option names nav_cli reads (for Args::unknown) and its flags (for Args).
std::vector<std::string> nav_cli_options();
std::vector<std::string> nav_cli_flags();

// The usage lines of the shared options (after each command's own lines).
extern const char* const kNavCliUsage;

// Parses the shared options and loads the models: the planner when `load_planner` (and weights
// exist: --weights, else the shipped one), f_link (--link-weights, else the shipped one, unless
// --noise-links), the policy with --controller policy (--policy, else the shipped one when the
// command's default controller is the policy). Every floor plan is loaded once to check it.
// Returns -1 when everything is ready, else the exit code (2 usage, 1 failure; the message
// printed, naming `command`).
int parse_nav_cli(Args& args, const char* command, const NavCliDefaults& defaults, bool load_planner, NavCli* out);

// One episode's result as JSON (every navigation command prints the same fields).
nlohmann::json nav_episode_json(int world, int episode, const sim::NavEpisodeResult& result);

// World w's summary as JSON (seed, nodes kept and dropped, coverage, true edges, edges with
// E > 0.5, episodes, the floor plan) and, unless `quiet`, as one line on stdout; a line on stderr
// when it holds fewer episodes than asked. `graph` is the map as a graph file (sim::map_to_graph).
nlohmann::json describe_nav_world(const char* command, int w, uint64_t seed, const sim::NavWorldSetup& setup,
                                  const sim::PreparedNavWorld& prepared, const data::Graph& graph, bool quiet);

// The lines that say what drives: planner weights, map edges, local controller.
void print_nav_setup(const NavCli& cli, bool on_truth);

}  // namespace tp::cli
