#pragma once
/// @file The task-space PD controller of paper 001 §V.B eq. (2),
/// τ = −Jᵀ K_P (y − y_r) − K_D q̇, with a minimum-jerk reference y_r that moves from
/// motion to motion by increments δy_r: y_r(i+1) = y_r(i) + δy_r(i).

#include <Eigen/Core>
#include <cstdint>

#include "robot/params.h"
#include "robot/scara_world.h"

namespace hrc::robot {

/// How a motion's reference interpolates from its start to its goal.
enum class PathShape : int {
  kLinear = 0,  ///< straight line in (x, y, α)
  kPolar = 1,   ///< radius, bearing about the base and α interpolated together: the arc
                ///< a SCARA arm sweeps naturally, never passing near its base
};

/// Minimum-jerk profile s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ for phase τ ∈ [0, 1] (s, ds/dτ).
Eigen::Vector2d minimum_jerk(double phase);

/// Jacobian-transpose PD control of the SCARA arm (paper 001 §V.B eq. (2)) with a
/// minimum-jerk reference generator. One `step` is one control period: advance y_r,
/// compute τ, apply it with addJointTorque and step the physics. While no motion is
/// pending and the world is at rest, `step` advances the clock without physics.
class TaskSpaceController {
 public:
  /// Throws ModelError for invalid parameters.
  TaskSpaceController(const ScaraParams& arm, const ControllerParams& params);

  /// τ = −Jᵀ K_P (y − y_r) − K_D q̇ at the current y_r [N m] (paper 001 eq. (2)).
  /// Throws InputError for non-finite q [rad] or qd [rad/s].
  Eigen::Vector3d torque(const Eigen::Vector3d& q, const Eigen::Vector3d& qd) const;

  /// Sets y_r (x [m], y [m], α [rad]) directly and cancels any motion.
  void set_reference(const Eigen::Vector3d& y_ref);
  /// Adds one reference increment δy_r to y_r (paper 001 §V.B: the learner's action).
  /// Throws InputError if not finite or while a motion is in progress.
  void apply_increment(const Eigen::Vector3d& dy_ref);
  /// Starts a minimum-jerk motion of y_r from its current value to `goal` lasting
  /// `duration_s` [s] at full speed. Throws InputError for a non-finite goal or a
  /// duration not in (0, 600] s.
  void move_to(const Eigen::Vector3d& goal, double duration_s,
               PathShape shape = PathShape::kPolar);
  /// Freezes y_r where it is and ends the motion.
  void stop_motion();
  /// Compliant stop: re-anchors y_r at the measured pose `y` with zero reference velocity,
  /// so the PD law only damps the arm where it was pushed and never springs it back.
  /// A motion in progress restarts from `y` toward its goal (minimum-jerk from rest,
  /// same duration) once the speed scale rises again. Throws InputError for non-finite y.
  void comply(const Eigen::Vector3d& y);
  /// True while a motion's reference has not reached its goal.
  bool motion_active() const { return motion_active_; }
  /// Phase of the current (or last) motion in [0, 1].
  double motion_phase() const { return phase_; }
  /// Goal of the current (or last) motion.
  const Eigen::Vector3d& motion_goal() const { return goal_; }

  /// One control period on `world` with the reference progressing at `speed_scale`
  /// ∈ [0, 1] of full speed (speed-and-separation monitoring scales it). Throws
  /// InputError for a speed scale outside [0, 1] or a world with another step.
  void step(ScaraWorld& world, double speed_scale = 1.0);
  /// n control periods at full speed.
  void run(ScaraWorld& world, int n);

  /// True once y_r has been set (by set_reference or the first step).
  bool reference_set() const { return reference_set_; }
  /// The current reference y_r.
  const Eigen::Vector3d& y_ref() const { return y_ref_; }
  /// The last reference increment δy_r.
  const Eigen::Vector3d& last_increment() const { return last_increment_; }
  /// Reference velocity dy_r/dt at full speed [m/s, m/s, rad/s].
  Eigen::Vector3d reference_velocity() const;
  /// The torques commanded in the last period [N m].
  const Eigen::Vector3d& tau() const { return tau_; }
  /// The parameters.
  const ControllerParams& params() const { return params_; }
  const ScaraParams& arm() const { return arm_; }

  /// Enables or disables advancing the clock without physics while at rest.
  void set_idle_skip(bool enabled) { idle_skip_ = enabled; }
  bool idle_skip() const { return idle_skip_; }
  /// Periods advanced without physics so far.
  int64_t skipped_steps() const { return skipped_steps_; }
  /// Joint-rate bound below which the arm counts as at rest [rad/s].
  double rest_qd_tol = 1e-3;
  /// Pose error |y − y_r| (each of x, y [m] and α [rad]) below which it counts as at rest.
  double rest_y_tol = 1e-4;

 private:
  Eigen::Vector3d path_point(double s) const;

  ScaraParams arm_;
  ControllerParams params_;
  Eigen::Vector3d y_ref_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d last_increment_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d tau_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d start_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d goal_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d polar_start_ = Eigen::Vector3d::Zero();  // (r, bearing, α)
  Eigen::Vector3d polar_goal_ = Eigen::Vector3d::Zero();
  PathShape shape_ = PathShape::kPolar;
  double duration_s_ = 1.0;
  double phase_ = 1.0;
  bool motion_active_ = false;
  bool reference_set_ = false;
  bool idle_skip_ = true;
  bool resting_ = false;
  int64_t rest_revision_ = -1;
  int64_t skipped_steps_ = 0;
};

}  // namespace hrc::robot
