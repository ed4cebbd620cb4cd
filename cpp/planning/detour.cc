#include "planning/detour.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <optional>
#include <sstream>

#include "common/error.h"
#include "learning/environment.h"
#include "robot/kinematics.h"
#include "planning/lattice.h"

namespace hrc::planning {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw ModelError(what);
}

bool positive(double v) { return std::isfinite(v) && v > 0.0; }

double bearing(const robot::ScaraParams& arm, const Eigen::Vector2d& xy) {
  const Eigen::Vector2d d = xy - arm.base_position.head<2>();
  return std::atan2(d.y(), d.x());
}

// Distance between two tool poses: x, y plus the arc the tool link sweeps with α [m].
double pose_distance(const robot::ScaraParams& arm, const Eigen::Vector3d& a,
                     const Eigen::Vector3d& b) {
  return (a - b).head<2>().norm() + arm.link_length(2) * std::abs(robot::wrap_angle(a.z() - b.z()));
}

// The joints at tool pose @p y on the elbow branch, θ1 + θ2 + θ3 = α exactly (not modulo
// 2π); nullopt where the arm cannot reach.
std::optional<Eigen::Vector3d> joints_at(const robot::ScaraParams& arm, const Eigen::Vector3d& y,
                                         int elbow_sign) {
  try {
    Eigen::Vector3d q = robot::inverse_kinematics(arm, y, elbow_sign);
    q(2) = y.z() - q(0) - q(1);
    return q;
  } catch (const InputError&) {
    return std::nullopt;
  }
}

}  // namespace

void DetourParams::validate() const {
  require(positive(spacing_m) && spacing_m <= 0.2, "DetourParams.spacing_m must be in (0, 0.2] m");
  require(positive(spacing_rad) && spacing_rad <= 0.5,
          "DetourParams.spacing_rad must be in (0, 0.5] rad");
  require(theta_cells >= 1 && theta_cells % 2 == 1,
          "DetourParams.theta_cells must be odd and >= 1 (the centre cell is the outward tool)");
  require(std::isfinite(margin_m) && margin_m >= 0.0, "DetourParams.margin_m must be >= 0 m");
  require(std::isfinite(clearance_m) && clearance_m >= 0.0,
          "DetourParams.clearance_m must be >= 0 m");
  require(max_states >= 1, "DetourParams.max_states must be >= 1");
  require(positive(goal_reward), "DetourParams.goal_reward must be > 0");
  q.validate();
  runner.validate();
}

std::string DetourParams::to_string() const {
  std::ostringstream os;
  os << "DetourParams(spacing_m=" << spacing_m << ", spacing_rad=" << spacing_rad
     << ", theta_cells=" << theta_cells << ", margin_m=" << margin_m
     << ", clearance_m=" << clearance_m << ", max_states=" << max_states
     << ", goal_reward=" << goal_reward << ", q=" << q.to_string()
     << ", runner=" << runner.to_string() << ", seed=" << seed << ")";
  return os.str();
}

robot::Detour plan_detour(const robot::ScaraWorld& world, const robot::BlockedMotion& blocked,
                          const DetourParams& p) {
  p.validate();
  const auto t0 = std::chrono::steady_clock::now();
  const robot::ScaraParams& arm = world.params();
  robot::Detour d;
  const auto done = [&](const std::string& why) {
    d.summary = why;
    d.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return d;
  };
  // The lattice: the target at cell `origin`, x and y covering pose and target + margin.
  const Eigen::Vector3d& target = blocked.target;
  std::array<int, 3> shape{}, origin{};
  for (int k = 0; k < 2; ++k) {
    const double lo = std::min(blocked.pose(k), target(k)) - p.margin_m;
    const double hi = std::max(blocked.pose(k), target(k)) + p.margin_m;
    origin[k] = static_cast<int>(std::ceil((target(k) - lo) / p.spacing_m - 1e-9));
    shape[k] = origin[k] + static_cast<int>(std::ceil((hi - target(k)) / p.spacing_m - 1e-9)) + 1;
  }
  shape[2] = p.theta_cells;
  origin[2] = p.theta_cells / 2;
  d.states = shape[0] * shape[1] * shape[2];
  if (d.states > p.max_states) {
    return done("no path: the lattice would have " + std::to_string(d.states) +
                " states, more than max_states " + std::to_string(p.max_states));
  }
  // θ: the tool's angle to the outward direction at the target, kept across the lattice
  // (the cell's motions point the tool away from the base), plus the cell's offset.
  const double theta_offset = robot::wrap_angle(target.z() - bearing(arm, target.head<2>()));
  const auto pose_of = [&](const std::array<int, 3>& c) {
    Eigen::Vector3d y;
    y.head<2>() = target.head<2>() +
                  p.spacing_m * Eigen::Vector2d(c[0] - origin[0], c[1] - origin[1]);
    y.z() = target.z() +
            robot::wrap_angle(bearing(arm, y.head<2>()) + theta_offset - target.z()) +
            p.spacing_rad * (c[2] - origin[2]);
    return y;
  };
  const auto collides = [&](const Eigen::Vector3d& q) {
    return !world.walls_touched(q, p.clearance_m, blocked.load).empty();
  };
  const ReplanTable table = build_lattice_table(
      shape, pose_of, arm,
      [&](const Eigen::Vector3d& q, const Eigen::Vector3d& y) {
        const bool hit = collides(q);
        return std::make_pair(hit, !hit && (y - target).norm() < 1e-9);
      },
      blocked.elbow_sign);
  const int goal = (origin[0] * shape[1] + origin[1]) * shape[2] + origin[2];
  if (!table.goal[goal]) {
    return done("no path: the target pose itself " +
                std::string(table.unreachable[goal] ? "is out of the arm's reach"
                                                    : "touches an obstacle"));
  }
  std::optional<learning::LatticeEnvironment> env;
  try {
    env.emplace(shape, table.blocked, table.goal, p.goal_reward, table.blocked_moves);
  } catch (const InputError&) {
    return done("no path: the target is walled off (no free lattice state leads to it)");
  }
  // The start: the nearest state the arm reaches from where it stopped along a straight
  // line (tested every 5 mm) and from which the target can be reached. The arm stopped
  // pressed against what blocked it: the line may stay in that contact (no deeper than
  // kPressed) for its first kLeave metres, and once free must stay free.
  constexpr double kStep = 0.005, kPressed = 0.006, kLeave = 0.02;
  const std::vector<int> to_goal = env->distances_to_goal();
  std::vector<int> order(to_goal.size());
  std::iota(order.begin(), order.end(), 0);
  const auto far = [&](int s) { return pose_distance(arm, table.pose[s], blocked.pose); };
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return far(a) < far(b); });
  const auto line_clear = [&](int s) {
    const int n = std::max(1, static_cast<int>(std::ceil(far(s) / kStep)));
    bool left = false;
    for (int i = 1; i <= n; ++i) {
      const Eigen::Vector3d y = blocked.pose + (table.pose[s] - blocked.pose) * (double(i) / n);
      const auto q = joints_at(arm, y, blocked.elbow_sign);
      if (!q) return false;
      const bool free = world.walls_touched(*q, 0.0, blocked.load).empty();
      if (free) {
        left = true;
      } else if (left || i * kStep > kLeave ||
                 !world.walls_touched(*q, -kPressed, blocked.load).empty()) {
        return false;
      }
    }
    return true;
  };
  int start = -1;
  for (const int s : order) {
    if (to_goal[s] >= 0 && !table.blocked[s] && line_clear(s)) {
      start = s;
      break;
    }
  }
  if (start < 0) {
    return done("no path: no free lattice state the arm can move to from where it stopped "
                "leads to the target");
  }
  // paper 001 §IV.A eq. (1): ε-greedy Q-learning episodes over the lattice, seeded.
  const uint64_t seed = p.seed + 0x9e3779b97f4a7c15ULL * static_cast<uint64_t>(blocked.attempt);
  learning::QLearning learner(env->num_states(), env->num_actions(), p.q, seed);
  const learning::LearningRun run = learning::run_q_learning(*env, learner, p.runner, seed ^ 1);
  d.episodes = run.episodes;
  const std::vector<int> path =
      learning::greedy_path(*env, learner.q_table(), start, env->num_states());
  if (!table.goal[path.back()]) {
    std::ostringstream os;
    os << "no path within the budget: " << run.episodes << " episodes on " << d.states
       << " lattice states" << (run.converged ? " (converged)" : " (not converged)")
       << " leave the greedy path from the arm short of the target";
    return done(os.str());
  }
  // The learned path, shortened: from each waypoint straight on to the farthest later
  // state of the path whose straight line (as the controller's linear reference moves)
  // stays clear, well conditioned and on the elbow branch, tested every 1 cm.
  const auto segment_clear = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    const int n = std::max(1, static_cast<int>(std::ceil(pose_distance(arm, a, b) / 0.01)));
    Eigen::Vector3d q_last = Eigen::Vector3d::Constant(std::nan(""));
    for (int i = 0; i <= n; ++i) {
      const Eigen::Vector3d y = a + (b - a) * (double(i) / n);
      if (!well_conditioned(arm, y)) return false;
      const auto q = joints_at(arm, y, blocked.elbow_sign);
      if (!q) return false;
      if (q_last.allFinite() && (*q - q_last).head<2>().cwiseAbs().maxCoeff() > 0.1) return false;
      if (collides(*q)) return false;
      q_last = *q;
    }
    return true;
  };
  d.waypoints.push_back(table.pose[path.front()]);
  for (size_t i = 0; i + 1 < path.size();) {
    size_t j = i + 1;
    while (j + 1 < path.size() && segment_clear(table.pose[path[i]], table.pose[path[j + 1]])) ++j;
    d.waypoints.push_back(table.pose[path[j]]);
    i = j;
  }
  std::ostringstream os;
  os << "detour of " << path.size() - 1 << " lattice steps (" << d.waypoints.size()
     << " waypoints) after " << run.episodes << " episodes on " << d.states << " states";
  return done(os.str());
}

robot::DetourPlanner detour_planner(const DetourParams& params) {
  params.validate();
  return [params](const robot::ScaraWorld& world, const robot::BlockedMotion& blocked) {
    return plan_detour(world, blocked, params);
  };
}

}  // namespace hrc::planning
