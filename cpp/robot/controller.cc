#include "robot/controller.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "common/checks.h"
#include "common/error.h"
#include "robot/kinematics.h"

namespace hrc::robot {
Eigen::Vector2d minimum_jerk(double phase) {
  const double t = std::clamp(phase, 0.0, 1.0);
  const double t2 = t * t, t3 = t2 * t;
  return {t3 * (10.0 - 15.0 * t + 6.0 * t2), 30.0 * t2 * (1.0 - 2.0 * t + t2)};
}

TaskSpaceController::TaskSpaceController(const ScaraParams& arm, const ControllerParams& params)
    : arm_(arm), params_(params) {
  arm_.validate();
  params_.validate();
}

// paper 001 §V.B eq. (2): τ = −Jᵀ K_P (y − y_r) − K_D q̇.
Eigen::Vector3d TaskSpaceController::torque(const Eigen::Vector3d& q,
                                            const Eigen::Vector3d& qd) const {
  require_finite(qd, "joint rates qd [rad/s]");
  const Eigen::Vector3d y = forward_kinematics(arm_, q);
  return -jacobian(arm_, q).transpose() * (params_.k_p * (y - y_ref_)) - params_.k_d * qd;
}

void TaskSpaceController::set_reference(const Eigen::Vector3d& y_ref) {
  require_finite(y_ref, "reference y_r (x [m], y [m], alpha [rad])");
  last_increment_ = reference_set_ ? Eigen::Vector3d(y_ref - y_ref_) : Eigen::Vector3d::Zero();
  y_ref_ = y_ref;
  reference_set_ = true;
  motion_active_ = false;
  phase_ = 1.0;
  resting_ = false;
}

// paper 001 §V.B: y_r(i+1) = y_r(i) + δy_r(i); the action is δy_r.
void TaskSpaceController::apply_increment(const Eigen::Vector3d& dy_ref) {
  require_finite(dy_ref, "reference increment dy_r");
  if (motion_active_) {
    throw InputError("apply_increment while a motion is in progress: wait for it to end "
                     "or call stop_motion() first");
  }
  y_ref_ += dy_ref;
  last_increment_ = dy_ref;
  resting_ = false;
}

void TaskSpaceController::move_to(const Eigen::Vector3d& goal, double duration_s,
                                  PathShape shape) {
  require_finite(goal, "motion goal (x [m], y [m], alpha [rad])");
  if (!std::isfinite(duration_s) || duration_s <= 0.0 || duration_s > 600.0) {
    throw InputError("motion duration " + std::to_string(duration_s) +
                     " s must be in (0, 600] s");
  }
  start_ = y_ref_;
  goal_ = goal;
  shape_ = shape;
  duration_s_ = duration_s;
  phase_ = 0.0;
  motion_active_ = true;
  resting_ = false;
  const Eigen::Vector2d b = arm_.base_position.head<2>();
  const Eigen::Vector2d d0 = start_.head<2>() - b, d1 = goal_.head<2>() - b;
  const double bearing0 = std::atan2(d0.y(), d0.x());
  // The bearing takes the shorter way round, the α change is kept as given.
  const double bearing1 = bearing0 + wrap_angle(std::atan2(d1.y(), d1.x()) - bearing0);
  polar_start_ = {d0.norm(), bearing0, start_(2)};
  polar_goal_ = {d1.norm(), bearing1, goal_(2)};
}

void TaskSpaceController::stop_motion() {
  motion_active_ = false;
  goal_ = y_ref_;
}

void TaskSpaceController::comply(const Eigen::Vector3d& y) {
  require_finite(y, "measured pose y (x [m], y [m], alpha [rad])");
  if (motion_active_) {
    const Eigen::Vector3d goal = goal_;
    const PathShape shape = shape_;
    const double duration = duration_s_;
    y_ref_ = y;
    move_to(goal, duration, shape);  // phase 0: the reference velocity is zero
  } else {
    y_ref_ = y;
    goal_ = y;
  }
  last_increment_.setZero();
  resting_ = false;
}

Eigen::Vector3d TaskSpaceController::path_point(double s) const {
  if (shape_ == PathShape::kLinear) return start_ + s * (goal_ - start_);
  const Eigen::Vector3d p = polar_start_ + s * (polar_goal_ - polar_start_);
  return {arm_.base_position.x() + p(0) * std::cos(p(1)),
          arm_.base_position.y() + p(0) * std::sin(p(1)), p(2)};
}

Eigen::Vector3d TaskSpaceController::reference_velocity() const {
  if (!motion_active_) return Eigen::Vector3d::Zero();
  const double h = 1e-4;
  const double ds = minimum_jerk(phase_)(1) / duration_s_;
  const double s = minimum_jerk(phase_)(0);
  const double s2 = std::min(1.0, s + h);
  if (s2 <= s) return Eigen::Vector3d::Zero();
  return (path_point(s2) - path_point(s)) / (s2 - s) * ds;
}

void TaskSpaceController::step(ScaraWorld& world, double speed_scale) {
  if (!(speed_scale >= 0.0 && speed_scale <= 1.0)) {
    throw InputError("speed_scale " + std::to_string(speed_scale) + " must be in [0, 1]");
  }
  if (std::abs(world.dt() - params_.dt()) > 1e-12) {
    throw InputError("the world steps " + std::to_string(world.dt()) +
                     " s but the controller runs at " + std::to_string(params_.dt()) +
                     " s: build both with the same period");
  }
  if (!reference_set_) set_reference(world.y());
  last_increment_.setZero();
  if (motion_active_) {
    phase_ += speed_scale * params_.dt() / duration_s_;
    if (phase_ >= 1.0 - 1e-9) phase_ = 1.0;  // absorbs the rounding of n · dt / T
    const Eigen::Vector3d next = phase_ >= 1.0 ? goal_ : path_point(minimum_jerk(phase_)(0));
    last_increment_ = next - y_ref_;  // δy_r(i)
    y_ref_ = next;
    if (phase_ >= 1.0) motion_active_ = false;
  } else if (idle_skip_) {
    // The worker's hand moves without changing the revision: checked every step.
    if (resting_ && (rest_revision_ != world.revision() || !world.human_clear())) resting_ = false;
    if (!resting_) {
      const Eigen::Vector3d err = world.y() - y_ref_;
      resting_ = err.cwiseAbs().maxCoeff() <= rest_y_tol && world.at_rest(rest_qd_tol);
      rest_revision_ = world.revision();
    }
    if (resting_) {
      world.advance_idle(1);
      ++skipped_steps_;
      return;
    }
  }
  tau_ = torque(world.q(), world.qd());
  world.set_joint_torque(tau_);
  world.step(1);
}

void TaskSpaceController::run(ScaraWorld& world, int n) {
  if (n < 0) throw InputError("run: step count " + std::to_string(n) + " must be >= 0");
  for (int k = 0; k < n; ++k) step(world, 1.0);
}

}  // namespace hrc::robot
