#pragma once
/// @file Re-planning by Q-learning on the SCARA arm (paper 001 §IV.B, cases 1–3, Table 1).
///
/// Each case is a lattice over the hand pose (x, y, θ) around a nominal pose, one Bullet
/// world (hrc::robot::ScaraWorld) with the case's static bodies (a truss node's notch,
/// the lost diagonal element, unexpected obstacles) and a truss component carried at the
/// tool. The world is asked once per lattice state (a table built once per scene):
///   * blocked — the pose is out of the arm's reach (or so near the folded or stretched
///     arm that eq. (2) cannot follow it: the wrist within 0.15 m of |l1 − l2| or 0.02 m
///     of l1 + l2 from the base), or the arm's links or the component
///     penetrate a body (ScaraWorld::walls_touched, boxes shrunk by 1 mm);
///   * goal — the component sits in the node's notch (its tip between the side walls,
///     where the latch catches it): not blocked and touching the
///     notch's bottom (within 1 mm), i.e. joint angles of the inserted pose and a contact
///     force, since a latched component does not move;
///   * blocked moves — the straight move between two free neighbours passes through a
///     body (a thin element can lie between two lattice poses).
/// Q-learning episodes then run on that table in C++ (learning::LatticeEnvironment).

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "learning/environment.h"
#include "planning/lattice.h"
#include "learning/q_episodes.h"
#include "robot/params.h"
#include "robot/scara_world.h"

namespace hrc::space {

// The lattice the paper's cases are learned on is the planner's (planning/lattice.h).
using planning::build_lattice_table;
using planning::ReplanTable;
using planning::StateClassifier;
using planning::well_conditioned;


/// A static box in the scene (cell frame, arm-plane height).
struct SceneBox {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();       ///< (x, y) [m]
  Eigen::Vector2d half_extents{0.01, 0.01};               ///< in its own frame [m]
  double yaw = 0.0;                                       ///< [rad]
  std::string role;  ///< "notch_bottom", "notch_side", "diagonal", "obstacle"
};

/// One re-planning case: lattice, bodies and the carried component.
struct ReplanScene {
  int case_number = 1;                               ///< 1, 2 or 3 (paper 001 §IV.B)
  std::array<int, 3> shape{9, 9, 9};                 ///< cells along x, y, θ
  Eigen::Vector3d center{0.0, 1.0, 1.5707963267948966};  ///< pose of the centre cell [m, m, rad]
  Eigen::Vector3d spacing{0.02, 0.02, 0.03490658503988659};  ///< [m, m, rad]
  std::vector<SceneBox> boxes;                       ///< static bodies
  robot::ToolLoad component;                         ///< the truss component at the tool
  Eigen::Vector3d true_node = Eigen::Vector3d::Zero();     ///< insertion pose of the node
  double notch_clearance = 0.012;  ///< free space either side of the component in the notch [m]
  Eigen::Vector3d measured_node = Eigen::Vector3d::Zero(); ///< what vision reported
  std::array<int, 3> start_cell{0, 0, 4};           ///< where the planned motion failed
  double goal_reward = 10.0;                        ///< r at the goal (paper 001 §IV.B)

  int num_states() const { return shape[0] * shape[1] * shape[2]; }
  /// Hand pose (x, y, θ) of a lattice cell.
  Eigen::Vector3d pose(const std::array<int, 3>& cell) const;
  std::string to_string() const;
};

/// The paper's case (1, 2 or 3). Case 1's lattice is centred on the node pose vision
/// measured, whose error is drawn from `seed` with a mean magnitude of
/// `measurement_error_m` (paper 001 §III: 2 mm after hand-eye calibration); the bodies
/// sit at the true pose. Throws InputError for another case number or a negative error.
ReplanScene make_scene(int case_number, uint64_t seed, double measurement_error_m = 0.002);

/// Builds the table of `scene` for `arm` (one ScaraWorld with the scene's boxes).
/// Throws ModelError if no state is a goal.
ReplanTable build_table(const ReplanScene& scene, const robot::ScaraParams& arm = {});


/// A learning run on one case.
struct ReplanResult {
  ReplanScene scene;
  ReplanTable table;
  learning::LearningRun run;
  Eigen::MatrixXd q;             ///< learned Q (states × 6)
  std::vector<int> path;         ///< greedy path from the scene's start cell
};

/// Builds the scene's table and runs Q-learning on it (paper 001 §IV.A eq. (1)).
ReplanResult run_replan(const ReplanScene& scene, const learning::QLearningParams& q_params,
                        const learning::EpisodeRunnerParams& runner, uint64_t seed,
                        const learning::ProgressCallback& progress = {},
                        const robot::ScaraParams& arm = {});

/// One sample of the arm executing a path.
struct ArmSample {
  int64_t utime = 0;
  Eigen::Vector3d q, qd, tau, y, y_ref, wrench;
  int waypoint = 0;  ///< index in the path being approached
};

/// The learned motion executed by the arm: a ScaraWorld with the scene's bodies, the
/// task-space controller of paper 001 eq. (2) moving y_r from lattice pose to lattice
/// pose along `path` (`seconds_per_step` each, then settling), sampled every
/// `sample_period_s`.
struct Execution {
  std::vector<ArmSample> samples;
  double final_pose_error = 0.0;  ///< |y − pose(last)| in x, y [m] at the end
  bool in_notch = false;          ///< the final joint angles put the component on the goal
};
Execution execute_path(const ReplanScene& scene, const ReplanTable& table,
                       const std::vector<int>& path, const robot::ScaraParams& arm = {},
                       double seconds_per_step = 0.25, double sample_period_s = 0.01);

/// The paper's Table 1 row of a case: states, trial-and-error steps, episodes, seconds
/// (Pentium II 266 MHz).
struct PaperRow {
  int states;
  int64_t steps;
  int64_t episodes;
  double seconds;
};
PaperRow paper_table1(int case_number);

}  // namespace hrc::space
