#pragma once
/// @file Speed and separation monitoring of the arm around the worker's wrist
/// (paper 000 §IV: the worker's safety first; ISO/TS 15066 speed and separation
/// monitoring): the reference's progress is scaled down inside a slow-down band and
/// stopped once the protective separation distance would be breached.

#include <Eigen/Core>
#include <string>

#include "robot/params.h"

namespace hrc::robot {

/// Distances and speeds of the monitor.
struct SafetyParams {
  /// C: the distance the arm must never be within of the wrist while moving [m].
  double separation_m = 0.05;
  /// Width of the slow-down band beyond the protective distance [m]; at its outer edge
  /// the arm runs at full speed, at its inner edge it stops.
  double slowdown_band_m = 0.20;
  /// v_h: bound on the wrist's speed toward the arm [m/s]. The default suits a worker
  /// at the bench of this compact cell (stations 0.3 m apart); ISO/TS 15066's 1.6 m/s
  /// for a walking body makes S_p ≈ 0.5 m, and the arm then stops whenever the worker is
  /// at WS2.
  double human_speed_mps = 0.5;
  /// T_r: reaction time of the monitor, one control period [s].
  double reaction_time_s = 0.001;
  /// T_s: bound on the time the arm takes to stop once its reference freezes [s].
  double stopping_time_s = 0.25;
  /// Radius of the arm links' capsules around their centre lines [m].
  double link_radius_m = 0.04;
  /// Extra radius at the tool while an object is held [m].
  double held_object_radius_m = 0.05;
  /// Fastest rise of the speed scale when the worker moves away [1/s].
  double resume_rate_per_s = 2.0;

  /// Throws ModelError naming the first invalid field and what to change.
  void validate() const;
  std::string to_string() const;
};

/// Closest point of the arm to a point: the distance from `point` [m] to the surface of
/// the links' capsules (negative inside) and the speed of the arm at the closest point
/// [m/s] (from q̇).
struct ArmProximity {
  double distance_m;
  double closest_speed_mps;
  double max_speed_mps;  ///< fastest point of the arm (joints and tool) [m/s]
};

/// Distance from `point` [m] to the arm at q [rad] moving at qd [rad/s].
ArmProximity arm_proximity(const ScaraParams& arm, const SafetyParams& safety,
                           const Eigen::Vector3d& q, const Eigen::Vector3d& qd,
                           const Eigen::Vector3d& point, bool holding);

/// Speed-and-separation monitor. Each period it computes the protective separation
/// distance S_p = v_h (T_r + T_s) + v_r T_r + v_r T_s + C (ISO/TS 15066 §5.5.4, with the
/// arm's stopping distance bounded by v_r T_s) and scales the reference's progress by
/// clamp((d − S_p) / band, 0, 1); 0 freezes the reference.
class SpeedSeparationMonitor {
 public:
  /// Throws ModelError for invalid parameters.
  SpeedSeparationMonitor(const ScaraParams& arm, const SafetyParams& params);

  /// Updates with the wrist at `wrist` [m] (cell frame) and the arm's state; returns the
  /// speed scale in [0, 1]. A non-finite wrist (worker not seen) stops the arm. `dt` is
  /// the control period [s].
  double update(const Eigen::Vector3d& wrist, const Eigen::Vector3d& q, const Eigen::Vector3d& qd,
                bool holding, double dt);
  /// No worker in the cell: the scale rises back to 1 at the resume rate.
  double update_clear(double dt);

  /// The last speed scale.
  double speed_scale() const { return scale_; }
  /// The last distance from the arm to the wrist [m] (infinity when clear).
  double separation_m() const { return separation_; }
  /// The last protective separation distance S_p [m].
  double protective_distance_m() const { return protective_; }
  const SafetyParams& params() const { return params_; }

 private:
  ScaraParams arm_;
  SafetyParams params_;
  double scale_ = 1.0;
  double separation_ = INFINITY;
  double protective_ = 0.0;
};

}  // namespace hrc::robot
