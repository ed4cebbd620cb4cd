// The free-flying dual-arm robot (paper 001 §II–III): kinematics against Bullet,
// momentum conservation of the floating base, berthing, the member's press force
// against K_P (y − y_r), and the whole assembly.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/error.h"
#include "robot/kinematics.h"
#include "space/truss_robot.h"

namespace hrc::space {
namespace {

TEST(FreeFlyingRobot, KinematicsMatchBulletOnAMovedBase) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 8; ++trial) {
    const Eigen::Vector3d base(u(rng), u(rng), 3.0 * u(rng));
    FreeFlyingRobot dut(FreeFlyerParams{}, base, Eigen::Vector3d(u(rng), u(rng), u(rng)),
                        Eigen::Vector3d(u(rng), u(rng), u(rng)));
    EXPECT_LT((dut.base_pose() - base).norm(), 1e-12);
    for (int arm : {kRightArm, kLeftArm}) {
      EXPECT_LT((dut.tool_pose(arm).head<2>() - dut.tool_point_bullet(arm)).norm(), 1e-12);
    }
  }
}

TEST(FreeFlyingRobot, InternalTorquesKeepTheCentreOfMassAndMoveTheBase) {
  // No external force: the centre of mass stays where it is (momentum zero) while the
  // base recoils from the arms' motion (paper 001 §III: "the satellite vehicle is moved
  // by the reaction of the arm motion").
  FreeFlyingRobot dut(FreeFlyerParams{}, Eigen::Vector3d(0.1, -0.2, 0.3),
                      Eigen::Vector3d(0.3, 0.8, -0.5), Eigen::Vector3d(-0.4, -0.9, 0.4));
  const Eigen::Vector2d com0 = dut.center_of_mass();
  const Eigen::Vector3d base0 = dut.base_pose();
  dut.set_joint_torque(kRightArm, Eigen::Vector3d(4.0, -2.0, 0.5));
  dut.set_joint_torque(kLeftArm, Eigen::Vector3d(-3.0, 1.5, -0.3));
  dut.step(1500);
  // Semi-implicit Euler at 1 kHz: the centre of mass drifts by well under 0.1 mm.
  EXPECT_LT((dut.center_of_mass() - com0).norm(), 2e-4);
  EXPECT_GT((dut.base_pose() - base0).norm(), 0.01);
  EXPECT_NEAR(dut.time_s(), 1.5, 1e-12);
}

TEST(FreeFlyingRobot, ControllerReachesAWorldTargetOnTheFloatingBase) {
  FreeFlyerParams p;
  robot::ScaraParams r = p.arm;
  r.base_position << p.mount_right, 0.0;
  FreeFlyingRobot dut(p, Eigen::Vector3d::Zero(),
                      robot::inverse_kinematics(r, Eigen::Vector3d(0.5, -0.15, 0.0), 1),
                      Eigen::Vector3d(0.2, 0.6, 0.3));
  const Eigen::Vector3d target(0.62, -0.25, 0.2);
  dut.set_reference(kRightArm, target);
  dut.step(4000);
  EXPECT_LT((dut.tool_pose(kRightArm) - target).head<2>().norm(), 1e-3);
  EXPECT_LT(dut.base_velocity().norm(), 5e-3);
  EXPECT_GT(dut.base_pose().head<2>().norm(), 1e-3) << "the base recoiled";
}

TEST(TrussAssembly, BerthsInstallsAndPressesWithKpTimesError) {
  const TrussResult r = run_truss_assembly(FreeFlyerParams{}, 10.0);
  EXPECT_TRUE(r.berthed);
  EXPECT_TRUE(r.installed);
  EXPECT_LT(r.com_drift_m, 1e-4) << "momentum is conserved while free-floating";
  EXPECT_GT(r.base_drift_m, 0.005) << "the base reacts to the reach";
  // At rest in the notch the wall's push balances the controller: K_P (y − y_r) ≈ −10 N.
  EXPECT_NEAR(r.press_force_expected_n, -10.0, 1.0);
  EXPECT_NEAR(r.press_force_n, r.press_force_expected_n, 0.05 * 10.0);
  ASSERT_FALSE(r.samples.empty());
  EXPECT_EQ(r.samples.back().phase, kLatched);
  EXPECT_THROW(run_truss_assembly(FreeFlyerParams{}, -1.0), InputError);
}

TEST(FreeFlyingRobot, BadInputThrows) {
  FreeFlyingRobot dut(FreeFlyerParams{}, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                      Eigen::Vector3d::Zero());
  EXPECT_THROW(dut.q(2), InputError);
  const int box = dut.add_static_box(Eigen::Vector2d(2.0, 0.0), Eigen::Vector2d(0.1, 0.1));
  EXPECT_THROW(dut.berth(kRightArm, box), InputError);  // far away
  EXPECT_THROW(dut.berth(kRightArm, 7), InputError);
  FreeFlyerParams p;
  p.base_mass_kg = 0.0;
  EXPECT_THROW(p.validate(), ModelError);
}

}  // namespace
}  // namespace hrc::space
