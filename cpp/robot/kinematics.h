#pragma once
/// @file Planar kinematics of the 3-link SCARA arm (paper 001 §V.B): joint angles
/// q = (θ1, θ2, θ3) [rad] to the manipulation variables y = (x, y, α) of the tool point,
/// α = θ1 + θ2 + θ3 [rad], (x, y) in the cell frame [m].

#include <Eigen/Core>
#include <array>

#include "robot/params.h"

namespace hrc::robot {

/// Tool pose y = (x [m], y [m], α [rad]) for joint angles q [rad] (paper 001 §V.B).
/// Throws InputError if q is not finite.
Eigen::Vector3d forward_kinematics(const ScaraParams& arm, const Eigen::Vector3d& q);

/// Analytic Jacobian J = ∂y/∂qᵀ [m/rad in rows x, y; 1 in row α].
/// Throws InputError if q is not finite.
Eigen::Matrix3d jacobian(const ScaraParams& arm, const Eigen::Vector3d& q);

/// Joint angles [rad] that put the tool at y = (x [m], y [m], α [rad]). `elbow_sign` +1
/// takes θ2 ≥ 0 (elbow to the right of the base→wrist line seen from above), −1 θ2 ≤ 0.
/// θ1 and θ3 are wrapped to (−π, π]. Throws InputError if y is not finite, the wrist
/// point is out of reach, or elbow_sign is not ±1.
Eigen::Vector3d inverse_kinematics(const ScaraParams& arm, const Eigen::Vector3d& y,
                                   int elbow_sign = 1);

/// Inverse kinematics choosing the elbow branch closest to `q_near` [rad], θ1 unwrapped
/// to lie within π of q_near(0) and θ3 = α − θ1 − θ2 exactly (no wrapping of α).
Eigen::Vector3d inverse_kinematics_near(const ScaraParams& arm, const Eigen::Vector3d& y,
                                        const Eigen::Vector3d& q_near);

/// Joint positions in the cell frame [m] at the arm plane's height: joint 1 (base),
/// joint 2, joint 3 and the tool point.
std::array<Eigen::Vector3d, kNumJoints + 1> joint_points(const ScaraParams& arm,
                                                         const Eigen::Vector3d& q);

/// The arm's rest pose: tool 0.30 m from the base along +y (away from the worker),
/// pointing +y: (x [m], y [m], α [rad]).
Eigen::Vector3d home_pose(const ScaraParams& arm);

/// Joint angles of home_pose (elbow branch +1) [rad].
Eigen::Vector3d home_joint_angles(const ScaraParams& arm);

/// Wraps an angle to (−π, π] [rad].
double wrap_angle(double a);

}  // namespace hrc::robot
