#include "robot/kinematics.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "common/checks.h"
#include "common/error.h"

namespace hrc::robot {
double wrap_angle(double a) {
  a = std::remainder(a, 2.0 * M_PI);
  return a <= -M_PI ? a + 2.0 * M_PI : a;
}

// paper 001 §V.B: y = [x, y, α]ᵀ with α = θ1 + θ2 + θ3.
Eigen::Vector3d forward_kinematics(const ScaraParams& arm, const Eigen::Vector3d& q) {
  require_finite(q, "joint angles q [rad]");
  const Eigen::Vector3d& l = arm.link_length;
  const double a1 = q(0), a12 = q(0) + q(1), a123 = a12 + q(2);
  return {arm.base_position.x() + l(0) * std::cos(a1) + l(1) * std::cos(a12) +
              l(2) * std::cos(a123),
          arm.base_position.y() + l(0) * std::sin(a1) + l(1) * std::sin(a12) +
              l(2) * std::sin(a123),
          a123};
}

// paper 001 §V.B: J = ∂y/∂qᵀ.
Eigen::Matrix3d jacobian(const ScaraParams& arm, const Eigen::Vector3d& q) {
  require_finite(q, "joint angles q [rad]");
  const Eigen::Vector3d& l = arm.link_length;
  const double a1 = q(0), a12 = q(0) + q(1), a123 = a12 + q(2);
  const double s3 = l(2) * std::sin(a123), c3 = l(2) * std::cos(a123);
  const double s2 = l(1) * std::sin(a12) + s3, c2 = l(1) * std::cos(a12) + c3;
  const double s1 = l(0) * std::sin(a1) + s2, c1 = l(0) * std::cos(a1) + c2;
  Eigen::Matrix3d J;
  J << -s1, -s2, -s3, c1, c2, c3, 1.0, 1.0, 1.0;
  return J;
}

Eigen::Vector3d inverse_kinematics(const ScaraParams& arm, const Eigen::Vector3d& y,
                                   int elbow_sign) {
  require_finite(y, "tool pose y (x [m], y [m], alpha [rad])");
  if (elbow_sign != 1 && elbow_sign != -1) {
    throw InputError("elbow_sign " + std::to_string(elbow_sign) + " must be +1 or -1");
  }
  const Eigen::Vector3d& l = arm.link_length;
  const double wx = y(0) - arm.base_position.x() - l(2) * std::cos(y(2));
  const double wy = y(1) - arm.base_position.y() - l(2) * std::sin(y(2));
  const double r2 = wx * wx + wy * wy;
  const double c2 = (r2 - l(0) * l(0) - l(1) * l(1)) / (2.0 * l(0) * l(1));
  if (c2 > 1.0 + 1e-12 || c2 < -1.0 - 1e-12) {
    std::ostringstream os;
    os << "tool pose (" << y.transpose() << ") is out of reach: its wrist point is "
       << std::sqrt(r2) << " m from the base, the arm reaches " << std::abs(l(0) - l(1))
       << " to " << l(0) + l(1) << " m; move the target or change alpha";
    throw InputError(os.str());
  }
  const double t2 = elbow_sign * std::acos(std::clamp(c2, -1.0, 1.0));
  const double t1 =
      std::atan2(wy, wx) - std::atan2(l(1) * std::sin(t2), l(0) + l(1) * std::cos(t2));
  const double w1 = wrap_angle(t1);
  return {w1, t2, wrap_angle(y(2) - w1 - t2)};
}

Eigen::Vector3d inverse_kinematics_near(const ScaraParams& arm, const Eigen::Vector3d& y,
                                        const Eigen::Vector3d& q_near) {
  require_finite(q_near, "reference joint angles q_near [rad]");
  Eigen::Vector3d best;
  double best_d = INFINITY;
  for (int sign : {1, -1}) {
    Eigen::Vector3d q = inverse_kinematics(arm, y, sign);
    q(0) = q_near(0) + wrap_angle(q(0) - q_near(0));
    q(2) = y(2) - q(0) - q(1);  // keeps α = θ1 + θ2 + θ3 exactly, not modulo 2π
    const double d = (q - q_near).squaredNorm();
    if (d < best_d) {
      best_d = d;
      best = q;
    }
  }
  return best;
}

Eigen::Vector3d home_pose(const ScaraParams& arm) {
  const double r = std::min(0.30, 0.9 * arm.max_reach());
  return {arm.base_position.x(), arm.base_position.y() + r, M_PI / 2};
}

Eigen::Vector3d home_joint_angles(const ScaraParams& arm) {
  return inverse_kinematics(arm, home_pose(arm), 1);
}

std::array<Eigen::Vector3d, kNumJoints + 1> joint_points(const ScaraParams& arm,
                                                         const Eigen::Vector3d& q) {
  require_finite(q, "joint angles q [rad]");
  std::array<Eigen::Vector3d, kNumJoints + 1> p;
  p[0] = arm.base_position;
  double a = 0.0;
  for (int i = 0; i < kNumJoints; ++i) {
    a += q(i);
    p[i + 1] = p[i] + arm.link_length(i) * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0);
  }
  return p;
}

}  // namespace hrc::robot
