// Kinematics of the 3-link SCARA arm (paper 001 §V.B): known answers, the Jacobian
// against finite differences and against Bullet's link transforms, inverse kinematics.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/error.h"
#include "robot/kinematics.h"
#include "common/cell.h"
#include "robot/scara_world.h"

namespace hrc::robot {
namespace {

ScaraParams unit_arm() {
  ScaraParams p;
  p.link_length = {1.0, 0.5, 0.25};
  p.base_position = {0.0, 0.0, 1.0};
  p.link_width = 0.05;
  return p;
}

TEST(Kinematics, StraightArmPointsAlongX) {
  const ScaraParams arm = unit_arm();
  const Eigen::Vector3d y = forward_kinematics(arm, Eigen::Vector3d::Zero());
  EXPECT_NEAR(y(0), 1.75, 1e-12);
  EXPECT_NEAR(y(1), 0.0, 1e-12);
  EXPECT_NEAR(y(2), 0.0, 1e-12);
}

TEST(Kinematics, RightAngles) {
  const ScaraParams arm = unit_arm();
  // θ1 = 90°: the straight arm points along +y.
  Eigen::Vector3d y = forward_kinematics(arm, Eigen::Vector3d(M_PI / 2, 0, 0));
  EXPECT_NEAR(y(0), 0.0, 1e-12);
  EXPECT_NEAR(y(1), 1.75, 1e-12);
  EXPECT_NEAR(y(2), M_PI / 2, 1e-12);
  // Elbow at 90°: link 1 along x, links 2 and 3 along +y.
  y = forward_kinematics(arm, Eigen::Vector3d(0, M_PI / 2, 0));
  EXPECT_NEAR(y(0), 1.0, 1e-12);
  EXPECT_NEAR(y(1), 0.75, 1e-12);
  EXPECT_NEAR(y(2), M_PI / 2, 1e-12);
  // Square hook: x, +y, −x.
  y = forward_kinematics(arm, Eigen::Vector3d(0, M_PI / 2, M_PI / 2));
  EXPECT_NEAR(y(0), 0.75, 1e-12);
  EXPECT_NEAR(y(1), 0.5, 1e-12);
  EXPECT_NEAR(y(2), M_PI, 1e-12);
}

TEST(Kinematics, JacobianKnownAnswerStraightArm) {
  const ScaraParams arm = unit_arm();
  const Eigen::Matrix3d J = jacobian(arm, Eigen::Vector3d::Zero());
  Eigen::Matrix3d expected;
  expected << 0, 0, 0, 1.75, 0.75, 0.25, 1, 1, 1;
  EXPECT_LT((J - expected).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Kinematics, JacobianMatchesFiniteDifferencesSeededSweep) {
  const ScaraParams arm;
  std::mt19937_64 rng(20240501);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d q(angle(rng), angle(rng), angle(rng));
    const Eigen::Matrix3d J = jacobian(arm, q);
    const double h = 1e-6;
    for (int j = 0; j < 3; ++j) {
      Eigen::Vector3d dq = Eigen::Vector3d::Zero();
      dq(j) = h;
      const Eigen::Vector3d fd =
          (forward_kinematics(arm, q + dq) - forward_kinematics(arm, q - dq)) / (2 * h);
      EXPECT_LT((J.col(j) - fd).cwiseAbs().maxCoeff(), 1e-8) << "trial " << trial;
    }
  }
}

TEST(Kinematics, ForwardKinematicsMatchesBulletLinkTransforms) {
  ScaraWorld dut;
  const ScaraParams& arm = dut.params();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d q(angle(rng), angle(rng), angle(rng));
    dut.set_joint_state(q, Eigen::Vector3d::Zero());
    const Eigen::Vector3d y = forward_kinematics(arm, q);
    const Eigen::Vector3d tool = dut.tool_point_bullet();
    EXPECT_NEAR(tool.x(), y(0), 1e-9);
    EXPECT_NEAR(tool.y(), y(1), 1e-9);
    EXPECT_NEAR(tool.z(), arm.base_position.z(), 1e-9);
    // The end effector's x axis points along α.
    const Eigen::Vector3d axis = dut.link_transform(2).linear().col(0);
    EXPECT_NEAR(std::atan2(axis.y(), axis.x()), wrap_angle(y(2)), 1e-9);
    // Every joint point agrees with Bullet's link frames.
    const auto pts = joint_points(arm, q);
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3d start =
          dut.link_transform(i) * Eigen::Vector3d(-0.5 * arm.link_length(i), 0, 0);
      EXPECT_LT((start - pts[i]).norm(), 1e-9) << "link " << i;
    }
  }
}

TEST(Kinematics, JacobianMatchesBulletVelocities) {
  // The tool velocity Bullet integrates over one free step equals J q̇.
  ScaraWorld dut;
  const Eigen::Vector3d q(0.3, 1.2, -0.7), qd(0.5, -0.4, 0.9);
  dut.set_joint_state(q, qd);
  const Eigen::Vector3d tool0 = dut.tool_point_bullet();
  dut.set_joint_torque(Eigen::Vector3d::Zero());
  dut.step(1);
  const Eigen::Vector3d v = (dut.tool_point_bullet() - tool0) / dut.dt();
  const Eigen::Vector3d qd_mid = 0.5 * (qd + dut.qd());
  const Eigen::Vector3d jv = jacobian(dut.params(), 0.5 * (q + dut.q())) * qd_mid;
  EXPECT_NEAR(v.x(), jv(0), 2e-3);
  EXPECT_NEAR(v.y(), jv(1), 2e-3);
}

TEST(Kinematics, InverseKinematicsRoundTripSeededSweep) {
  const ScaraParams arm;
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI);
  std::uniform_real_distribution<double> elbow(0.2, 2.8);
  for (int trial = 0; trial < 200; ++trial) {
    const int sign = trial % 2 ? 1 : -1;
    const Eigen::Vector3d q(angle(rng), sign * elbow(rng), angle(rng));
    const Eigen::Vector3d y = forward_kinematics(arm, q);
    const Eigen::Vector3d q_ik = inverse_kinematics(arm, y, sign);
    const Eigen::Vector3d y_ik = forward_kinematics(arm, q_ik);
    EXPECT_LT((y_ik.head<2>() - y.head<2>()).norm(), 1e-9);
    EXPECT_NEAR(wrap_angle(y_ik(2) - y(2)), 0.0, 1e-9);
    EXPECT_NEAR(q_ik(1), q(1), 1e-7);
    const Eigen::Vector3d q_near = inverse_kinematics_near(arm, y, q);
    EXPECT_LT((q_near - q).cwiseAbs().maxCoeff(), 1e-6);
  }
}

TEST(Kinematics, BadInputThrows) {
  const ScaraParams arm;
  EXPECT_THROW(forward_kinematics(arm, Eigen::Vector3d(NAN, 0, 0)), InputError);
  EXPECT_THROW(jacobian(arm, Eigen::Vector3d(0, INFINITY, 0)), InputError);
  // Beyond reach.
  EXPECT_THROW(inverse_kinematics(arm, Eigen::Vector3d(5.0, 0.6, 0.0)), InputError);
  EXPECT_THROW(inverse_kinematics(arm, Eigen::Vector3d(0.0, 0.9, 0.0), 0), InputError);
  try {
    inverse_kinematics(arm, Eigen::Vector3d(5.0, 0.6, 0.0));
    FAIL() << "a target 5 m away was reached";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("out of reach"), std::string::npos);
  }
}

TEST(Kinematics, CellStationsAreComfortablyReachable) {
  // Every robot station of the cell is reachable with the tool pointing radially out and
  // the wrist well inside the annulus [|l1 − l2|, l1 + l2].
  const ScaraParams arm;
  const CellLayout cell;
  for (Station s : {Station::kWs1, Station::kWs3, Station::kWs4, Station::kStorage}) {
    const Eigen::Vector2d d = cell.position(s).head<2>() - arm.base_position.head<2>();
    const double alpha = std::atan2(d.y(), d.x());
    const Eigen::Vector3d y(cell.position(s).x(), cell.position(s).y(), alpha);
    const double wrist = d.norm() - arm.link_length(2);
    EXPECT_GT(wrist, std::abs(arm.link_length(0) - arm.link_length(1)) + 0.1) << station_name(s);
    EXPECT_LT(wrist, arm.link_length(0) + arm.link_length(1) - 0.05) << station_name(s);
    EXPECT_NO_THROW(inverse_kinematics(arm, y)) << station_name(s);
  }
}

}  // namespace
}  // namespace hrc::robot
