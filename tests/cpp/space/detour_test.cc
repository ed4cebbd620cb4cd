// Re-planning in the cell: a robot task whose motion is blocked by an obstacle re-plans
// around it with the paper 001 §IV Q-learning re-planner and finishes.
#include "space/detour.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "common/cell.h"
#include "common/error.h"
#include "robot/controller.h"
#include "robot/scara_world.h"
#include "robot/task_executor.h"

namespace hrc::space {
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
int add_box_on_the_approach(Cell& c) {
  const double bearing = -25.0 * M_PI / 180.0, r = 0.62;
  const Eigen::Vector3d center(c.arm.base_position.x() + r * std::cos(bearing),
                               c.arm.base_position.y() + r * std::sin(bearing),
                               c.arm.base_position.z());
  return c.world.add_wall(center, Eigen::Vector3d(0.15, 0.03, 0.2), bearing);
}

struct Contacts {
  double deepest = 1.0;         // most negative margin [m] at which the arm touched the box
  bool touched_after = false;   // touched it again after leaving it on the re-planned detour
};

Contacts run_task(Cell& c, Task task, int box) {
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
  }
  return r;
}

TEST(CellReplan, BlockedApproachIsReplannedAroundTheBoxAndTheTaskEndsDone) {
  Cell c;
  c.world.add_object(robot::ObjectKind::kProduct7, c.layout.position(Station::kWs3).head<2>());
  const int box = add_box_on_the_approach(c);
  const Contacts r = run_task(c, Task::kRetrieveWs3, box);
  const robot::TaskProgress& p = c.dut.progress();
  EXPECT_EQ(p.status, ExecStatus::kDone) << p.message;
  EXPECT_GE(p.replans, 1);
  EXPECT_GT(p.replan_episodes, 0);
  EXPECT_NE(p.message.find("re-planned"), std::string::npos) << p.message;
  // Pressed against the box until the timeout found it blocked — Bullet's contact lets
  // that sink in by less than 5 mm — and never touched it again once the detour had left it.
  EXPECT_GT(r.deepest, -0.005);
  EXPECT_FALSE(r.touched_after);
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
}  // namespace hrc::space
