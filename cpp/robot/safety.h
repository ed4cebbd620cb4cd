#pragma once
/// @file The worker's safety around the arm (paper 000 §IV: the worker's safety first):
/// speed and separation monitoring (ISO/TS 15066 §5.5.4) combined with power and force
/// limiting (§5.5.5, Annex A) around the worker's hand and forearm, and the gate that
/// decides whether a skeleton frame may be believed at all (fresh, confident, plausible).
/// Unseen means a protective stop. The claim, its assumptions and what was measured are
/// in docs/safety.md.

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>

#include "robot/params.h"

namespace hrc::robot {

/// Distances, speeds, times and contact limits of the monitor.
struct SafetyParams {
  /// C: intrusion distance, how far a hand reaches past where it is detected [m].
  double separation_m = 0.05;
  /// Z_d: position uncertainty of the detected hand (3σ of 1 cm camera noise per axis) [m].
  double human_uncertainty_m = 0.04;
  /// Z_r: position uncertainty of the arm (its pose comes from the joint angles) [m].
  double robot_uncertainty_m = 0.005;
  /// Width of the slow-down band beyond S_p [m]: the separation-only speed scale rises
  /// from 0 at S_p to 1 at S_p + band.
  double slowdown_band_m = 0.20;
  /// v_h: bound on the hand's speed [m/s]: ISO/TS 15066's 1.6 m/s or the fastest wrist
  /// the simulated profiles produce (`fast_reach` peaks at 3.12 m/s), whichever is larger.
  double human_speed_mps = 3.2;
  /// Camera frame period [s] (HRC_SKELETON at 30 Hz); part of T_r.
  double camera_period_s = 1.0 / 30.0;
  /// Transport of a frame to the robot [s]: one lockstep tick (a frame is delivered
  /// after the tick it was published in); part of T_r.
  double transport_s = 0.010;
  /// T_s: bound on the time the arm takes to stop once its reference freezes [s].
  double stopping_time_s = 0.25;
  /// Radius of the arm links' capsules around their centre lines [m].
  double link_radius_m = 0.04;
  /// Extra radius at the tool while an object is held [m].
  double held_object_radius_m = 0.05;
  /// Heaviest payload the arm carries (a 13-block product) [kg]; part of m_R.
  double payload_kg = 0.45;
  /// Radius of the hand around the wrist joint [m].
  double hand_radius_m = 0.06;
  /// Radius of the forearm around the elbow–wrist line [m].
  double forearm_radius_m = 0.04;
  /// Hand and fingers (ISO/TS 15066 Annex A, Table A.2/A.3): effective mass [kg],
  /// spring constant [N/m] and the quasi-static and transient force limits [N].
  double hand_mass_kg = 0.6;
  double hand_stiffness_n_per_m = 75000.0;
  double hand_quasi_static_force_n = 140.0;
  double hand_transient_force_n = 280.0;
  /// Fraction of the PFL speed limit the monitor aims at, leaving room for the arm's
  /// tracking lag [-].
  double pfl_margin = 0.75;
  /// A frame whose wrist or elbow confidence is below this counts as unseen [-].
  double min_confidence = 0.5;
  /// Faster than any hand: a jump between frames faster than this is implausible [m/s].
  double plausible_hand_speed_mps = 6.0;
  /// The cell: a wrist outside this box (cell frame) is implausible [m].
  Eigen::Vector3d cell_min{-1.5, -1.5, 0.0};
  Eigen::Vector3d cell_max{1.5, 1.5, 2.2};
  /// Fastest rise of the speed scale when the worker moves away [1/s].
  double resume_rate_per_s = 2.0;

  /// T_r = camera period + transport + one control period `dt` [s]: the oldest view of
  /// the hand the arm may still be acting on.
  double reaction_time_s(double dt) const { return camera_period_s + transport_s + dt; }
  /// m_R = M/2 + m_L (ISO/TS 15066 A.3): half the moving links' mass plus the payload [kg].
  double robot_effective_mass_kg(const ScaraParams& arm) const;
  /// μ = (1/m_H + 1/m_R)⁻¹, the two-body reduced mass of a hand contact [kg].
  double reduced_mass_kg(const ScaraParams& arm) const;
  /// v_max = F_max / sqrt(m k) (ISO/TS 15066 A.3, energy transfer to the hand's spring)
  /// [m/s], the smaller of a free hand (m = μ, F_max = 140 N quasi-static: it may end
  /// pinned) and a hand braced on the bench that cannot recoil (m = m_R, F_max = 280 N
  /// transient): the speed toward the hand at which a contact stays within its limits.
  double pfl_speed_limit_mps(const ScaraParams& arm) const;
  /// S_p = S_h + S_r + S_s + C + Z_d + Z_r (ISO/TS 15066 §5.5.4 eq. (1)) for an arm moving
  /// at `v_r` [m/s] with control period `dt` [s]: S_h = v_h (T_r + T_s), S_r = v_r T_r,
  /// S_s = v_r T_s (the arm's stopping distance, bounded by stopping at its speed) [m].
  double protective_distance_m(double v_r, double dt) const;

  /// Throws ModelError naming the first invalid field and what to change.
  void validate() const;
  std::string to_string() const;
};

/// The worker's forearm as the monitor sees it: elbow and wrist joints, cell frame [m].
struct HumanPose {
  Eigen::Vector3d wrist = Eigen::Vector3d::Zero();
  Eigen::Vector3d elbow = Eigen::Vector3d::Zero();
};

/// Closest approach of the arm to the worker's hand and forearm.
struct ArmProximity {
  double distance_m;         ///< surface to surface (negative: overlapping) [m]
  double closest_speed_mps;  ///< speed of the arm at its closest point [m/s]
  /// Fastest approach of any point of the links toward the forearm's nearest point
  /// (> 0 approaching) [m/s]: "the arm's speed toward the hand".
  double toward_speed_mps;
  double max_speed_mps;      ///< fastest point of the arm (joints and tool) [m/s]
  Eigen::Vector3d arm_point;    ///< closest point on the arm's centre lines [m]
  Eigen::Vector3d human_point;  ///< closest point on the forearm's centre line [m]
};

/// Distance from the worker's forearm (capsule elbow–wrist) and hand (sphere at the
/// wrist) to the arm at q [rad] moving at qd [rad/s].
ArmProximity arm_proximity(const ScaraParams& arm, const SafetyParams& safety,
                           const Eigen::Vector3d& q, const Eigen::Vector3d& qd,
                           const HumanPose& human, bool holding);
/// A lone point (a hand without a forearm) at `point` [m].
ArmProximity arm_proximity(const ScaraParams& arm, const SafetyParams& safety,
                           const Eigen::Vector3d& q, const Eigen::Vector3d& qd,
                           const Eigen::Vector3d& point, bool holding);

/// The arm's share of its contacts with the worker's hand and forearm, for checking them
/// against ISO/TS 15066 Annex A's limits, which are for contacts the robot's motion causes.
/// Annex A's transient force grows with the relative speed, F = v_rel sqrt(μ k) (eq. A.6),
/// so of a contact whose surfaces closed at v_close with the arm approaching at v_arm, the
/// arm's own motion accounts for F v_arm / v_close: what it would press into a still hand.
/// Both speeds are taken in the step before the contact began (the strike's impulse then
/// moves the arm too). The share holds for the contact's duration, and becomes 1 when the
/// arm is driven toward the hand during it; an arm held or creeping (≤ 5 cm/s) at onset
/// has no share. Only the physics can say what a worker's strike does; this says whose.
class ContactAttribution {
 public:
  /// Below it an arm is held or creeping [m/s].
  static constexpr double kApproachingMps = 0.05;

  /// One physics step: `force_n` the contact force over it [N]; after it, the arm's
  /// approach speed toward the true hand and forearm [m/s] and the surfaces' distance [m]
  /// (distance ∞ when they cannot touch within a step), and whether the arm's reference
  /// moves it (speed scale > 0). Returns the arm's share of `force_n` [N].
  double update(double force_n, double toward_mps, double distance_m, bool driven, double dt);

  /// The arm's share of the current contact in [0, 1] (0 without contact).
  double share() const { return share_; }
  /// Largest arm share of a contact force so far [N].
  double max_force_n() const { return max_force_; }
  /// Fastest approach of the arm at the onset of a contact so far [m/s]; contacts begun.
  double max_onset_approach_mps() const { return max_onset_; }
  int64_t contacts() const { return contacts_; }

 private:
  bool in_contact_ = false;
  double share_ = 0.0;
  double toward_ = 0.0;  // after the previous step
  double distance_ = INFINITY;
  double closing_ = 0.0;  // surface closing speed over the previous step [m/s]
  double max_force_ = 0.0;
  double max_onset_ = 0.0;
  int64_t contacts_ = 0;
};

/// Why a skeleton frame was not believed.
struct HumanGateCounts {
  int64_t accepted = 0;
  int64_t low_confidence = 0;  ///< wrist or elbow confidence under min_confidence
  int64_t outside_cell = 0;    ///< not finite or outside the cell's box
  int64_t implausible = 0;     ///< a jump faster than any hand, or out of time order
};

/// Decides which skeleton frames the arm may act on. A frame is believed when its wrist
/// and elbow are confident, inside the cell, and reached from the last believed frame no
/// faster than any hand (plus twice the position uncertainty). The believed pose is
/// current for T_r after its capture; older, the worker counts as unseen.
class HumanGate {
 public:
  explicit HumanGate(const SafetyParams& params);
  /// Offers a frame captured at `utime` [us]; returns true if it is believed.
  bool offer(int64_t utime, const HumanPose& pose, double wrist_confidence,
             double elbow_confidence);
  /// The believed pose if it is at most `max_age_s` old at `utime` [us], else nothing
  /// (unseen).
  std::optional<HumanPose> current(int64_t utime, double max_age_s) const;
  /// True once any frame was believed.
  bool ever_seen() const { return last_.has_value(); }
  const HumanGateCounts& counts() const { return counts_; }

 private:
  SafetyParams params_;
  std::optional<HumanPose> last_;
  int64_t last_utime_ = 0;
  HumanGateCounts counts_;
};

/// Speed-and-separation monitoring with power and force limiting. Each control period:
/// unseen → protective stop (the reference freezes; the arm stops within T_s);
/// otherwise the separation-only scale clamp((d − S_p) / band, 0, 1) is raised, where
/// needed, to the largest scale at which the arm's speed toward the hand stays under
/// pfl_margin · v_max (ISO/TS 15066 §5.5.5); touching (d ≤ 0) stops the arm.
class SpeedSeparationMonitor {
 public:
  /// Throws ModelError for invalid parameters.
  SpeedSeparationMonitor(const ScaraParams& arm, const SafetyParams& params);

  /// Updates with the worker's forearm (nullptr: the worker is in the cell but unseen)
  /// and the arm's state; `yd_ref` is the reference velocity at full speed (x, y [m/s],
  /// α [rad/s]). Returns the speed scale in [0, 1]. `dt` is the control period [s].
  double update(const HumanPose* human, const Eigen::Vector3d& q, const Eigen::Vector3d& qd,
                const Eigen::Vector3d& yd_ref, bool holding, double dt);
  /// No worker in the cell: the scale rises back to 1 at the resume rate.
  double update_clear(double dt);

  /// The last speed scale.
  double speed_scale() const { return scale_; }
  /// The last distance from the arm to the hand/forearm [m] (infinity when clear, NaN
  /// when unseen).
  double separation_m() const { return separation_; }
  /// The last protective separation distance S_p [m].
  double protective_distance_m() const { return protective_; }
  /// v_max of power and force limiting [m/s].
  double pfl_speed_limit_mps() const { return v_pfl_; }
  /// True while in a protective stop (the worker unseen).
  bool protective_stop() const { return stopped_; }
  /// Control periods spent in a protective stop.
  int64_t protective_stop_steps() const { return stop_steps_; }
  const SafetyParams& params() const { return params_; }

 private:
  ScaraParams arm_;
  SafetyParams params_;
  double v_pfl_ = 0.0;
  double scale_ = 0.0;  // nothing seen yet: the arm does not move
  double separation_ = INFINITY;
  double protective_ = 0.0;
  bool stopped_ = false;
  int64_t stop_steps_ = 0;
};

}  // namespace hrc::robot
