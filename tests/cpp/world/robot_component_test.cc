// The robot component on a memq:// bus: tasks run through robot::RobotTaskExecutor on
// Bullet objects that follow HRC_CELL, failures are reported as task −T and not applied
// by the cell, the arm stops for a wrist within the separation distance (paper 000 §IV),
// bad input is refused.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <hrc/cell_state_t.hpp>
#include <hrc/robot_cmd_t.hpp>
#include <hrc/robot_state_t.hpp>
#include <hrc/sim_clock_t.hpp>
#include <hrc/skeleton_t.hpp>
#include <optional>
#include <random>

#include "bus/bus.h"
#include "cell/robot_component.h"
#include "common/error.h"
#include "world/world.h"
#include "robot/params.h"
#include "robot/safety.h"

namespace hrc::world {
namespace {

constexpr int64_t kTickUs = 10000;
constexpr int64_t kFrameUs = 33333;  // HRC_SKELETON at 30 Hz
// The worker standing back from the bench, out of the arm's way.
const Eigen::Vector3d kStandingBack(0.0, -1.2, 1.0);

// One camera frame of the worker: the wrist at `wrist`, the elbow 0.26 m back and up,
// every other joint at the wrist; `spoof` puts every joint there (a forged frame).
hrc::skeleton_t frame(int64_t utime, const Eigen::Vector3d& wrist, float confidence) {
  hrc::skeleton_t s{};
  s.utime = utime;
  s.num_joints = 18;
  s.position.assign(18, std::vector<double>{wrist.x(), wrist.y(), wrist.z()});
  const Eigen::Vector3d elbow = wrist + Eigen::Vector3d(0.0, -0.2, 0.17);
  s.position[3] = {elbow.x(), elbow.y(), elbow.z()};
  s.confidence.assign(18, confidence);
  return s;
}

class RobotComponentTest : public ::testing::Test {
 protected:
  RobotComponentTest() {
    dut_.on_start(bus_, 0);
    bus_.subscribe_msg<hrc::robot_state_t>(
        bus::kChannelRobotState,
        [this](const std::string&, const hrc::robot_state_t& s) { states_.push_back(s); });
  }
  void cell(int ws3, int ws4, int blocks = 20, int containers = 2) {
    hrc::cell_state_t c{};
    c.utime = now_;
    c.products_ws3 = ws3;
    c.products_ws4 = ws4;
    c.blocks_ws1 = blocks;
    c.containers_ws1 = containers;
    c.assemblies_total = 4;
    bus_.publish_msg(bus::kChannelCell, c);
  }
  void command(Task t) {
    hrc::robot_cmd_t c{};
    c.utime = now_;
    c.decision_id = ++id_;
    c.task = static_cast<int32_t>(t);
    bus_.publish_msg(bus::kChannelRobotCmd, c);
  }
  // Where the camera sees the worker's wrist from now on, at 30 Hz.
  void wrist(const Eigen::Vector3d& p) { worker_ = p; }
  void tick(int n = 1) {
    for (int i = 0; i < n; ++i) {
      for (; camera_on_ && next_frame_ <= now_; next_frame_ += kFrameUs) {
        bus_.publish_msg(bus::kChannelSkeleton, frame(next_frame_, worker_, confidence_));
        if (spoof_) bus_.publish_msg(bus::kChannelSkeleton, frame(next_frame_, *spoof_, 1.0f));
      }
      bus_.handle_pending();
      now_ += kTickUs;
      dut_.on_tick(now_);
    }
    bus_.handle_pending();
  }
  // Ticks until the robot is idle again (at most `max_s` simulated seconds).
  void run_until_idle(double max_s = 40.0) {
    tick();
    for (int i = 0; i < static_cast<int>(max_s * 1e6 / kTickUs) && dut_.task() != Task::kWait; ++i) {
      tick();
    }
    tick(3);  // the idle state is published
  }
  int count_near(Station s, robot::ObjectKind kind, double r = 0.2) const {
    const Eigen::Vector2d c = CellLayout{}.position(s).head<2>();
    int n = 0;
    for (const auto& o : dut_.world().objects()) {
      if (!o.held && o.kind == kind && (o.position.head<2>() - c).norm() < r) ++n;
    }
    return n;
  }

  bus::LcmBus bus_{"memq://"};
  cell::RobotComponent dut_;
  std::vector<hrc::robot_state_t> states_;
  int64_t now_ = 0;
  int64_t id_ = 0;
  Eigen::Vector3d worker_ = kStandingBack;
  float confidence_ = 0.9f;
  bool camera_on_ = true;
  std::optional<Eigen::Vector3d> spoof_;
  int64_t next_frame_ = 0;
};

TEST_F(RobotComponentTest, RetrievesTheProductTheCellReportsAndCarriesItToStorage) {
  cell(1, 0);
  tick();
  EXPECT_EQ(dut_.products_added(), 1);
  EXPECT_EQ(count_near(Station::kWs3, robot::ObjectKind::kProduct7), 1);
  tick(100);  // settles
  command(Task::kRetrieveWs3);
  run_until_idle();
  EXPECT_EQ(dut_.task(), Task::kWait);
  EXPECT_EQ(dut_.tasks_done(), 1);
  EXPECT_EQ(dut_.tasks_failed(), 0);
  EXPECT_EQ(dut_.progress().status, robot::ExecStatus::kDone);
  EXPECT_EQ(count_near(Station::kWs3, robot::ObjectKind::kProduct7), 0);
  EXPECT_EQ(count_near(Station::kStorage, robot::ObjectKind::kProduct7, 0.25), 1);
  bool ran = false, held = false;
  for (const auto& s : states_) {
    ran = ran || s.task == 3;
    held = held || (s.task == 3 && s.holding);
    EXPECT_GE(s.task, 0);
  }
  EXPECT_TRUE(ran);
  EXPECT_TRUE(held);  // grasped with a constraint while carried
  // The cell sees task 3 run and end: it applies it.
  RobotTaskWatcher watcher;
  int finished = 0;
  for (const auto& s : states_) finished += watcher.update(s) == Task::kRetrieveWs3;
  EXPECT_EQ(finished, 1);
}

TEST_F(RobotComponentTest, AFailedTaskIsReportedAsMinusTAndTheCellDoesNotApplyIt) {
  tick();
  command(Task::kRetrieveWs4);  // nothing at WS4
  run_until_idle();
  EXPECT_EQ(dut_.tasks_done(), 0);
  EXPECT_EQ(dut_.tasks_failed(), 1);
  EXPECT_EQ(dut_.progress().status, robot::ExecStatus::kFailed);
  int minus = 0;
  for (const auto& s : states_) minus += s.task == -4;
  EXPECT_EQ(minus, 1);
  RobotTaskWatcher watcher;
  for (const auto& s : states_) EXPECT_FALSE(watcher.update(s).has_value());
  // A started task that then fails: the watcher saw T running, then −T, then 0.
  hrc::robot_state_t s{};
  s.task = 4;
  EXPECT_FALSE(watcher.update(s).has_value());
  s.task = -4;
  EXPECT_FALSE(watcher.update(s).has_value());
  s.task = 0;
  EXPECT_FALSE(watcher.update(s).has_value());
  EXPECT_EQ(watcher.running(), Task::kWait);
}

// A box across the arc from home to WS3 and back (bearing −25° from the base, 0.47–0.77 m
// out): the approach and the carry are blocked, re-planned around it, and the task is done.
TEST_F(RobotComponentTest, ABoxOnThePathIsReplannedAroundAndTheTaskIsDone) {
  const double bearing = -25.0 * M_PI / 180.0;
  const robot::ScaraParams arm;
  const int box = dut_.add_obstacle(
      arm.base_position + 0.62 * Eigen::Vector3d(std::cos(bearing), std::sin(bearing), 0.0),
      Eigen::Vector3d(0.15, 0.03, 0.2), bearing);
  cell(1, 0);
  tick(100);
  command(Task::kRetrieveWs3);
  bool touched = false;
  tick();
  for (int i = 0; i < 6000 && dut_.task() != Task::kWait; ++i) {
    tick();
    const auto hit = dut_.world().walls_touched(dut_.world().q());
    touched = touched || std::find(hit.begin(), hit.end(), box) != hit.end();
  }
  tick(3);
  EXPECT_EQ(dut_.tasks_done(), 1) << dut_.progress().message;
  EXPECT_EQ(dut_.replans(), 2);
  EXPECT_FALSE(touched);
  EXPECT_EQ(count_near(Station::kStorage, robot::ObjectKind::kProduct7, 0.25), 1);
  RobotTaskWatcher watcher;
  int finished = 0;
  for (const auto& s : states_) finished += watcher.update(s) == Task::kRetrieveWs3;
  EXPECT_EQ(finished, 1);
}

TEST_F(RobotComponentTest, SuppliesArriveAtWs1AndLeaveWhenTheWorkerTakesThem) {
  cell(0, 0, 10, 1);
  tick();
  command(Task::kRefillBlocks);
  run_until_idle();
  command(Task::kSupplyContainer);
  run_until_idle();
  EXPECT_EQ(dut_.tasks_done(), 2);
  EXPECT_EQ(count_near(Station::kWs1, robot::ObjectKind::kBlocks), 1);
  EXPECT_EQ(count_near(Station::kWs1, robot::ObjectKind::kContainer), 1);
  cell(0, 0, 20, 2);  // the cell applied both
  tick();
  cell(0, 0, 13, 1);  // the worker collected 7 blocks and a container
  tick();
  EXPECT_EQ(count_near(Station::kWs1, robot::ObjectKind::kBlocks), 0);
  EXPECT_EQ(count_near(Station::kWs1, robot::ObjectKind::kContainer), 0);
  // Many refills never fill WS1 for good while the worker keeps taking.
  for (int k = 0; k < 6; ++k) {
    command(Task::kRefillBlocks);
    run_until_idle();
    cell(0, 0, 20 - k, 2);
    tick();
  }
  EXPECT_EQ(dut_.tasks_failed(), 0);
}

TEST_F(RobotComponentTest, StopsForAWristWithinTheSeparationDistanceAndResumes) {
  cell(1, 0);
  tick(100);
  const Eigen::Vector3d ws3 = CellLayout{}.position(Station::kWs3);
  wrist(Eigen::Vector3d(ws3.x(), ws3.y(), 0.95));  // the worker's hand at the pick
  command(Task::kRetrieveWs3);
  tick(1500);  // 15 s: without the worker the task takes less than 10 s
  EXPECT_EQ(dut_.task(), Task::kRetrieveWs3);
  ASSERT_FALSE(states_.empty());
  EXPECT_LT(states_.back().speed_scale, 1e-6);  // stopped (the monitor ramps down)
  // The tool stopped at the hand, by its reported pose; the reported separation is no more
  // than the tool's own surface distance to the hand.
  const robot::SafetyParams sp;
  const Eigen::Vector3d hand(ws3.x(), ws3.y(), 0.95);
  const Eigen::Vector3d tool(states_.back().y[0], states_.back().y[1],
                             robot::ScaraParams{}.base_position.z());
  EXPECT_LT((tool - hand).norm(), 0.3);
  EXPECT_LE(states_.back().separation_m,
            (tool - hand).norm() - sp.link_radius_m - sp.hand_radius_m + 1e-9);
  EXPECT_LT(Eigen::Vector3d(states_.back().qd[0], states_.back().qd[1], states_.back().qd[2]).norm(),
            0.05);
  bool slowed = false;
  for (const auto& s : states_) slowed = slowed || (s.speed_scale > 0.0 && s.speed_scale < 1.0);
  EXPECT_TRUE(slowed);
  wrist(kStandingBack);  // the worker steps back
  run_until_idle();
  EXPECT_EQ(dut_.tasks_done(), 1);
  EXPECT_DOUBLE_EQ(states_.back().speed_scale, 1.0);
}

bool moving(const hrc::robot_state_t& s) {
  return Eigen::Vector3d(s.qd[0], s.qd[1], s.qd[2]).norm() > 0.05;
}

// Seen: spoofed frames of a wrist at (5, 5, 5) made the arm report 7.8 m separation and
// run at full speed while the real worker was 0.18–0.88 m away.
TEST_F(RobotComponentTest, SpoofedFramesOutsideTheCellDoNotHideTheRealWorker) {
  const Eigen::Vector3d ws3 = CellLayout{}.position(Station::kWs3);
  wrist(Eigen::Vector3d(ws3.x() + 0.15, ws3.y() - 0.25, 0.92));  // beside WS3, close
  spoof_ = Eigen::Vector3d(5.0, 5.0, 5.0);
  cell(1, 0);
  tick(10);
  command(Task::kRetrieveWs3);
  tick(300);
  ASSERT_FALSE(states_.empty());
  for (const auto& s : states_) {
    EXPECT_LT(s.separation_m, 1.0) << "at " << s.utime;  // the real worker, never the spoof
  }
  EXPECT_GT(dut_.gate_counts().outside_cell, 50);
  EXPECT_GT(dut_.gate_counts().accepted, 50);
}

// Seen: the robot kept the last finite wrist forever, so a worker no longer seen never
// stopped the arm. Now a view older than T_r is a protective stop, and the arm resumes
// once the worker is seen again.
TEST_F(RobotComponentTest, AWorkerNoLongerSeenIsAProtectiveStop) {
  tick(5);
  command(Task::kRefillBlocks);
  tick(100);
  ASSERT_TRUE(moving(states_.back()));
  camera_on_ = false;
  const int64_t lost = now_;
  tick(5);  // 50 ms: more than T_r = 44.3 ms since the last frame
  EXPECT_EQ(states_.back().speed_scale, 0.0);
  EXPECT_EQ(states_.back().separation_m, -1.0);  // unseen
  const double t_s = cell::RobotParams{}.executor.safety.stopping_time_s;
  tick(static_cast<int>(1e6 * t_s / kTickUs) + 1);
  EXPECT_FALSE(moving(states_.back())) << "still moving " << (now_ - lost) / 1000 << " ms after";
  EXPECT_GT(dut_.protective_stop_steps(), 200);
  tick(200);
  EXPECT_EQ(dut_.task(), Task::kRefillBlocks);  // waits, does not fail
  camera_on_ = true;
  next_frame_ = now_;
  run_until_idle();
  EXPECT_EQ(dut_.tasks_done(), 1);
}

// Across processes the selector's lockstep acks are the robot's heartbeat: silent for
// silent_hold_s the arm holds still (reference frozen), after silent_stop_s its task ends;
// with the heartbeat back the arm goes home and takes commands again.
TEST_F(RobotComponentTest, ASilentSelectorHoldsTheArmStillThenEndsItsTask) {
  bool beating = true;
  auto beat_tick = [&](int n) {
    for (int i = 0; i < n; ++i) {
      if (beating) {
        hrc::sim_clock_t ack{};
        ack.utime = now_;
        ack.step = now_ / kTickUs;
        ack.component = "estimator+selector";
        bus_.publish_msg(bus::kChannelSimAck, ack);
      }
      tick();
    }
  };
  beat_tick(5);
  command(Task::kRefillBlocks);
  beat_tick(100);
  ASSERT_TRUE(moving(states_.back()));
  beating = false;
  const cell::RobotParams p;
  beat_tick(static_cast<int>(1e6 * p.silent_hold_s / kTickUs) + 2);
  EXPECT_EQ(states_.back().speed_scale, 0.0);  // held: the reference is frozen
  beat_tick(static_cast<int>(1e6 * p.executor.safety.stopping_time_s / kTickUs) + 1);
  EXPECT_FALSE(moving(states_.back()));
  EXPECT_EQ(dut_.task(), Task::kRefillBlocks);  // held, not yet given up
  beat_tick(static_cast<int>(1e6 * (p.silent_stop_s - p.silent_hold_s) / kTickUs));
  EXPECT_EQ(dut_.task(), Task::kWait);
  EXPECT_EQ(dut_.tasks_failed(), 1);
  EXPECT_EQ(dut_.silent_stops(), 1);
  EXPECT_NE(dut_.progress().message.find("estimator+selector went silent"), std::string::npos)
      << dut_.progress().message;
  for (int i = 0; i < 50; ++i) {
    beat_tick(1);
    EXPECT_FALSE(moving(states_.back())) << "moved while the selector was silent";
  }
  beating = true;
  beat_tick(300);  // home again
  command(Task::kRefillBlocks);
  beat_tick(1);
  EXPECT_EQ(dut_.task(), Task::kRefillBlocks);
}

// LCM trusts everyone on the bus: across processes only the selector of this run, whose
// commands carry the run id, moves the arm.
TEST_F(RobotComponentTest, CommandsOfAnotherRunAreRefused) {
  dut_.set_run_id(42);
  tick(5);
  command(Task::kRefillBlocks);  // run id 0: an outsider
  tick(20);
  EXPECT_EQ(dut_.task(), Task::kWait);
  EXPECT_EQ(bus_.stats()[bus::kChannelRobotCmd].rejected, 1);
  hrc::robot_cmd_t c{};
  c.utime = now_;
  c.decision_id = ++id_;
  c.task = static_cast<int32_t>(Task::kRefillBlocks);
  c.run_id = 42;
  bus_.publish_msg(bus::kChannelRobotCmd, c);
  tick(2);
  EXPECT_EQ(dut_.task(), Task::kRefillBlocks);
}

TEST(RobotComponentFaultTest, ATaskRunningPastItsTimeoutFails) {
  bus::LcmBus bus("memq://");
  cell::RobotParams params;
  params.task_timeout_s = 0.5;
  cell::RobotComponent dut(params);
  dut.on_start(bus, 0);
  hrc::robot_cmd_t c{};
  c.decision_id = 1;
  c.task = static_cast<int32_t>(Task::kRefillBlocks);
  bus.publish_msg(bus::kChannelRobotCmd, c);
  int64_t now = 0;
  // No view of the worker: a protective stop, so the task cannot finish in time.
  for (int i = 0; i < 80; ++i) {
    bus.handle_pending();
    now += kTickUs;
    dut.on_tick(now);
  }
  EXPECT_EQ(dut.tasks_timed_out(), 1);
  EXPECT_EQ(dut.tasks_failed(), 1);
  EXPECT_EQ(dut.task(), Task::kWait);
  EXPECT_NE(dut.progress().message.find("timed out"), std::string::npos);
}

// Joint confidence was ignored: a frame the camera is unsure of counts as unseen.
TEST_F(RobotComponentTest, LowConfidenceFramesAreUnseen) {
  tick(5);
  command(Task::kRefillBlocks);
  tick(50);
  confidence_ = 0.2f;
  tick(40);
  EXPECT_EQ(states_.back().speed_scale, 0.0);
  EXPECT_FALSE(moving(states_.back()));
  EXPECT_GT(dut_.gate_counts().low_confidence, 10);
  confidence_ = 0.9f;
  run_until_idle();
  EXPECT_EQ(dut_.tasks_done(), 1);
}

// A wrist that jumps faster than any hand between frames is refused; the believed one stays.
TEST_F(RobotComponentTest, AJumpFasterThanAnyHandIsRefused) {
  tick(5);
  wrist(Eigen::Vector3d(0.9, -1.2, 1.0));  // 0.9 m in one frame: 27 m/s
  tick(10);
  EXPECT_GT(dut_.gate_counts().implausible, 0);
}

// Without any view of the worker the arm does not move at all.
TEST_F(RobotComponentTest, TheArmNeverMovesWithoutAViewOfTheWorker) {
  camera_on_ = false;
  command(Task::kRefillBlocks);
  tick(300);
  for (const auto& s : states_) EXPECT_FALSE(moving(s));
  EXPECT_EQ(dut_.task(), Task::kRefillBlocks);
}

TEST_F(RobotComponentTest, BadInputIsRefusedOrCounted) {
  tick();
  command(static_cast<Task>(7));
  command(Task::kWait);
  tick();
  EXPECT_EQ(dut_.commands_ignored(), 2);
  command(Task::kRefillBlocks);
  tick();
  command(Task::kSupplyContainer);  // busy
  tick();
  EXPECT_EQ(dut_.commands_ignored(), 3);
  EXPECT_THROW(dut_.on_tick(now_ - 1), InputError);
  cell::RobotParams bad;
  bad.state_rate_hz = NAN;
  EXPECT_THROW(cell::RobotComponent{bad}, ModelError);
  bad = cell::RobotParams{};
  bad.state_rate_hz = 5000.0;
  EXPECT_THROW(cell::RobotComponent{bad}, ModelError);
  bad = cell::RobotParams{};
  bad.executor.cruise_speed_mps = -1.0;
  EXPECT_THROW(cell::RobotComponent{bad}, ModelError);
}

// Seeded random commands and cell reports: every command is started, ignored or failed,
// states stay in range, and the same seed gives byte-identical states.
std::vector<std::string> random_session(uint64_t seed, int64_t* done, int64_t* failed,
                                        int64_t* ignored, int* commands) {
  bus::LcmBus bus("memq://");
  cell::RobotComponent dut;
  dut.on_start(bus, 0);
  std::vector<std::string> bytes;
  bus.subscribe("HRC_ROBOT_STATE", [&](const std::string&, const void* d, int n) {
    bytes.emplace_back(static_cast<const char*>(d), static_cast<size_t>(n));
  });
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> task(0, 5), coin(0, 9);
  int64_t now = 0, next_frame = 0;
  int ws3 = 0, ws4 = 0;
  *commands = 0;
  for (int k = 0; k < 4000; ++k) {
    for (; next_frame <= now; next_frame += kFrameUs) {
      bus.publish_msg(bus::kChannelSkeleton, frame(next_frame, kStandingBack, 0.9f));
    }
    if (coin(rng) == 0) {
      hrc::robot_cmd_t c{};
      c.utime = now;
      c.task = task(rng);
      bus.publish_msg(bus::kChannelRobotCmd, c);
      ++*commands;
    }
    if (coin(rng) == 0) {
      ws3 = std::min(1, ws3 + coin(rng) % 2);
      ws4 = std::min(1, ws4 + coin(rng) % 2);
      if (dut.tasks_done() % 3 == 0) ws3 = ws4 = 0;
      hrc::cell_state_t c{};
      c.utime = now;
      c.products_ws3 = ws3;
      c.products_ws4 = ws4;
      c.blocks_ws1 = 10 + coin(rng);
      c.containers_ws1 = coin(rng) % 3;
      bus.publish_msg(bus::kChannelCell, c);
    }
    bus.handle_pending();
    now += kTickUs;
    dut.on_tick(now);
  }
  bus.handle_pending();
  *done = dut.tasks_done();
  *failed = dut.tasks_failed();
  *ignored = dut.commands_ignored();
  if (dut.task() != Task::kWait) *done += 1;  // the one still running
  return bytes;
}

TEST(RobotComponentSweep, SeededSessionsAccountForEveryCommandAndRepeatExactly) {
  for (uint64_t seed : {1u, 2u, 3u}) {
    int64_t done = 0, failed = 0, ignored = 0, done2 = 0, failed2 = 0, ignored2 = 0;
    int commands = 0, commands2 = 0;
    const auto a = random_session(seed, &done, &failed, &ignored, &commands);
    const auto b = random_session(seed, &done2, &failed2, &ignored2, &commands2);
    EXPECT_EQ(done + failed + ignored, commands) << "seed " << seed;
    EXPECT_GT(done, 0) << "seed " << seed;
    EXPECT_EQ(a, b) << "seed " << seed;
    for (const std::string& m : a) {
      hrc::robot_state_t s;
      ASSERT_GT(s.decode(m.data(), 0, static_cast<int>(m.size())), 0);
      EXPECT_GE(s.task, -kNumTasks);
      EXPECT_LE(s.task, kNumTasks);
      EXPECT_GE(s.speed_scale, 0.0);
      EXPECT_LE(s.speed_scale, 1.0);
      for (double w : s.wrench) EXPECT_TRUE(std::isfinite(w));
    }
  }
}

}  // namespace
}  // namespace hrc::world
