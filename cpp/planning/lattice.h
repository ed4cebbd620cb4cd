#pragma once
/// @file A lattice of hand poses (x, y, θ) around the SCARA arm, classified once for
/// Q-learning over it (paper 001 §IV): which states are free, reachable and goals, and which
/// moves between neighbours are blocked. Used by the cell's detour planner and by the paper's
/// re-planning cases (space/replan.h).

#include <Eigen/Core>
#include <array>
#include <functional>
#include <utility>
#include <vector>

#include "robot/params.h"

namespace hrc::planning {

/// The per-state table of a lattice, computed once (collisions from Bullet).
struct ReplanTable {
  std::array<int, 3> shape{1, 1, 1};
  std::vector<bool> blocked;          ///< unreachable or in collision
  std::vector<bool> unreachable;      ///< no joint angles put the hand there
  std::vector<bool> goal;             ///< component inserted (see the file comment)
  /// states × 6: the straight move to the neighbour sweeps the arm or the component
  /// through a body (poses at 1/4, 1/2, 3/4 of the way tested) or swings θ1 or θ2 by
  /// more than 0.5 rad (the elbow flipping near the folded arm), so it stops
  std::vector<bool> blocked_moves;
  std::vector<Eigen::Vector3d> pose;  ///< hand pose per state [m, m, rad]
  std::vector<Eigen::Vector3d> joints;///< joint angles per reachable state [rad]
  double seconds = 0.0;               ///< time to build [s]
};

/// The wrist keeps away from the folded (|l1 − l2| + 0.15 m) and stretched (l1 + l2 −
/// 0.02 m) arm, where the Jacobian of eq. (2) loses rank and the arm cannot follow y_r.
bool well_conditioned(const robot::ScaraParams& arm, const Eigen::Vector3d& pose);

/// (blocked, goal) of the arm at joint angles q with the hand at `pose`.
using StateClassifier =
    std::function<std::pair<bool, bool>(const Eigen::Vector3d& q, const Eigen::Vector3d& pose)>;
/// The table of any lattice, as build_table makes it: the hand pose of cell (ix, iy, iθ)
/// is `pose_of(cell)`, its joint angles inverse kinematics on elbow branch `elbow_sign`
/// (unreachable: out of reach or not well conditioned), each reachable state and each
/// move between free neighbours (poses at 1/4, 1/2, 3/4, joint swings) classified by
/// `classify`. No goal is not an error here.
ReplanTable build_lattice_table(
    const std::array<int, 3>& shape,
    const std::function<Eigen::Vector3d(const std::array<int, 3>&)>& pose_of,
    const robot::ScaraParams& arm, const StateClassifier& classify, int elbow_sign = 1);

}  // namespace hrc::planning
