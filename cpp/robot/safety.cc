#include "robot/safety.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "common/error.h"
#include "robot/kinematics.h"

namespace hrc::robot {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw ModelError(what);
}

bool positive(double v) { return std::isfinite(v) && v > 0.0; }

// Closest point on segment [a, b] to p, as the parameter t ∈ [0, 1].
double closest_param(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& p) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  return len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
}

}  // namespace

void SafetyParams::validate() const {
  require(positive(separation_m), "SafetyParams.separation_m must be > 0 m");
  require(positive(slowdown_band_m), "SafetyParams.slowdown_band_m must be > 0 m");
  require(std::isfinite(human_speed_mps) && human_speed_mps >= 0.0 && human_speed_mps <= 10.0,
          "SafetyParams.human_speed_mps must be in [0, 10] m/s (ISO/TS 15066: 1.6 m/s)");
  require(std::isfinite(reaction_time_s) && reaction_time_s >= 0.0 && reaction_time_s < 1.0,
          "SafetyParams.reaction_time_s must be in [0, 1) s");
  require(positive(stopping_time_s) && stopping_time_s < 5.0,
          "SafetyParams.stopping_time_s must be in (0, 5) s");
  require(std::isfinite(link_radius_m) && link_radius_m >= 0.0,
          "SafetyParams.link_radius_m must be >= 0 m");
  require(std::isfinite(held_object_radius_m) && held_object_radius_m >= 0.0,
          "SafetyParams.held_object_radius_m must be >= 0 m");
  require(positive(resume_rate_per_s), "SafetyParams.resume_rate_per_s must be > 0 1/s");
}

std::string SafetyParams::to_string() const {
  std::ostringstream os;
  os << "SafetyParams(separation_m=" << separation_m << ", slowdown_band_m=" << slowdown_band_m
     << ", human_speed_mps=" << human_speed_mps << ", reaction_time_s=" << reaction_time_s
     << ", stopping_time_s=" << stopping_time_s << ", link_radius_m=" << link_radius_m
     << ", held_object_radius_m=" << held_object_radius_m
     << ", resume_rate_per_s=" << resume_rate_per_s << ")";
  return os.str();
}

ArmProximity arm_proximity(const ScaraParams& arm, const SafetyParams& safety,
                           const Eigen::Vector3d& q, const Eigen::Vector3d& qd,
                           const Eigen::Vector3d& point, bool holding) {
  const auto pts = joint_points(arm, q);
  // Velocities of the joint points: v_k = Σ_{j<k} ω_j × (p_k − p_j), ω_j = Σ_{i≤j} q̇_i.
  std::array<Eigen::Vector3d, kNumJoints + 1> vel;
  vel[0].setZero();
  double omega = 0.0;
  for (int i = 0; i < kNumJoints; ++i) {
    omega += qd(i);
    const Eigen::Vector3d d = pts[i + 1] - pts[i];
    vel[i + 1] = vel[i] + omega * Eigen::Vector3d(-d.y(), d.x(), 0.0);
  }
  ArmProximity out{INFINITY, 0.0, 0.0};
  for (int i = 0; i < kNumJoints; ++i) {
    const double t = closest_param(pts[i], pts[i + 1], point);
    double radius = safety.link_radius_m;
    if (holding && i == kNumJoints - 1 && t > 0.999) radius += safety.held_object_radius_m;
    const double d = (pts[i] + t * (pts[i + 1] - pts[i]) - point).norm() - radius;
    if (d < out.distance_m) {
      out.distance_m = d;
      out.closest_speed_mps = ((1.0 - t) * vel[i] + t * vel[i + 1]).norm();
    }
    out.max_speed_mps = std::max(out.max_speed_mps, vel[i + 1].norm());
  }
  if (holding) {
    // The held object hangs under the tool: a sphere of the extra radius there.
    const double d = (pts[kNumJoints] - point).norm() - safety.link_radius_m -
                     safety.held_object_radius_m;
    if (d < out.distance_m) {
      out.distance_m = d;
      out.closest_speed_mps = vel[kNumJoints].norm();
    }
  }
  return out;
}

SpeedSeparationMonitor::SpeedSeparationMonitor(const ScaraParams& arm, const SafetyParams& params)
    : arm_(arm), params_(params) {
  arm_.validate();
  params_.validate();
}

// ISO/TS 15066 §5.5.4 speed and separation monitoring; paper 000 §IV safety first.
double SpeedSeparationMonitor::update(const Eigen::Vector3d& wrist, const Eigen::Vector3d& q,
                                      const Eigen::Vector3d& qd, bool holding, double dt) {
  if (!std::isfinite(dt) || dt <= 0.0) {
    throw InputError("monitor period dt " + std::to_string(dt) + " s must be finite and > 0");
  }
  if (!wrist.allFinite()) {  // worker not seen: fail safe
    separation_ = NAN;
    scale_ = 0.0;
    return scale_;
  }
  const ArmProximity prox = arm_proximity(arm_, params_, q, qd, wrist, holding);
  const SafetyParams& p = params_;
  // The arm's own speed bound: its fastest point (conservative for any closest point).
  const double v_r = prox.max_speed_mps;
  protective_ = p.human_speed_mps * (p.reaction_time_s + p.stopping_time_s) +
                v_r * (p.reaction_time_s + p.stopping_time_s) + p.separation_m;
  separation_ = prox.distance_m;
  const double target = std::clamp((separation_ - protective_) / p.slowdown_band_m, 0.0, 1.0);
  scale_ = target < scale_ ? target : std::min(target, scale_ + p.resume_rate_per_s * dt);
  return scale_;
}

double SpeedSeparationMonitor::update_clear(double dt) {
  separation_ = INFINITY;
  protective_ = 0.0;
  scale_ = std::min(1.0, scale_ + params_.resume_rate_per_s * dt);
  return scale_;
}

}  // namespace hrc::robot
