// Re-planning in the cell: a robot task whose motion is blocked by an obstacle re-plans
// around it with the paper 001 §IV Q-learning re-planner and finishes.
#include "planning/detour.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "common/cell.h"
#include "common/error.h"
#include "robot/controller.h"
#include "robot/scara_world.h"
#include "robot/task_executor.h"

namespace hrc::planning {
namespace {

using robot::ExecStatus;

struct Cell {
  robot::ScaraParams arm;
  CellLayout layout;
  robot::ScaraWorld world{arm};
  robot::TaskSpaceController controller{arm, robot::ControllerParams{}};
  robot::RobotTaskExecutor dut{world, controller, robot::ExecutorParams{}, layout};
  explicit Cell(const DetourParams& p = {}) { dut.set_detour_planner(detour_planner(p)); }
};

// A box at bearing −25° from the base, 0.47–0.77 m out, standing on the polar arc the
// approach from home (bearing 90°, 0.30 m) to WS3 (bearing −45°, 0.57 m) sweeps; the arm
// reaches WS3 only by tucking the tool inside 0.47 m while it passes the box.
// The carry back to Storage crosses the same bearing and is blocked by it too, with the
// product held.
constexpr double kBoxBearing = -25.0 * M_PI / 180.0;
const Eigen::Vector2d kBoxHalf(0.15, 0.03);

Eigen::Vector2d box_center(const robot::ScaraParams& arm) {
  return arm.base_position.head<2>() + 0.62 * Eigen::Vector2d(std::cos(kBoxBearing),
                                                              std::sin(kBoxBearing));
}

int add_box_on_the_approach(Cell& c) {
  const Eigen::Vector2d xy = box_center(c.arm);
  return c.world.add_wall(Eigen::Vector3d(xy.x(), xy.y(), c.arm.base_position.z()),
                          Eigen::Vector3d(kBoxHalf.x(), kBoxHalf.y(), 0.2), kBoxBearing);
}

// Footprints of two boxes (centre, half extents, yaw) overlap: separating-axis test on
// the four edge normals, the held object's check where walls_touched sees only the arm.
bool footprints_overlap(const Eigen::Vector2d& ca, const Eigen::Vector2d& ha, double ya,
                        const Eigen::Vector2d& cb, const Eigen::Vector2d& hb, double yb) {
  const Eigen::Rotation2Dd ra(ya), rb(yb);
  const Eigen::Matrix2d a = ra.toRotationMatrix(), b = rb.toRotationMatrix();
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector2d axis = k < 2 ? a.col(k) : b.col(k - 2);
    const double reach_a =
        ha.x() * std::abs(axis.dot(a.col(0))) + ha.y() * std::abs(axis.dot(a.col(1)));
    const double reach_b =
        hb.x() * std::abs(axis.dot(b.col(0))) + hb.y() * std::abs(axis.dot(b.col(1)));
    if (std::abs(axis.dot(cb - ca)) > reach_a + reach_b) return false;
  }
  return true;
}

struct Contacts {
  double deepest = 1.0;         // most negative margin [m] at which the arm touched the box
  bool touched_after = false;   // touched it again after leaving it on the re-planned detour
  bool load_touched = false;    // the held object's footprint overlapped the box
};

struct Footprint {
  Eigen::Vector2d center = Eigen::Vector2d::Zero(), half = Eigen::Vector2d::Zero();
  double yaw = 0.0;
};

Contacts run_task(Cell& c, Task task, int box, const Footprint& fp = Footprint{}) {
  Contacts r;
  bool left = false;
  c.dut.start(task);
  while (c.dut.busy() && c.world.time_s() < 90.0) {
    c.dut.step();
    for (const double m : {-0.005, -0.002, 0.0}) {
      const auto hit = c.world.walls_touched(c.world.q(), m);
      const bool touching = std::find(hit.begin(), hit.end(), box) != hit.end();
      if (touching) r.deepest = std::min(r.deepest, m);
      if (m == 0.0 && c.dut.progress().replans > 0) {
        if (!touching) left = true;
        if (touching && left) r.touched_after = true;
      }
    }
    if (const int held = c.world.held_object(); held >= 0 && fp.half.x() > 0.0) {
      const robot::ObjectInfo o = c.world.object(held);
      r.load_touched |= footprints_overlap(o.position.head<2>(), o.half_extents.head<2>(), o.yaw,
                                           fp.center, fp.half, fp.yaw);
    }
  }
  return r;
}

TEST(CellReplan, BlockedApproachIsReplannedAroundTheBoxAndTheTaskEndsDone) {
  Cell c;
  c.world.add_object(robot::ObjectKind::kProduct7, c.layout.position(Station::kWs3).head<2>());
  const int box = add_box_on_the_approach(c);
  const Contacts r =
      run_task(c, Task::kRetrieveWs3, box, Footprint{box_center(c.arm), kBoxHalf, kBoxBearing});
  const robot::TaskProgress& p = c.dut.progress();
  EXPECT_EQ(p.status, ExecStatus::kDone) << p.message;
  EXPECT_EQ(p.replans, 2);  // the approach, and the carry with the product
  EXPECT_GT(p.replan_episodes, 0);
  EXPECT_NE(p.message.find("re-planned"), std::string::npos) << p.message;
  // Stopped before touching the box, and never touched it on the detour either.
  EXPECT_GT(r.deepest, 0.0);
  EXPECT_FALSE(r.touched_after);
  EXPECT_FALSE(r.load_touched);
  // The product went to Storage.
  const auto events = c.dut.take_events();
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[1].station, Station::kStorage);
  std::printf("re-plans %d, %lld episodes, %.3f s wall, task %.2f s simulated: %s\n", p.replans,
              static_cast<long long>(p.replan_episodes), p.replan_seconds, p.elapsed_s,
              p.message.c_str());
}

TEST(CellReplan, SameSeedSameDetour) {
  std::string messages[2];
  double elapsed[2];
  for (int k = 0; k < 2; ++k) {
    Cell c;
    c.world.add_object(robot::ObjectKind::kProduct7, c.layout.position(Station::kWs3).head<2>());
    run_task(c, Task::kRetrieveWs3, add_box_on_the_approach(c));
    messages[k] = c.dut.progress().message;
    elapsed[k] = c.dut.progress().elapsed_s;
  }
  EXPECT_EQ(messages[0], messages[1]);
  EXPECT_EQ(elapsed[0], elapsed[1]);
}

// Four walls around the product at WS3: the tool link cannot reach in, so the target
// pose itself is blocked and the task fails saying that re-planning found no path.
TEST(CellReplan, WalledOffGoalFailsSayingNoPath) {
  Cell c;
  const Eigen::Vector2d ws3 = c.layout.position(Station::kWs3).head<2>();
  c.world.add_object(robot::ObjectKind::kProduct7, ws3);
  const double z = c.arm.base_position.z();
  int first = -1;
  for (const Eigen::Vector2d& side : {Eigen::Vector2d(1, 0), Eigen::Vector2d(-1, 0),
                                      Eigen::Vector2d(0, 1), Eigen::Vector2d(0, -1)}) {
    const Eigen::Vector2d center = ws3 + 0.09 * side;
    const Eigen::Vector3d half = side.x() != 0.0 ? Eigen::Vector3d(0.01, 0.10, 0.2)
                                                 : Eigen::Vector3d(0.10, 0.01, 0.2);
    const int w = c.world.add_wall(Eigen::Vector3d(center.x(), center.y(), z), half);
    if (first < 0) first = w;
  }
  run_task(c, Task::kRetrieveWs3, first);
  const robot::TaskProgress& p = c.dut.progress();
  EXPECT_EQ(p.status, ExecStatus::kFailed);
  for (const char* word : {"blocked", "re-planned", "no path"}) {
    EXPECT_NE(p.message.find(word), std::string::npos) << word << " not in: " << p.message;
  }
  EXPECT_EQ(p.replans, 1);
}

// Two walls along the tool link at the WS3 pick pose, 25 mm clear of it either side: the
// target pose is free, but every lattice move from it (0.04 m, 15°) brings the link within
// the detour's 20 mm clearance, so no lattice state leads to it.
TEST(CellReplan, GoalInANarrowSlotIsWalledOffOnTheLattice) {
  Cell c;
  const Eigen::Vector2d ws3 = c.layout.position(Station::kWs3).head<2>();
  c.world.add_object(robot::ObjectKind::kProduct7, ws3);
  const Eigen::Vector2d u = (ws3 - c.arm.base_position.head<2>()).normalized(), n(-u.y(), u.x());
  int first = -1;
  for (const double side : {-1.0, 1.0}) {
    const Eigen::Vector2d xy = ws3 - 0.01 * u + side * 0.06 * n;
    const int w = c.world.add_wall(Eigen::Vector3d(xy.x(), xy.y(), c.arm.base_position.z()),
                                   Eigen::Vector3d(0.04, 0.005, 0.2), std::atan2(u.y(), u.x()));
    if (first < 0) first = w;
  }
  run_task(c, Task::kRetrieveWs3, first);
  const robot::TaskProgress& p = c.dut.progress();
  EXPECT_EQ(p.status, ExecStatus::kFailed);
  EXPECT_NE(p.message.find("no path: the target is walled off"), std::string::npos) << p.message;
}

// Too small an episode budget: the greedy path does not reach the target, and the
// failure names the budget.
TEST(CellReplan, ExhaustedBudgetFailsNamingIt) {
  DetourParams tiny;
  tiny.runner.max_episodes = 1;
  Cell c(tiny);
  c.world.add_object(robot::ObjectKind::kProduct7, c.layout.position(Station::kWs3).head<2>());
  run_task(c, Task::kRetrieveWs3, add_box_on_the_approach(c));
  const robot::TaskProgress& p = c.dut.progress();
  EXPECT_EQ(p.status, ExecStatus::kFailed);
  EXPECT_NE(p.message.find("no path within the budget"), std::string::npos) << p.message;
  EXPECT_NE(p.message.find("re-planned (1 episodes)"), std::string::npos) << p.message;
}

TEST(CellReplan, BadParametersThrowModelError) {
  DetourParams p;
  p.theta_cells = 4;
  EXPECT_THROW(detour_planner(p), ModelError);
  p = DetourParams{};
  p.spacing_m = 0.0;
  EXPECT_THROW(detour_planner(p), ModelError);
}

}  // namespace
}  // namespace hrc::planning
