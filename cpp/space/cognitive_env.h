#pragma once
/// @file The peg-into-corner task of paper 001 §V.B (Fig. 8): the 3-link SCARA arm in
/// Bullet presses the component it holds into the corner of two static walls with a
/// specified direction α and contact forces f_x, f_y. The learner's action is a
/// reference increment δy_r of the task-space PD controller (2); after each action the
/// controller runs for one sampling time and the state (1) is measured.

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "robot/controller.h"
#include "robot/params.h"
#include "robot/robot_state.h"
#include "robot/scara_world.h"

namespace hrc::space {

/// Number of variables of the full state (1).
inline constexpr int kNumStateVariables = 9;
/// The full state (1) [x, y, α, ẋ, ẏ, α̇, f_x, f_y, n_z] (paper 001 §V.B eq. (1)) in
/// [m, m, rad, m/s, m/s, rad/s, N, N, N m]; forces are those of the walls on the hand.
using PegState = Eigen::Matrix<double, kNumStateVariables, 1>;
/// Index of each variable of (1) in a PegState.
enum StateVariable : int { kX = 0, kY, kAlpha, kXd, kYd, kAlphad, kFx, kFy, kNz };
/// "x", "y", "alpha", "xd", "yd", "alphad", "fx", "fy", "nz"; throws InputError outside 0..8.
const char* state_variable_name(int variable);

/// Number of actions: δy_r = ±Δx, ±Δy, ±Δα (paper 001 §IV.B: 2 × 3 one-step moves).
inline constexpr int kNumPegActions = 6;

/// Geometry, controller, action sizes, sampling time and goal tolerances of the task.
/// The component is the hand's last link (l3 × link_width, rigid in the hand): the
/// wrench the walls apply to it is what ScaraWorld measures at the end effector.
struct PegInCornerParams {
  robot::ScaraParams arm;            ///< the SCARA arm
  robot::ControllerParams gains;     ///< K_P, K_D of controller (2)
  /// Corner of the two walls relative to the arm base, in the arm plane [m]; the
  /// walls' faces are the planes x = corner.x (wall X) and y = corner.y (wall Y).
  Eigen::Vector2d corner_offset{0.45, 0.45};
  double wall_thickness_m = 0.10;   ///< [m]
  double wall_length_m = 0.30;      ///< length of each wall's face from the corner [m]
  double step_xy_m = 0.005;         ///< |δy_r| along x and y [m]
  double step_alpha_rad = 0.0872664625997165;  ///< |δy_r| about α: 5° [rad]
  /// The goal (paper 001 §V.B): velocities ≈ 0, n_z ≈ 0, α = target_alpha_rad and
  /// f_x = f_y = −target_force_n (the walls push back on the component).
  double target_alpha_rad = 0.785398163397448;  ///< 45°, into the corner [rad]
  double target_force_n = 20.0;     ///< [N]: K_P · 2 Δx of push past the contact
  double velocity_tol_mps = 0.01;   ///< |ẋ|, |ẏ| at the goal [m/s]
  double angular_velocity_tol_rps = 0.05;  ///< |α̇| at the goal [rad/s]
  double alpha_tol_rad = 0.0436332312998582;  ///< |α − target| at the goal: 2.5° [rad]
  double force_tol_n = 5.0;         ///< |f − target| per axis at the goal [N]
  /// |n_z| at the goal [N m]: K_α times 0.5° of the turn friction leaves when the
  /// component slides along one wall into the corner.
  double moment_tol_nm = 0.5;
  /// Reference grid: the reference moves on cells (i, j, k) with y_r = contact pose +
  /// (i Δx, j Δy, k Δα), i, j ∈ [−free_cells, press_cells], |k| ≤ alpha_cells.
  int free_cells = 5;
  int press_cells = 3;
  int alpha_cells = 3;
  /// Sampling time for learning with the reduced and categorized states: longer than the
  /// settling time of controller (2) (paper 001 §V.C; ≈ 0.35 s for one step) [s].
  double settled_sampling_s = 0.4;
  /// Sampling time with the full state (1), whose velocities make it Markov without
  /// waiting for the controller to settle [s].
  double full_sampling_s = 0.02;

  /// Throws ModelError naming the first invalid field and what to change.
  void validate() const;
  std::string to_string() const;
};

/// Gaps between the component held by an arm at tool pose y (x [m], y [m], α [rad]) and
/// the faces x = corner.x (gap_x) and y = corner.y (gap_y) [m]: the component's box
/// corners against the planes; ≤ 0 when touching.
Eigen::Vector2d component_wall_gaps(const robot::ScaraParams& arm, const Eigen::Vector2d& corner,
                                    const Eigen::Vector3d& y);

/// The peg-into-corner environment on a ScaraWorld with a TaskSpaceController.
/// Non-copyable (owns the Bullet world).
class PegInCorner {
 public:
  /// Throws ModelError for invalid parameters or a corner the arm cannot reach.
  explicit PegInCorner(const PegInCornerParams& params = PegInCornerParams{});
  ~PegInCorner();
  PegInCorner(const PegInCorner&) = delete;
  PegInCorner& operator=(const PegInCorner&) = delete;

  /// Tool pose (x [m], y [m], α [rad]) at which the component touches both walls with
  /// α = target, without force.
  Eigen::Vector3d contact_pose() const { return contact_pose_; }
  /// Corner of the walls in the cell frame (x, y) [m].
  Eigen::Vector2d corner() const { return corner_; }
  /// The reference y_r of grid cell (i, j, k). Throws InputError outside the grid.
  Eigen::Vector3d cell_reference(const Eigen::Vector3i& cell) const;
  /// The reference increment δy_r of an action (0: +x, 1: −x, 2: +y, 3: −y, 4: +α,
  /// 5: −α). Throws InputError outside 0..5.
  Eigen::Vector3d action_increment(int action) const;
  /// The cell an action leads to from `cell`; moves off the grid leave it unchanged.
  Eigen::Vector3i next_cell(const Eigen::Vector3i& cell, int action) const;
  /// The start cells of episodes and of the convergence check: free of the walls,
  /// i, j ∈ {−free_cells, −free_cells + 2}, k ∈ {−alpha_cells, 0, alpha_cells}.
  std::vector<Eigen::Vector3i> start_cells() const;
  /// The cell whose reference is the goal: (2, 2, 0) for the default force.
  Eigen::Vector3i goal_cell() const;

  /// Puts the arm at rest with its tool at the reference of `cell`, which must be free
  /// of the walls. Throws InputError for a cell off the grid or touching a wall.
  void reset(const Eigen::Vector3i& cell);
  /// Puts the arm at rest at any cell, also one in contact: at the nearest cell free of
  /// the walls first, then the reference jumps to `cell` and the controller settles for
  /// `settle_s` [s]. Throws InputError for a cell off the grid.
  void reset_settled(const Eigen::Vector3i& cell, double settle_s = 1.0);
  /// Applies action `action` (δy_r, paper 001 §V.B: y_r(i+1) = y_r(i) + δy_r(i)), runs
  /// controller (2) for `sampling_s` [s] and returns the measured state (1). When
  /// `trace` is given, the robot state of every control period is appended to it.
  PegState step(int action, double sampling_s, std::vector<robot::RobotState>* trace = nullptr);
  /// Runs controller (2) for `sampling_s` [s] without changing the reference.
  PegState hold(double sampling_s, std::vector<robot::RobotState>* trace = nullptr);
  /// The state (1) now: pose, task-space velocity J q̇, and the wall wrench averaged over
  /// the last 10 control periods.
  PegState observe() const;
  /// True when `s` is the goal of paper 001 §V.B within the tolerances of the params.
  bool at_goal(const PegState& s) const;
  /// The current reference cell.
  const Eigen::Vector3i& cell() const { return cell_; }

  /// Gap between the component and wall X (gap_x) and wall Y (gap_y) for a tool pose y
  /// [m]: the component's box corners against the walls' faces; ≤ 0 when touching.
  Eigen::Vector2d wall_gaps(const Eigen::Vector3d& y) const;

  /// The publishable robot state now.
  robot::RobotState robot_state() const;
  const PegInCornerParams& params() const { return params_; }
  robot::ScaraWorld& world() { return *world_; }
  const robot::ScaraWorld& world() const { return *world_; }
  robot::TaskSpaceController& controller() { return *controller_; }

 private:
  PegInCornerParams params_;
  Eigen::Vector2d corner_;
  Eigen::Vector3d contact_pose_;
  Eigen::Vector3i cell_ = Eigen::Vector3i::Zero();
  Eigen::Vector3d q_home_;
  std::unique_ptr<robot::ScaraWorld> world_;
  std::unique_ptr<robot::TaskSpaceController> controller_;
  PegState run(double sampling_s, std::vector<robot::RobotState>* trace);

  Eigen::Matrix<double, 3, 10> recent_wrench_ = Eigen::Matrix<double, 3, 10>::Zero();
  int recent_count_ = 0;
};

}  // namespace hrc::space
