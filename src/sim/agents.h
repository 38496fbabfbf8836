// Baseline agents of the simulator: a random walk, the geodesic oracle of the point-goal task,
// the action letters of scripts, and the rule both the oracle and the frontier explorer
// (sim/explore.h) steer by: head for the neighbouring position lowest on a distance field.
#pragma once

#include "sim/env.h"
#include "sim/ground_truth.h"
#include "sim/robot.h"
#include "topoplan/core/function_ref.h"
#include "topoplan/core/rng.h"

namespace tp::sim {

// Where a forward step along `yaw` from `from` would end (*x, *y); false when it may not be
// taken at all.
using ForwardProbe = FunctionRef<bool(const Pose2& from, float yaw, float* x, float* y)>;

// Of 36 headings (10 degree steps from the current one), the one whose forward step ends lowest
// on `field` (by more than 0.1 mm; ties: the first); FORWARD when it is within 5.5 degrees of
// the heading, else the turn toward it (also when no heading improves: the current one is kept).
Action descend_field(const DistanceField& field, const Pose2& pose, ForwardProbe probe);

// The point-goal oracle: STOP within 0.15 m (geodesic) of the goal, else descend the episode's
// geodesic field with the real collision rule (a blocked step ends where apply_action stops it).
Action oracle_action(const Env& env);

// Forward 60 %, turn left 20 %, turn right 20 % (one draw).
Action random_action(Rng& rng);

// Script letters: F forward, L turn left, R turn right, S stop. False for any other letter.
bool action_from_letter(char letter, Action* action);

}  // namespace tp::sim
