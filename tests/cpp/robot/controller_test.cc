// Task-space PD control (paper 001 §V.B eq. (2)): the torque law, reaching targets,
// the measured contact wrench against K_P (y − y_r) at rest, idle skipping.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/error.h"
#include "robot/controller.h"
#include "robot/kinematics.h"
#include "robot/scara_world.h"

namespace hrc::robot {
namespace {

TEST(Controller, TorqueIsJacobianTransposePd) {
  const ScaraParams arm;
  const ControllerParams gains;
  TaskSpaceController dut(arm, gains);
  const Eigen::Vector3d q(0.4, 1.1, -0.6), qd(0.2, -0.3, 0.5);
  const Eigen::Vector3d y_r = forward_kinematics(arm, q) + Eigen::Vector3d(0.01, -0.02, 0.03);
  dut.set_reference(y_r);
  const Eigen::Vector3d expected =
      -jacobian(arm, q).transpose() * gains.k_p * (forward_kinematics(arm, q) - y_r) -
      gains.k_d * qd;
  EXPECT_LT((dut.torque(q, qd) - expected).cwiseAbs().maxCoeff(), 1e-12);
  // At the reference and at rest the torque vanishes.
  dut.set_reference(forward_kinematics(arm, q));
  EXPECT_LT(dut.torque(q, Eigen::Vector3d::Zero()).norm(), 1e-12);
  // A 1 cm error in x under K_P = 2000 N/m is a 20 N pull at the tool.
  dut.set_reference(forward_kinematics(arm, q) + Eigen::Vector3d(0.01, 0, 0));
  const Eigen::Vector3d tau = dut.torque(q, Eigen::Vector3d::Zero());
  const Eigen::Vector3d f = jacobian(arm, q).transpose().inverse() * tau;
  EXPECT_NEAR(f(0), 20.0, 1e-9);
  EXPECT_NEAR(f(1), 0.0, 1e-9);
  EXPECT_NEAR(f(2), 0.0, 1e-9);
}

TEST(Controller, MinimumJerkProfile) {
  EXPECT_DOUBLE_EQ(minimum_jerk(0.0)(0), 0.0);
  EXPECT_DOUBLE_EQ(minimum_jerk(1.0)(0), 1.0);
  EXPECT_DOUBLE_EQ(minimum_jerk(0.5)(0), 0.5);
  EXPECT_DOUBLE_EQ(minimum_jerk(0.5)(1), 1.875);  // peak rate 15/8
  EXPECT_DOUBLE_EQ(minimum_jerk(0.0)(1), 0.0);
  EXPECT_DOUBLE_EQ(minimum_jerk(1.0)(1), 0.0);
}

TEST(Controller, ReachesTargetsFromSeededStarts) {
  const ScaraParams arm;
  std::mt19937_64 rng(1234);
  std::uniform_real_distribution<double> radius(0.30, 0.70), bearing(-1.4, 4.5),
      dalpha(-0.6, 0.6);
  auto random_pose = [&] {
    const double r = radius(rng), b = bearing(rng);
    return Eigen::Vector3d(arm.base_position.x() + r * std::cos(b),
                           arm.base_position.y() + r * std::sin(b), b + dalpha(rng));
  };
  for (int trial = 0; trial < 12; ++trial) {
    const Eigen::Vector3d start = random_pose(), target = random_pose();
    ScaraWorld world(arm, inverse_kinematics(arm, start, trial % 2 ? 1 : -1));
    TaskSpaceController dut(arm, ControllerParams{});
    dut.set_reference(world.y());
    dut.move_to(target, 2.5, PathShape::kPolar);
    dut.run(world, 2500);
    EXPECT_FALSE(dut.motion_active());
    dut.run(world, 1000);
    const Eigen::Vector3d err = world.y() - target;
    EXPECT_LT(err.head<2>().norm(), 0.002) << "trial " << trial;
    EXPECT_LT(std::abs(wrap_angle(err(2))), M_PI / 180) << "trial " << trial;
    EXPECT_LT(world.qd().norm(), 0.01) << "trial " << trial;
  }
}

TEST(Controller, IncrementsMoveTheReference) {
  // paper 001 §V.B: y_r(i+1) = y_r(i) + δy_r(i).
  const ScaraParams arm;
  ScaraWorld world(arm);
  TaskSpaceController dut(arm, ControllerParams{});
  dut.set_reference(world.y());
  const Eigen::Vector3d y0 = world.y();
  const Eigen::Vector3d dy(0.0005, -0.0002, 0.001);
  for (int i = 0; i < 100; ++i) {
    dut.apply_increment(dy);
    dut.step(world);
  }
  EXPECT_LT((dut.y_ref() - (y0 + 100 * dy)).norm(), 1e-12);
  dut.run(world, 1500);
  EXPECT_LT((world.y() - dut.y_ref()).head<2>().norm(), 0.002);
  dut.move_to(y0, 1.0);
  EXPECT_THROW(dut.apply_increment(dy), InputError);
  EXPECT_THROW(dut.apply_increment(Eigen::Vector3d(NAN, 0, 0)), InputError);
}

// Static push on a wall: at rest τ = −Jᵀ K_P (y − y_r) balances the contact wrench w,
// Jᵀ w = −τ, so w = K_P (y − y_r) (paper 001 §V.B: f_x, f_y, n_z of the state).
struct PushCase {
  const char* name;
  Eigen::Vector3d contact_pose;  // tool on the wall face
  Eigen::Vector3d push;          // y_r − contact pose
  Eigen::Vector3d wall_center, wall_half;
};

void check_push(const PushCase& c) {
  const ScaraParams arm;
  const Eigen::Vector3d approach =
      c.contact_pose - 0.04 * c.push.head<2>().normalized().homogeneous().eval().cwiseProduct(
                                  Eigen::Vector3d(1, 1, 0));
  // The elbow branch that keeps links 1 and 2 farthest from the wall.
  Eigen::Vector3d q0;
  double best = -1;
  for (int sign : {1, -1}) {
    const Eigen::Vector3d q = inverse_kinematics(arm, approach, sign);
    const double d = (joint_points(arm, q)[1] - c.wall_center).head<2>().norm();
    if (d > best) {
      best = d;
      q0 = q;
    }
  }
  ScaraWorld world(arm, q0);
  world.add_wall(c.wall_center, c.wall_half);
  ControllerParams gains;
  TaskSpaceController dut(arm, gains);
  dut.set_reference(world.y());
  dut.move_to(c.contact_pose + c.push, 1.0, PathShape::kLinear);
  dut.run(world, 3000);
  Eigen::Vector3d wrench = Eigen::Vector3d::Zero(), expected = Eigen::Vector3d::Zero();
  const int n = 200;
  for (int i = 0; i < n; ++i) {
    dut.step(world);
    wrench += world.wrench() / n;
    expected += gains.k_p * (world.y() - dut.y_ref()) / n;
  }
  EXPECT_GT(world.end_effector_contacts(), 0) << c.name;
  EXPECT_LT(world.qd().norm(), 1e-3) << c.name;
  const double scale = expected.head<2>().norm();
  EXPECT_GT(scale, 5.0) << c.name;
  for (int k = 0; k < 3; ++k) {
    const double tol = std::max(0.01 * std::abs(expected(k)), k < 2 ? 0.002 * scale : 0.002);
    EXPECT_NEAR(wrench(k), expected(k), tol) << c.name << " component " << k;
  }
}

TEST(Controller, WallPushWrenchEqualsStiffnessTimesErrorFx) {
  // Tool pointing +x onto a wall whose face is the plane x = 0.45.
  check_push({"fx", Eigen::Vector3d(0.45, 0.45, 0.0), Eigen::Vector3d(0.01, 0, 0),
              Eigen::Vector3d(0.50, 0.45, 0.95), Eigen::Vector3d(0.05, 0.15, 0.2)});
}

TEST(Controller, WallPushWrenchEqualsStiffnessTimesErrorFy) {
  // Tool pointing −y onto a wall whose face is the plane y = 0.30.
  check_push({"fy", Eigen::Vector3d(0.20, 0.30, -M_PI / 2), Eigen::Vector3d(0, -0.008, 0),
              Eigen::Vector3d(0.20, 0.25, 0.95), Eigen::Vector3d(0.15, 0.05, 0.2)});
}

TEST(Controller, WallPushWrenchEqualsStiffnessTimesErrorNz) {
  // Pushing flat onto the face while the reference turns α: the face's two edges carry
  // a couple n_z about the tool point.
  check_push({"nz", Eigen::Vector3d(0.45, 0.45, 0.0), Eigen::Vector3d(0.012, 0, 0.006),
              Eigen::Vector3d(0.50, 0.45, 0.95), Eigen::Vector3d(0.05, 0.15, 0.2)});
}

TEST(Controller, IdleSkipMatchesSteppedPhysics) {
  const ScaraParams arm;
  const Eigen::Vector3d target(0.30, 0.30, -0.8);
  ScaraWorld skipped(arm), stepped(arm);
  TaskSpaceController a(arm, ControllerParams{}), b(arm, ControllerParams{});
  b.set_idle_skip(false);
  for (auto* c : {&a, &b}) c->set_reference(home_pose(arm));
  a.move_to(target, 1.5);
  b.move_to(target, 1.5);
  a.run(skipped, 6000);
  b.run(stepped, 6000);
  EXPECT_GT(a.skipped_steps(), 2000);
  EXPECT_EQ(b.skipped_steps(), 0);
  EXPECT_LT(skipped.physics_step_count(), stepped.physics_step_count());
  EXPECT_EQ(skipped.step_count(), stepped.step_count());
  EXPECT_LT((skipped.q() - stepped.q()).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT((skipped.y() - stepped.y()).head<2>().norm(), 1e-4);
  EXPECT_LT((skipped.qd() - stepped.qd()).cwiseAbs().maxCoeff(), 2e-3);
  // A new motion wakes the arm up and both end at the same place.
  a.move_to(home_pose(arm), 1.5);
  b.move_to(home_pose(arm), 1.5);
  a.run(skipped, 3000);
  b.run(stepped, 3000);
  EXPECT_LT((skipped.y() - stepped.y()).head<2>().norm(), 1e-4);
  EXPECT_LT((skipped.y() - home_pose(arm)).head<2>().norm(), 0.002);
}

TEST(Controller, BadParametersThrowModelError) {
  const ScaraParams arm;
  ControllerParams p;
  p.k_p(0, 0) = -1.0;
  EXPECT_THROW(TaskSpaceController(arm, p), ModelError);
  p = ControllerParams{};
  p.k_p(0, 1) = 5.0;  // not symmetric
  EXPECT_THROW(p.validate(), ModelError);
  p = ControllerParams{};
  p.k_d(2, 2) = -0.1;
  EXPECT_THROW(p.validate(), ModelError);
  p = ControllerParams{};
  p.k_d(1, 1) = NAN;
  EXPECT_THROW(p.validate(), ModelError);
  p = ControllerParams{};
  p.control_rate_hz = 10.0;
  EXPECT_THROW(p.validate(), ModelError);
  ScaraParams a;
  a.link_length(1) = 0.0;
  EXPECT_THROW(a.validate(), ModelError);
  a = ScaraParams{};
  a.link_mass(2) = -1.0;
  EXPECT_THROW(ScaraWorld{a}, ModelError);
  a = ScaraParams{};
  a.link_inertia(0, 2) = 100.0;  // violates the triangle inequality
  EXPECT_THROW(a.validate(), ModelError);
  a = ScaraParams{};
  a.joint_damping(0) = -0.5;
  EXPECT_THROW(a.validate(), ModelError);
  a = ScaraParams{};
  a.base_position.z() = 0.5;  // arm plane below the table
  EXPECT_THROW(ScaraWorld{a}, ModelError);
  try {
    ControllerParams bad;
    bad.k_p(1, 1) = 0.0;
    bad.validate();
    FAIL();
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("positive definite"), std::string::npos);
  }
  TaskSpaceController dut(arm, ControllerParams{});
  ScaraWorld world(arm);
  EXPECT_THROW(dut.step(world, 1.5), InputError);
  EXPECT_THROW(dut.step(world, NAN), InputError);
  EXPECT_THROW(dut.move_to(Eigen::Vector3d(0.1, 0.2, 0.0), -1.0), InputError);
  ScaraWorld slow(arm, std::nullopt, 0.002);
  EXPECT_THROW(dut.step(slow), InputError);
}

}  // namespace
}  // namespace hrc::robot

namespace hrc::robot {
namespace {

TEST(FastPath, ContactFreeStepsMatchTheFullBulletWorld) {
  // The same motions with and without the contact-free fast path: identical to
  // rounding, and the fast path is taken only away from the wall.
  const ScaraParams arm;
  ScaraWorld fast(arm), full(arm);
  full.set_fast_path(false);
  for (ScaraWorld* w : {&fast, &full}) {
    w->add_wall(Eigen::Vector3d(0.50, 0.45, 0.95), Eigen::Vector3d(0.05, 0.15, 0.2));
  }
  TaskSpaceController a(arm, ControllerParams{}), b(arm, ControllerParams{});
  a.set_idle_skip(false);
  b.set_idle_skip(false);
  const Eigen::Vector3d targets[] = {Eigen::Vector3d(-0.35, 0.25, -2.3),
                                     Eigen::Vector3d(0.46, 0.45, 0.0), home_pose(arm)};
  a.set_reference(fast.y());
  b.set_reference(full.y());
  double max_dq = 0.0;
  for (const Eigen::Vector3d& t : targets) {
    a.move_to(t, 2.5);
    b.move_to(t, 2.5);
    for (int i = 0; i < 3500; ++i) {
      a.step(fast);
      b.step(full);
      max_dq = std::max(max_dq, (fast.q() - full.q()).cwiseAbs().maxCoeff());
    }
  }
  EXPECT_LT(max_dq, 1e-9);
  EXPECT_GT(fast.fast_step_count(), 3000);
  EXPECT_LT(fast.fast_step_count(), fast.physics_step_count());  // not at the wall
  EXPECT_EQ(full.fast_step_count(), 0);
  EXPECT_LT((fast.tool_point_bullet() - full.tool_point_bullet()).norm(), 1e-9);
}

}  // namespace
}  // namespace hrc::robot
