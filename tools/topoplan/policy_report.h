// What train-policy and eval-policy report about a goal-task evaluation of a policy
// (train/policy_eval.h): the means, how the failures ended, and 95 % bootstrap intervals.
#pragma once

#include <cstdint>

#include <nlohmann/json.hpp>

#include "train/bootstrap.h"
#include "train/policy_eval.h"

namespace tp::cli {

// The env seed of the first test episode of a train-policy / train-explore run with `--seed
// training_seed` (its training envs use seeds training_seed .. training_seed + envs - 1, so no
// training env reaches these): eval-policy's and quantize's default is that of --seed 1.
constexpr uint64_t kTestSeedBase = 1000000000ull;
constexpr uint64_t policy_test_seed(uint64_t training_seed) { return kTestSeedBase + training_seed * 100000; }

// Success and SPL over the episodes, each with its 95 % percentile bootstrap interval
// (train/bootstrap.h); `seed` picks the resamples.
struct PolicyIntervals {
  train::Interval success, spl;
};
PolicyIntervals policy_intervals(const train::PolicyEvaluation& e, int resamples, uint64_t seed);

// The means, collisions per episode, and how the failures ended: at the step limit
// (`max_steps`), or by a STOP outside the radius.
nlohmann::json policy_evaluation_json(const train::PolicyEvaluation& e, int max_steps);

}  // namespace tp::cli
