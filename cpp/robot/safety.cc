#include "robot/safety.h"

#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <sstream>

#include "common/error.h"
#include "robot/kinematics.h"

namespace hrc::robot {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw ModelError(what);
}

bool positive(double v) { return std::isfinite(v) && v > 0.0; }
bool non_negative(double v) { return std::isfinite(v) && v >= 0.0; }

// Points per link at which the arm's approach speed is evaluated.
constexpr int kApproachSamples = 8;

// Closest points of segments [p1, q1] and [p2, q2] as parameters (s, t) ∈ [0, 1]²
// (Ericson, Real-Time Collision Detection §5.1.9).
std::pair<double, double> closest_params(const Eigen::Vector3d& p1, const Eigen::Vector3d& q1,
                                         const Eigen::Vector3d& p2, const Eigen::Vector3d& q2) {
  const Eigen::Vector3d d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  constexpr double kEps = 1e-12;
  if (a <= kEps && e <= kEps) return {0.0, 0.0};
  if (a <= kEps) return {0.0, std::clamp(f / e, 0.0, 1.0)};
  const double c = d1.dot(r);
  if (e <= kEps) return {std::clamp(-c / a, 0.0, 1.0), 0.0};
  const double b = d1.dot(d2), denom = a * e - b * b;
  double s = denom > kEps ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
  double t = (b * s + f) / e;
  if (t < 0.0) {
    t = 0.0;
    s = std::clamp(-c / a, 0.0, 1.0);
  } else if (t > 1.0) {
    t = 1.0;
    s = std::clamp((b - c) / a, 0.0, 1.0);
  }
  return {s, t};
}

// Velocities of the joint points: v_k = Σ_{j<k} ω_j × (p_k − p_j), ω_j = Σ_{i≤j} q̇_i.
std::array<Eigen::Vector3d, kNumJoints + 1> point_velocities(
    const std::array<Eigen::Vector3d, kNumJoints + 1>& pts, const Eigen::Vector3d& qd) {
  std::array<Eigen::Vector3d, kNumJoints + 1> vel;
  vel[0].setZero();
  double omega = 0.0;
  for (int i = 0; i < kNumJoints; ++i) {
    omega += qd(i);
    const Eigen::Vector3d d = pts[i + 1] - pts[i];
    vel[i + 1] = vel[i] + omega * Eigen::Vector3d(-d.y(), d.x(), 0.0);
  }
  return vel;
}

// Where on the arm (link i, parameter t) the human is closest, and how far.
struct Closest {
  double distance = INFINITY;
  int link = 0;
  double t = 0.0;
  Eigen::Vector3d arm_point = Eigen::Vector3d::Zero();
  Eigen::Vector3d human_point = Eigen::Vector3d::Zero();
};

Closest closest(const SafetyParams& p, const std::array<Eigen::Vector3d, kNumJoints + 1>& pts,
                const HumanPose& human, double human_radius_at_wrist, bool forearm, bool holding) {
  Closest best;
  auto consider = [&](int i, double t, const Eigen::Vector3d& on_arm, const Eigen::Vector3d& on_h,
                      double radii) {
    const double d = (on_arm - on_h).norm() - radii;
    if (d < best.distance) best = {d, i, t, on_arm, on_h};
  };
  for (int i = 0; i < kNumJoints; ++i) {
    const Eigen::Vector3d& a = pts[i];
    const Eigen::Vector3d& b = pts[i + 1];
    if (forearm) {
      const auto [s, t] = closest_params(a, b, human.elbow, human.wrist);
      consider(i, s, a + s * (b - a), human.elbow + t * (human.wrist - human.elbow),
               p.link_radius_m + p.forearm_radius_m);
    }
    const auto [s, unused] = closest_params(a, b, human.wrist, human.wrist);
    (void)unused;
    consider(i, s, a + s * (b - a), human.wrist, p.link_radius_m + human_radius_at_wrist);
  }
  if (holding) {
    // The held object hangs under the tool: a sphere of the extra radius there.
    const Eigen::Vector3d& tool = pts[kNumJoints];
    const double extra = p.link_radius_m + p.held_object_radius_m;
    if (forearm) {
      const auto [s, t] = closest_params(tool, tool, human.elbow, human.wrist);
      (void)s;
      consider(kNumJoints - 1, 1.0, tool, human.elbow + t * (human.wrist - human.elbow),
               extra + p.forearm_radius_m);
    }
    consider(kNumJoints - 1, 1.0, tool, human.wrist, extra + human_radius_at_wrist);
  }
  return best;
}

// The fastest approach of any point along the links toward the forearm's nearest point
// (a farther point moving fast becomes the closest one a moment later), sampled at
// kApproachSamples + 1 points per link, for one or two sets of point velocities over the
// same geometry. `turn_s` > 0 also bounds the approach speed a moment later (`bound`):
// within turn_s the hand, moving at v_h, turns the direction to it by up to
// v_h turn_s / distance, so an arm point's sideways speed may become approach speed.
struct Approach {
  double toward = -INFINITY;  // [m/s]
  double bound = -INFINITY;   // [m/s], with turn_s
};

void approach(const SafetyParams& p, const std::array<Eigen::Vector3d, kNumJoints + 1>& pts,
              const HumanPose& human, bool forearm, double turn_s,
              const std::array<Eigen::Vector3d, kNumJoints + 1>& vel_a, Approach& a,
              const std::array<Eigen::Vector3d, kNumJoints + 1>* vel_b = nullptr,
              Approach* b = nullptr) {
  // The forearm's nearest point to a point `at`: the projection onto elbow–wrist, clamped
  // (closest_params with a degenerate second segment, written out).
  const Eigen::Vector3d along = human.wrist - human.elbow;
  const double len2 = along.squaredNorm();
  const auto fold = [&](const Eigen::Vector3d& v, const Eigen::Vector3d& unit, bool has_unit,
                        double turn, Approach& out) {
    const double toward = has_unit ? v.dot(unit) : v.norm();
    out.toward = std::max(out.toward, toward);
    if (turn_s > 0.0) {
      const double sideways = std::sqrt(std::max(0.0, v.squaredNorm() - toward * toward));
      out.bound = std::max(out.bound, toward + turn * sideways);
    } else {
      out.bound = out.toward;  // no time to turn: the bound is the approach itself
    }
  };
  for (int i = 0; i < kNumJoints; ++i) {
    for (int k = 0; k <= kApproachSamples; ++k) {
      const double t = static_cast<double>(k) / kApproachSamples;
      const Eigen::Vector3d at = pts[i] + t * (pts[i + 1] - pts[i]);
      double u = 1.0;
      if (forearm) u = len2 <= 1e-12 ? 0.0 : std::clamp(-along.dot(human.elbow - at) / len2, 0.0, 1.0);
      const Eigen::Vector3d gap = human.elbow + u * along - at;
      const double gap_norm = gap.norm();
      const bool has_unit = gap_norm > 1e-9;
      const Eigen::Vector3d unit = has_unit ? Eigen::Vector3d(gap / gap_norm) : gap;
      const double turn = turn_s > 0.0 ? std::min(1.0, p.human_speed_mps * turn_s /
                                                           std::max(gap_norm, 1e-9))
                                       : 0.0;
      fold((1.0 - t) * vel_a[i] + t * vel_a[i + 1], unit, has_unit, turn, a);
      if (vel_b) fold((1.0 - t) * (*vel_b)[i] + t * (*vel_b)[i + 1], unit, has_unit, turn, *b);
    }
  }
}

double fastest_point_mps(const std::array<Eigen::Vector3d, kNumJoints + 1>& vel) {
  double v = 0.0;
  for (int i = 1; i <= kNumJoints; ++i) v = std::max(v, vel[i].norm());
  return v;
}

ArmProximity proximity(const ScaraParams& arm, const SafetyParams& p, const Eigen::Vector3d& q,
                       const Eigen::Vector3d& qd, const HumanPose& human, double wrist_radius,
                       bool forearm, bool holding) {
  const auto pts = joint_points(arm, q);
  const auto vel = point_velocities(pts, qd);
  const Closest c = closest(p, pts, human, wrist_radius, forearm, holding);
  ArmProximity out{c.distance, 0.0, 0.0, 0.0, c.arm_point, c.human_point};
  out.closest_speed_mps = ((1.0 - c.t) * vel[c.link] + c.t * vel[c.link + 1]).norm();
  Approach a;
  approach(p, pts, human, forearm, 0.0, vel, a);
  out.toward_speed_mps = a.toward;
  out.max_speed_mps = fastest_point_mps(vel);
  return out;
}

}  // namespace

double SafetyParams::robot_effective_mass_kg(const ScaraParams& arm) const {
  return 0.5 * arm.link_mass.sum() + payload_kg;
}

double SafetyParams::reduced_mass_kg(const ScaraParams& arm) const {
  return 1.0 / (1.0 / hand_mass_kg + 1.0 / robot_effective_mass_kg(arm));
}

// ISO/TS 15066 Annex A eq. (A.6): v_rel,max = F_max / sqrt(μ k), for a free hand (μ, the
// quasi-static limit) and a braced one that cannot recoil (m_R, the transient limit).
double SafetyParams::pfl_speed_limit_mps(const ScaraParams& arm) const {
  const double k = hand_stiffness_n_per_m;
  return std::min(hand_quasi_static_force_n / std::sqrt(reduced_mass_kg(arm) * k),
                  hand_transient_force_n / std::sqrt(robot_effective_mass_kg(arm) * k));
}

// ISO/TS 15066 §5.5.4 eq. (1).
double SafetyParams::protective_distance_m(double v_r, double dt) const {
  const double t_r = reaction_time_s(dt);
  return human_speed_mps * (t_r + stopping_time_s) + v_r * t_r + v_r * stopping_time_s +
         separation_m + human_uncertainty_m + robot_uncertainty_m;
}

void SafetyParams::validate() const {
  require(positive(separation_m), "SafetyParams.separation_m (C) must be > 0 m");
  require(non_negative(human_uncertainty_m), "SafetyParams.human_uncertainty_m must be >= 0 m");
  require(non_negative(robot_uncertainty_m), "SafetyParams.robot_uncertainty_m must be >= 0 m");
  require(positive(slowdown_band_m), "SafetyParams.slowdown_band_m must be > 0 m");
  require(std::isfinite(human_speed_mps) && human_speed_mps >= 1.6 && human_speed_mps <= 10.0,
          "SafetyParams.human_speed_mps must be in [1.6, 10] m/s (ISO/TS 15066: at least 1.6 m/s)");
  require(positive(camera_period_s) && camera_period_s < 1.0,
          "SafetyParams.camera_period_s must be in (0, 1) s (30 Hz: 1/30)");
  require(non_negative(transport_s) && transport_s < 1.0,
          "SafetyParams.transport_s must be in [0, 1) s");
  require(positive(stopping_time_s) && stopping_time_s < 5.0,
          "SafetyParams.stopping_time_s must be in (0, 5) s");
  require(non_negative(link_radius_m), "SafetyParams.link_radius_m must be >= 0 m");
  require(non_negative(held_object_radius_m), "SafetyParams.held_object_radius_m must be >= 0 m");
  require(non_negative(payload_kg), "SafetyParams.payload_kg must be >= 0 kg");
  require(non_negative(hand_radius_m), "SafetyParams.hand_radius_m must be >= 0 m");
  require(non_negative(forearm_radius_m), "SafetyParams.forearm_radius_m must be >= 0 m");
  require(positive(hand_mass_kg), "SafetyParams.hand_mass_kg must be > 0 kg (Annex A: 0.6)");
  require(positive(hand_stiffness_n_per_m),
          "SafetyParams.hand_stiffness_n_per_m must be > 0 N/m (Annex A: 75000)");
  require(positive(hand_quasi_static_force_n) &&
              hand_transient_force_n >= hand_quasi_static_force_n,
          "SafetyParams hand force limits must be > 0 N with transient >= quasi-static "
          "(Annex A: 140 N and 280 N)");
  require(positive(pfl_margin) && pfl_margin <= 1.0, "SafetyParams.pfl_margin must be in (0, 1]");
  require(std::isfinite(min_confidence) && min_confidence >= 0.0 && min_confidence <= 1.0,
          "SafetyParams.min_confidence must be in [0, 1]");
  require(std::isfinite(plausible_hand_speed_mps) && plausible_hand_speed_mps > human_speed_mps,
          "SafetyParams.plausible_hand_speed_mps must be finite and > human_speed_mps");
  require(cell_min.allFinite() && cell_max.allFinite() && (cell_min.array() < cell_max.array()).all(),
          "SafetyParams.cell_min must be below cell_max on every axis [m]");
  require(positive(resume_rate_per_s), "SafetyParams.resume_rate_per_s must be > 0 1/s");
}

std::string SafetyParams::to_string() const {
  std::ostringstream os;
  os << "SafetyParams(separation_m=" << separation_m << ", human_uncertainty_m="
     << human_uncertainty_m << ", robot_uncertainty_m=" << robot_uncertainty_m
     << ", slowdown_band_m=" << slowdown_band_m << ", human_speed_mps=" << human_speed_mps
     << ", camera_period_s=" << camera_period_s << ", transport_s=" << transport_s
     << ", stopping_time_s=" << stopping_time_s << ", link_radius_m=" << link_radius_m
     << ", held_object_radius_m=" << held_object_radius_m << ", payload_kg=" << payload_kg
     << ", hand_radius_m=" << hand_radius_m << ", forearm_radius_m=" << forearm_radius_m
     << ", hand_mass_kg=" << hand_mass_kg << ", hand_stiffness_n_per_m=" << hand_stiffness_n_per_m
     << ", hand_quasi_static_force_n=" << hand_quasi_static_force_n
     << ", hand_transient_force_n=" << hand_transient_force_n << ", pfl_margin=" << pfl_margin
     << ", min_confidence=" << min_confidence
     << ", plausible_hand_speed_mps=" << plausible_hand_speed_mps
     << ", resume_rate_per_s=" << resume_rate_per_s << ")";
  return os.str();
}

ArmProximity arm_proximity(const ScaraParams& arm, const SafetyParams& safety,
                           const Eigen::Vector3d& q, const Eigen::Vector3d& qd,
                           const HumanPose& human, bool holding) {
  return proximity(arm, safety, q, qd, human, safety.hand_radius_m, true, holding);
}

ArmProximity arm_proximity(const ScaraParams& arm, const SafetyParams& safety,
                           const Eigen::Vector3d& q, const Eigen::Vector3d& qd,
                           const Eigen::Vector3d& point, bool holding) {
  return proximity(arm, safety, q, qd, HumanPose{point, point}, 0.0, false, holding);
}

HumanGate::HumanGate(const SafetyParams& params) : params_(params) { params_.validate(); }

bool HumanGate::offer(int64_t utime, const HumanPose& pose, double wrist_confidence,
                      double elbow_confidence) {
  const auto inside = [&](const Eigen::Vector3d& p) {
    return p.allFinite() && (p.array() >= params_.cell_min.array()).all() &&
           (p.array() <= params_.cell_max.array()).all();
  };
  if (!(std::min(wrist_confidence, elbow_confidence) >= params_.min_confidence)) {
    ++counts_.low_confidence;
    return false;
  }
  if (!inside(pose.wrist) || !inside(pose.elbow)) {
    ++counts_.outside_cell;
    return false;
  }
  if (last_) {
    const double dt = 1e-6 * static_cast<double>(utime - last_utime_);
    const double reach = params_.plausible_hand_speed_mps * dt + 2.0 * params_.human_uncertainty_m;
    if (dt <= 0.0 || (pose.wrist - last_->wrist).norm() > reach) {
      ++counts_.implausible;
      return false;
    }
  }
  last_ = pose;
  last_utime_ = utime;
  ++counts_.accepted;
  return true;
}

std::optional<HumanPose> HumanGate::current(int64_t utime, double max_age_s) const {
  if (!last_) return std::nullopt;
  const double age = 1e-6 * static_cast<double>(utime - last_utime_);
  if (age > max_age_s + 1e-9) return std::nullopt;
  return last_;
}

// ISO/TS 15066 Annex A eq. (A.6): F grows with v_rel, so the arm's share is v_arm / v_close.
double ContactAttribution::update(double force_n, double toward_mps, double distance_m,
                                  bool driven, double dt) {
  if (!std::isfinite(dt) || dt <= 0.0) {
    throw InputError("contact step dt " + std::to_string(dt) + " s must be finite and > 0");
  }
  if (!(force_n > 0.0)) {
    in_contact_ = false;
    share_ = 0.0;
  } else if (!in_contact_) {
    in_contact_ = true;
    ++contacts_;
    const double arm = std::isfinite(toward_) ? toward_ : 0.0;
    max_onset_ = std::max(max_onset_, arm);
    share_ = arm > kApproachingMps ? std::min(1.0, arm / std::max(closing_, arm)) : 0.0;
  } else if (driven && toward_mps > kApproachingMps) {
    share_ = 1.0;
  }
  closing_ = std::isfinite(distance_) && std::isfinite(distance_m) ? (distance_ - distance_m) / dt
                                                                   : 0.0;
  toward_ = toward_mps;
  distance_ = distance_m;
  const double mine = share_ * (force_n > 0.0 ? force_n : 0.0);
  max_force_ = std::max(max_force_, mine);
  return mine;
}

SpeedSeparationMonitor::SpeedSeparationMonitor(const ScaraParams& arm, const SafetyParams& params)
    : arm_(arm), params_(params) {
  arm_.validate();
  params_.validate();
  v_pfl_ = params_.pfl_speed_limit_mps(arm_);
}

// ISO/TS 15066 §5.5.4 speed and separation monitoring with §5.5.5 power and force
// limiting; paper 000 §IV safety first.
double SpeedSeparationMonitor::update(const HumanPose* human, const Eigen::Vector3d& q,
                                      const Eigen::Vector3d& qd, const Eigen::Vector3d& yd_ref,
                                      bool holding, double dt) {
  if (!std::isfinite(dt) || dt <= 0.0) {
    throw InputError("monitor period dt " + std::to_string(dt) + " s must be finite and > 0");
  }
  if (human == nullptr || !human->wrist.allFinite() || !human->elbow.allFinite()) {
    // Unseen: a protective stop.
    separation_ = NAN;
    scale_ = 0.0;
    stopped_ = true;
    ++stop_steps_;
    return scale_;
  }
  stopped_ = false;
  const SafetyParams& p = params_;
  // One pass over the arm's geometry serves the distance, S_p and both PFL bounds.
  const auto pts = joint_points(arm_, q);
  const auto vel = point_velocities(pts, qd);
  const double fastest = fastest_point_mps(vel);
  separation_ = closest(p, pts, *human, p.hand_radius_m, true, holding).distance;
  // The arm's own speed bound: its fastest point (conservative for any closest point).
  protective_ = p.protective_distance_m(fastest, dt);
  double target = std::clamp((separation_ - protective_) / p.slowdown_band_m, 0.0, 1.0);
  if (target < 1.0 && separation_ > 0.0) {
    // Power and force limiting: the scale at which the reference would move the closest
    // point toward the hand at the aimed speed; the measured approach corrects for lag.
    // Both use the approach a reaction time later (the hand may turn toward a moving link).
    const double aim = p.pfl_margin * v_pfl_;
    const double turn_s = p.reaction_time_s(dt);
    Eigen::Vector3d qd_full = Eigen::Vector3d::Zero();
    const Eigen::Matrix3d j = jacobian(arm_, q);
    if (std::abs(j.determinant()) > 1e-9) qd_full = j.inverse() * yd_ref;
    // A bound is toward + turn · sideways ≤ √2 |v| (turn ≤ 1), and |v| along a link is
    // largest at a joint: velocities whose fastest point is under aim / √2 cannot reach
    // the aim, so their pass is skipped (1.5 leaves room for rounding).
    const auto vel_full = point_velocities(pts, qd_full);
    const bool full_may_bind = 1.5 * fastest_point_mps(vel_full) > aim;
    const bool measured_may_bind = 1.5 * fastest > aim;
    Approach full, measured;
    if (full_may_bind && measured_may_bind) {
      approach(p, pts, *human, true, turn_s, vel_full, full, &vel, &measured);
    } else if (full_may_bind) {
      approach(p, pts, *human, true, turn_s, vel_full, full);
    } else if (measured_may_bind) {
      approach(p, pts, *human, true, turn_s, vel, measured);
    }
    double pfl = full.bound > aim ? aim / full.bound : 1.0;
    if (measured.bound > aim) pfl = std::min(pfl, scale_ * aim / measured.bound);
    target = std::max(target, pfl);
  }
  scale_ = target < scale_ ? target : std::min(target, scale_ + p.resume_rate_per_s * dt);
  return scale_;
}

double SpeedSeparationMonitor::update_clear(double dt) {
  separation_ = INFINITY;
  protective_ = 0.0;
  stopped_ = false;
  scale_ = std::min(1.0, scale_ + params_.resume_rate_per_s * dt);
  return scale_;
}

}  // namespace hrc::robot
