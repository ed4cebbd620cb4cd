#pragma once
/// @file Re-planning in the cell: a robot task's motion blocked by an obstacle gets a
/// detour from the re-planner of paper 001 §IV (Q-learning on a lattice of hand poses,
/// collisions from Bullet), planned in the arm's own ScaraWorld.
///
/// The lattice is centred on the motion's target (its goal cell is the target pose
/// itself) and spans the box around the blocked pose and the target, grown by a margin,
/// in x and y; its third axis is the hand angle θ about the tool pointing away from the
/// base, as the cell's motions hold it. A state is blocked where the arm's links, or the
/// held object, grown by a clearance touch one of the world's walls
/// (robot::ScaraWorld::walls_touched), or where eq. (2) cannot follow it
/// (planning::build_lattice_table). Q-learning then runs in C++ with the paper's α, γ, ε
/// and r (learning::run_q_learning) until it converges or the episode budget ends, and the
/// greedy path from the free state nearest the arm becomes the detour, shortened where a
/// straight line between two of its states is clear too (same tests every 1 cm), the
/// target last.

#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "learning/q_episodes.h"
#include "learning/q_learning.h"
#include "robot/scara_world.h"
#include "robot/task_executor.h"

namespace hrc::planning {

/// The lattice and the learning budget of a detour.
struct DetourParams {
  double spacing_m = 0.04;           ///< lattice spacing in x and y [m]
  double spacing_rad = 0.2617993877991494;  ///< lattice spacing in θ (15°) [rad]
  int theta_cells = 5;               ///< cells in θ (odd: the centre is the outward tool)
  double margin_m = 0.20;            ///< the lattice extends this far beyond pose and target [m]
  double clearance_m = 0.02;         ///< links and load grown by this for the collision test [m]
  int max_states = 12000;            ///< a larger lattice is refused (time bound) [-]
  double goal_reward = 10.0;         ///< r at the goal (paper 001 §IV.B)
  learning::QLearningParams q;       ///< α 0.1, γ 0.6, ε 0.1 decaying (paper 001 §IV.B)
  learning::EpisodeRunnerParams runner{20000};  ///< the episode budget and convergence
  uint64_t seed = 1;                 ///< seeds every draw (with the re-plan's attempt)

  /// Throws ModelError naming the first invalid field.
  void validate() const;
  std::string to_string() const;
};

/// A detour for `blocked` in `world` (the world is left as it was). Throws ModelError for
/// invalid parameters; every other outcome is a Detour, empty with a summary saying why
/// when there is no path.
robot::Detour plan_detour(const robot::ScaraWorld& world, const robot::BlockedMotion& blocked,
                          const DetourParams& params = {});

/// plan_detour as the executor's planner (parameters checked now).
robot::DetourPlanner detour_planner(const DetourParams& params = {});

}  // namespace hrc::planning
