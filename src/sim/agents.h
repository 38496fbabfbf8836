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
// on `field` (by more than 0.1 mm; ties: the first); FORWARD when it is the current heading, else
// the turn toward it (also when no heading improves: the current one is kept). With
// `forward_share` < 1, FORWARD also when the current heading's step descends by at least that
// share of the best step's descent: a cone around the best heading, so that headings whose
// descents differ by less than the field's metric error (16-connected steps, ~3 %) do not flip
// the action.
Action descend_field(const DistanceField& field, const Pose2& pose, ForwardProbe probe,
                     float forward_share = 1.0f);

// The goal tasks' oracle: STOP within 0.15 m (geodesic) of the goal (for an image goal, once
// facing the goal view's heading within half a turn step: turns toward it first, so that its
// STOP comes where the view matches the goal view's), else descend the episode's
// geodesic field with the real collision rule (a blocked step ends where apply_action stops it),
// forward within the cone of kOracleForwardShare. Its actions are the labels imitation learns;
// with the exact descent (share 1) they flipped toward whichever of two headings 10 degrees apart
// won by a few millimetres of field error (docs/ppo.md, "The oracle's cone").
inline constexpr float kOracleForwardShare = 0.95f;
Action oracle_action(const Env& env);

// Forward 60 %, turn left 20 %, turn right 20 % (one draw).
Action random_action(Rng& rng);

// Script letters: F forward, L turn left, R turn right, S stop. False for any other letter.
bool action_from_letter(char letter, Action* action);

}  // namespace tp::sim
