#pragma once
/// @file The publishable state of the arm and its controller: the fields of
/// lcmtypes/hrc/robot_state_t.lcm as a plain struct.

#include <Eigen/Core>
#include <cmath>
#include <cstdint>

namespace hrc::robot {

/// State of the SCARA arm, its controller and its task (paper 001 §V.B eq. (2)).
struct RobotState {
  int64_t utime = 0;                               ///< simulated time [us]
  Eigen::Vector3d q = Eigen::Vector3d::Zero();     ///< joint angles [rad]
  Eigen::Vector3d qd = Eigen::Vector3d::Zero();    ///< joint rates [rad/s]
  Eigen::Vector3d tau = Eigen::Vector3d::Zero();   ///< commanded joint torques [N m]
  Eigen::Vector3d y = Eigen::Vector3d::Zero();     ///< tool pose (x [m], y [m], α [rad])
  Eigen::Vector3d y_ref = Eigen::Vector3d::Zero(); ///< reference y_r
  Eigen::Vector3d wrench = Eigen::Vector3d::Zero();///< contact wrench (fx [N], fy [N], nz [N m])
  int task = 0;           ///< task being executed, 0 when idle
  int motion = -1;        ///< index of the motion within the task, −1 when idle
  bool holding = false;   ///< an object is grasped
  double speed_scale = 1.0;    ///< speed-and-separation scaling in [0, 1]
  double separation_m = INFINITY;  ///< distance from the arm to the worker's wrist [m]
};

}  // namespace hrc::robot
