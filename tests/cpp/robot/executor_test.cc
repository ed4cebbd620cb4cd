// Grasping, the robot's tasks (paper 000 §VI.A) and speed-and-separation monitoring
// around the worker's wrist (paper 000 §IV, ISO/TS 15066).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/cell.h"
#include "common/error.h"
#include "robot/controller.h"
#include "robot/kinematics.h"
#include "robot/safety.h"
#include "robot/scara_world.h"
#include "robot/task_executor.h"

namespace hrc::robot {
namespace {

Eigen::Vector3d pose_over(const ScaraParams& arm, const Eigen::Vector2d& xy) {
  const Eigen::Vector2d d = xy - arm.base_position.head<2>();
  return {xy.x(), xy.y(), std::atan2(d.y(), d.x())};
}

TEST(Grasp, CarriesAnObjectAndReleaseDropsItAtTheTarget) {
  const ScaraParams arm;
  ScaraWorld world(arm);
  TaskSpaceController dut(arm, ControllerParams{});
  const Eigen::Vector2d from(0.30, 0.35), to(-0.25, 0.30);
  const int id = world.add_object(ObjectKind::kProduct7, from);
  world.step(2500);  // settles and falls asleep on the table
  EXPECT_TRUE(world.object(id).resting);
  const double rest_z = world.object(id).position.z();
  EXPECT_NEAR(rest_z, 0.80 + default_object_size(ObjectKind::kProduct7).half_extents.z(), 2e-3);

  dut.set_reference(world.y());
  dut.move_to(pose_over(arm, from), 2.0);
  dut.run(world, 2500);
  EXPECT_THROW(world.set_grasp_lift(0.01), InputError);  // nothing held yet
  world.grasp(id);
  EXPECT_EQ(world.held_object(), id);
  EXPECT_THROW(world.grasp(id), InputError);
  for (int i = 1; i <= 500; ++i) {
    world.set_grasp_lift(0.03 * i / 500.0);
    dut.step(world);
  }
  EXPECT_NEAR(world.object(id).position.z(), rest_z + 0.03, 3e-3);
  dut.move_to(pose_over(arm, to), 3.0);
  double max_lag = 0.0;
  for (int i = 0; i < 3500; ++i) {
    dut.step(world);
    const Eigen::Vector3d tool = world.tool_point_bullet();
    max_lag = std::max(max_lag, (world.object(id).position.head<2>() - tool.head<2>()).norm());
  }
  EXPECT_LT(max_lag, 0.03);  // carried with the tool, not left behind
  EXPECT_LT((world.object(id).position.head<2>() - to).norm(), 0.01);
  for (int i = 1; i <= 500; ++i) {
    world.set_grasp_lift(0.03 - 0.028 * i / 500.0);
    dut.step(world);
  }
  world.release();
  EXPECT_EQ(world.held_object(), -1);
  dut.run(world, 3000);
  const ObjectInfo o = world.object(id);
  EXPECT_LT((o.position.head<2>() - to).norm(), 0.01);
  EXPECT_NEAR(o.position.z(), rest_z, 2e-3);
  EXPECT_FALSE(o.held);
}

TEST(Grasp, RefusesAnObjectNotUnderTheTool) {
  ScaraWorld world;
  const int id = world.add_object(ObjectKind::kBlocks, Eigen::Vector2d(0.3, 0.3));
  EXPECT_THROW(world.grasp(id), InputError);
  EXPECT_THROW(world.grasp(99), InputError);
  EXPECT_THROW(world.remove_object(99), InputError);
  EXPECT_THROW(world.add_box(ObjectKind::kOther, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.1, 0.1, -0.1), 1.0),
               InputError);
  EXPECT_THROW(world.add_box(ObjectKind::kOther, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.1, 0.1, 0.1), 0.0),
               InputError);
  EXPECT_THROW(world.add_wall(Eigen::Vector3d(NAN, 0, 1), Eigen::Vector3d(0.1, 0.1, 0.1)), InputError);
  EXPECT_THROW(world.step(-1), InputError);
  EXPECT_THROW(world.set_joint_torque(Eigen::Vector3d(0, NAN, 0)), InputError);
}

struct Cell {
  ScaraParams arm;
  CellLayout layout;
  ScaraWorld world{arm};
  TaskSpaceController controller{arm, ControllerParams{}};
  RobotTaskExecutor dut{world, controller, ExecutorParams{}, layout};
};

TEST(Executor, EveryTaskRunsToCompletionWithPlausibleDuration) {
  Cell c;
  const int p7 = c.world.add_object(ObjectKind::kProduct7, c.layout.position(Station::kWs3).head<2>());
  const int p13 =
      c.world.add_object(ObjectKind::kProduct13, c.layout.position(Station::kWs4).head<2>());
  std::vector<Delivery> seen;
  c.dut.set_event_callback([&](const Delivery& d) { seen.push_back(d); });
  for (Task t : {Task::kRefillBlocks, Task::kSupplyContainer, Task::kRetrieveWs3,
                 Task::kRetrieveWs4, Task::kRefillBlocks}) {
    c.dut.start(t);
    EXPECT_TRUE(c.dut.busy());
    EXPECT_THROW(c.dut.start(Task::kRefillBlocks), InputError);
    int last_motion = 0, motions_seen = 1;
    while (c.dut.busy()) {
      c.dut.step();
      const int m = c.dut.progress().motion;
      if (m != last_motion && m >= 0) {
        EXPECT_EQ(m, last_motion + 1) << task_name(t);
        last_motion = m;
        ++motions_seen;
      }
      ASSERT_LT(c.dut.progress().elapsed_s, 30.0) << task_name(t);
    }
    EXPECT_EQ(c.dut.progress().status, ExecStatus::kDone) << c.dut.progress().message;
    EXPECT_EQ(motions_seen, kNumMotions) << task_name(t);
    EXPECT_GE(c.dut.progress().elapsed_s, 8.0) << task_name(t);
    EXPECT_LE(c.dut.progress().elapsed_s, 15.0) << task_name(t);
    const auto events = c.dut.take_events();
    ASSERT_EQ(events.size(), 2u) << task_name(t);
    EXPECT_EQ(events[0].event, ObjectEvent::kPicked);
    EXPECT_EQ(events[1].event, ObjectEvent::kPlaced);
    EXPECT_EQ(events[0].object_id, events[1].object_id);
    EXPECT_LT(events[0].utime, events[1].utime);
    const Station dest = events[1].station;
    EXPECT_EQ(dest, t == Task::kRetrieveWs3 || t == Task::kRetrieveWs4 ? Station::kStorage
                                                                       : Station::kWs1);
    EXPECT_EQ(events[0].station, t == Task::kRetrieveWs3   ? Station::kWs3
                                 : t == Task::kRetrieveWs4 ? Station::kWs4
                                                           : Station::kStorage);
    // The object rests at its destination.
    c.dut.run(500);
    const ObjectInfo o = c.world.object(events[1].object_id);
    EXPECT_LT((o.position.head<2>() - c.layout.position(dest).head<2>()).norm(), 0.25);
    EXPECT_NEAR(o.position.z(), 0.80 + o.half_extents.z(), 3e-3) << task_name(t);
    if (t == Task::kRetrieveWs3) {
      EXPECT_EQ(events[0].object_id, p7);
    }
    if (t == Task::kRetrieveWs4) {
      EXPECT_EQ(events[0].object_id, p13);
    }
    // Back home.
    EXPECT_LT((c.world.y() - home_pose(c.arm)).head<2>().norm(), 0.005);
  }
  EXPECT_EQ(seen.size(), 10u);
  // Two refills left two block trays side by side at WS1.
  int trays_at_ws1 = 0;
  for (const ObjectInfo& o : c.world.objects()) {
    if (o.kind == ObjectKind::kBlocks &&
        (o.position.head<2>() - c.layout.position(Station::kWs1).head<2>()).norm() < 0.2) {
      ++trays_at_ws1;
    }
  }
  EXPECT_EQ(trays_at_ws1, 2);
}

TEST(Executor, ObjectsAreSetDownSquareToTheStationWithoutTouchingTheirNeighbours) {
  // Four supplies fill WS1's four slots. Each is set down square to the station's grid
  // (the direction to the robot), so none is lowered into its neighbour: while placing the
  // tool stands still over its slot and no contact kicks the light last link.
  Cell c;
  const Eigen::Vector2d ws1 = c.layout.position(Station::kWs1).head<2>();
  const Eigen::Vector2d to_robot = c.arm.base_position.head<2>() - ws1;
  const double grid = std::atan2(to_robot.y(), to_robot.x());
  double max_place_qd = 0.0;
  for (Task t : {Task::kSupplyContainer, Task::kRefillBlocks, Task::kSupplyContainer,
                 Task::kRefillBlocks}) {
    c.dut.start(t);
    while (c.dut.busy()) {
      c.dut.step();
      if (c.dut.progress().motion == static_cast<int>(Motion::kPlace)) {
        max_place_qd = std::max(max_place_qd, c.world.qd().cwiseAbs().maxCoeff());
      }
    }
    ASSERT_EQ(c.dut.progress().status, ExecStatus::kDone) << c.dut.progress().message;
  }
  c.dut.run(500);
  EXPECT_LT(max_place_qd, 0.2);  // rad/s; the kick of a neighbour's contact reached 3-7
  std::vector<ObjectInfo> placed;
  for (const ObjectInfo& o : c.world.objects()) {
    if ((o.position.head<2>() - ws1).norm() < 0.2) placed.push_back(o);
  }
  ASSERT_EQ(placed.size(), 4u);
  for (size_t i = 0; i < placed.size(); ++i) {
    EXPECT_NEAR(std::remainder(placed[i].yaw - grid, 0.5 * M_PI), 0.0, 0.02) << i;
    for (size_t j = 0; j < i; ++j) {
      // Square to the same grid: apart along one of its axes by more than the half widths.
      const Eigen::Vector2d d = placed[i].position.head<2>() - placed[j].position.head<2>();
      const Eigen::Vector2d u(std::cos(grid), std::sin(grid)), v(-u.y(), u.x());
      const double reach = placed[i].half_extents.head<2>().maxCoeff() +
                           placed[j].half_extents.head<2>().maxCoeff();
      EXPECT_GT(std::max(std::abs(d.dot(u)), std::abs(d.dot(v))), reach + 0.005) << i << j;
    }
  }
}

TEST(Executor, RetrieveWithNothingThereFails) {
  Cell c;
  c.dut.start(Task::kRetrieveWs4);
  EXPECT_EQ(c.dut.progress().status, ExecStatus::kFailed);
  EXPECT_NE(c.dut.progress().message.find("WS4"), std::string::npos);
  EXPECT_FALSE(c.dut.busy());
  c.dut.start(Task::kWait);
  EXPECT_EQ(c.dut.progress().status, ExecStatus::kDone);
  EXPECT_THROW(task_from_number(7), InputError);
}

TEST(Executor, BlockedMotionFails) {
  // A wall across the path to WS3: the approach cannot arrive and the task fails.
  Cell c;
  c.world.add_object(ObjectKind::kProduct7, c.layout.position(Station::kWs3).head<2>());
  c.world.add_wall(Eigen::Vector3d(0.25, 0.40, 0.95), Eigen::Vector3d(0.02, 0.25, 0.2), -0.7);
  c.dut.start(Task::kRetrieveWs3);
  c.dut.run_to_completion(30.0);
  EXPECT_EQ(c.dut.progress().status, ExecStatus::kFailed);
  EXPECT_NE(c.dut.progress().message.find("blocked"), std::string::npos) << c.dut.progress().message;
}

TEST(Executor, StateCarriesTheRobotStateFields) {
  Cell c;
  c.dut.start(Task::kRefillBlocks);
  const Eigen::Vector3d wrist(0.0, -0.1, 0.9);
  c.dut.run(3000, &wrist);
  const RobotState s = c.dut.state();
  EXPECT_EQ(s.task, 1);
  EXPECT_GE(s.motion, 0);
  EXPECT_EQ(s.utime, 3000000);
  EXPECT_LT((s.y - c.world.y()).norm(), 1e-12);
  EXPECT_LT((s.q - c.world.q()).norm(), 1e-12);
  EXPECT_GT(s.separation_m, 0.3);
  EXPECT_GE(s.speed_scale, 0.0);
  EXPECT_LE(s.speed_scale, 1.0);
  EXPECT_TRUE(s.tau.allFinite());
}

TEST(Safety, StopsWhenTheWristIsClose) {
  Cell c;
  c.dut.start(Task::kRefillBlocks);
  c.dut.run(2000);
  // A wrist right at the tool: the scale drops to zero and the reference freezes.
  const Eigen::Vector3d wrist = c.world.tool_point_bullet() + Eigen::Vector3d(0.05, 0, 0);
  c.dut.step(&wrist);
  EXPECT_EQ(c.dut.monitor().speed_scale(), 0.0);
  const Eigen::Vector3d frozen = c.controller.y_ref();
  c.dut.run(500, &wrist);
  EXPECT_LT((c.controller.y_ref() - frozen).norm(), 1e-12);
  // A wrist that is not seen (NaN) stops the arm too.
  const Eigen::Vector3d lost(NAN, NAN, NAN);
  c.dut.step(&lost);
  EXPECT_EQ(c.dut.monitor().speed_scale(), 0.0);
  // When the worker leaves, the task resumes and finishes.
  EXPECT_EQ(c.dut.run_to_completion(40.0), ExecStatus::kDone);
}

TEST(Safety, BadParametersThrowModelError) {
  const ScaraParams arm;
  SafetyParams p;
  p.separation_m = 0.0;
  EXPECT_THROW(SpeedSeparationMonitor(arm, p), ModelError);
  p = SafetyParams{};
  p.human_speed_mps = NAN;
  EXPECT_THROW(p.validate(), ModelError);
  p = SafetyParams{};
  p.stopping_time_s = -1;
  EXPECT_THROW(p.validate(), ModelError);
  ExecutorParams e;
  e.cruise_speed_mps = 0.0;
  EXPECT_THROW(e.validate(), ModelError);
  e = ExecutorParams{};
  e.lift_m = 0.5;
  EXPECT_THROW(e.validate(), ModelError);
  ScaraWorld world(arm);
  TaskSpaceController ctrl(arm, ControllerParams{});
  CellLayout far;
  far.station[static_cast<int>(Station::kWs4)] = Eigen::Vector3d(3.0, 3.0, 0.8);
  EXPECT_THROW(RobotTaskExecutor(world, ctrl, ExecutorParams{}, far), ModelError);
}

}  // namespace
}  // namespace hrc::robot
