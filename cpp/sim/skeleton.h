#pragma once
/// @file A rigid standing body posed around a given right-wrist position, in the COCO-18
/// joint order of the RealSense skeleton SDK (paper 000 §III.A; lcmtypes/hrc/skeleton_t).

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>

#include "common/skeleton.h"

namespace hrc::sim {

/// Name of joint `index` ("nose", "neck", "r_shoulder", ...); throws InputError if not 0..17.
const char* joint_name(int index);

/// Joint positions in the cell frame [m], one row per joint (row-major for numpy).
using JointPositions = Eigen::Matrix<double, kNumSkeletonJoints, 3, Eigen::RowMajor>;
/// Per-joint confidence in [0, 1].
using JointConfidence = Eigen::Matrix<float, kNumSkeletonJoints, 1>;

/// The bones whose lengths the body keeps fixed: pairs of joint indices.
const std::array<std::array<int, 2>, 17>& skeleton_bones();

/// Body dimensions and where the worker stands. A plain struct; validate() checks it.
struct BodyModel {
  double upper_arm = 0.30;    ///< shoulder to elbow [m]
  double forearm = 0.27;      ///< elbow to wrist [m]
  double hip_height = 0.92;   ///< hip joints above the floor [m]
  double thigh = 0.44;        ///< hip to knee [m]
  double shin = 0.42;         ///< knee to ankle [m]
  double torso = 0.50;        ///< hip centre to neck [m]
  double shoulder_half_width = 0.18;  ///< neck to each shoulder, sideways [m]
  double hip_half_width = 0.10;       ///< hip centre to each hip joint [m]
  double stand_y = -0.50;     ///< y of the hip centre when not stepping forward [m]
  double step_follow = 0.5;   ///< fraction of the wrist's x the body steps sideways [-]
  double max_lean = 1.2;      ///< largest forward lean of the torso [rad]

  /// Throws ModelError naming the field for non-positive or non-finite lengths.
  void validate() const;
};

/// The body posed so that its right wrist is exactly at `wrist` [m]: the body steps
/// sideways after the hand, turns towards it and leans forward (stepping towards the
/// table if leaning is not enough) until the hand is within 95 % of the arm's reach; the
/// elbow comes from the 2-link arm's inverse kinematics with the elbow pointing outward
/// and down. Every bone of skeleton_bones() keeps its length. Throws InputError if
/// `wrist` is not finite.
JointPositions pose_body(const BodyModel& body, const Eigen::Vector3d& wrist);

}  // namespace hrc::sim
