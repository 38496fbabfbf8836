#include "sim/agents.h"

#include <cmath>

namespace tp::sim {

namespace {
constexpr float kPi = 3.14159265358979f;
}  // namespace

Action descend_field(const DistanceField& field, const Pose2& p, ForwardProbe probe, float forward_share) {
  const float here = field.at(p.x, p.y);
  float best = here, best_yaw = p.yaw, ahead = here;
  for (int k = 0; k < 36; ++k) {
    const float yaw = p.yaw + float(k) * 10.0f * kPi / 180.0f;
    float x, y;
    if (!probe(p, yaw, &x, &y)) continue;
    const float d = field.at(x, y);
    if (k == 0) ahead = d;
    if (d < best - 1e-4f) {
      best = d;
      best_yaw = yaw;
    }
  }
  if (forward_share < 1.0f && here - ahead > 1e-4f && here - ahead >= forward_share * (here - best))
    return Action::Forward;
  const float diff = std::remainder(best_yaw - p.yaw, 2.0f * kPi);
  if (std::abs(diff) < 5.5f * kPi / 180.0f) return Action::Forward;
  return diff > 0 ? Action::TurnLeft : Action::TurnRight;
}

Action oracle_action(const Env& env) {
  if (env.geodesic_to_goal() <= 0.15f) {
    if (env.config().task != Task::kImageGoal) return Action::Stop;
    // an image goal: face the goal view's heading first, so that the STOP is where the view
    // matches the goal's (within half a turn step)
    float d = env.goal().yaw - env.pose().yaw;
    while (d > kPi) d -= 2.0f * kPi;
    while (d <= -kPi) d += 2.0f * kPi;
    const float half_turn = 0.5f * env.config().robot.turn_deg * kPi / 180.0f;
    if (std::fabs(d) <= half_turn) return Action::Stop;
    return d > 0 ? Action::TurnLeft : Action::TurnRight;
  }
  auto step = [&](const Pose2& from, float yaw, float* x, float* y) {
    Pose2 q = from;
    q.yaw = yaw;
    apply_action(env.world().grid, env.blocked(), env.config().robot, ActuationNoise{}, nullptr, Action::Forward, &q);
    *x = q.x;
    *y = q.y;
    return true;
  };
  return descend_field(env.geodesic(), env.pose(), step, kOracleForwardShare);
}

Action random_action(Rng& rng) {
  const uint32_t r = rng.below(10);
  return r < 6 ? Action::Forward : r < 8 ? Action::TurnLeft : Action::TurnRight;
}

bool action_from_letter(char letter, Action* action) {
  switch (letter) {
    case 'F': *action = Action::Forward; return true;
    case 'L': *action = Action::TurnLeft; return true;
    case 'R': *action = Action::TurnRight; return true;
    case 'S': *action = Action::Stop; return true;
    default: return false;
  }
}

}  // namespace tp::sim
