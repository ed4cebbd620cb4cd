// Components on a memq:// bus: bad skeleton frames counted not crashing, access events
// and estimates flowing, the command gate, the selector on a human error.
#include <gtest/gtest.h>

#include <cmath>
#include <hrc/robot_state_t.hpp>
#include <random>

#include "bus/bus.h"
#include "cell/perception.h"
#include "cell/robot_link.h"
#include "cell/selector_component.h"
#include "selection/rule_based.h"
#include "support/skeleton_frames.h"
#include "support/station_model.h"

namespace hrc::cell {
namespace {

class RecognizerTest : public ::testing::Test {
 protected:
  RecognizerTest()
      : model_(model::load_cell_model(testing::write_station_model("recognizer_test_model"))),
        dut_(model_) {
    dut_.on_start(bus_, 0);
    bus_.subscribe_msg<hrc::access_event_t>(
        bus::kChannelAccess,
        [this](const std::string&, const hrc::access_event_t& e) { events_.push_back(e); });
  }
  void send(const hrc::skeleton_t& s) {
    bus_.publish_msg(bus::kChannelSkeleton, s);
    bus_.handle_pending();
    dut_.on_tick(s.utime);
    bus_.handle_pending();
  }
  model::CellModel model_;
  bus::LcmBus bus_{"memq://"};
  AccessRecognizer dut_;
  std::vector<hrc::access_event_t> events_;
};

TEST_F(RecognizerTest, DwellAtWs1GivesEnterThenExitWithDuration) {
  const CellLayout layout;
  const Eigen::Vector3d ws1 = layout.position(Station::kWs1);
  const Eigen::Vector3d away(0.0, -0.4, 1.1);
  int64_t t = 0;
  for (int i = 0; i < 10; ++i, t += 33333) send(frame(t, away));
  const int64_t enter = t;
  for (int i = 0; i < 60; ++i, t += 33333) send(frame(t, ws1));  // ~2 s
  const int64_t exit = t;
  for (int i = 0; i < 10; ++i, t += 33333) send(frame(t, away));
  ASSERT_EQ(events_.size(), 2u);
  EXPECT_EQ(events_[0].kind, +hrc::access_event_t::ENTER);
  EXPECT_EQ(events_[0].skt, 0);
  EXPECT_EQ(events_[0].utime, enter);
  EXPECT_EQ(events_[1].kind, +hrc::access_event_t::EXIT);
  EXPECT_NEAR(events_[1].duration_s, 1e-6 * static_cast<double>(exit - enter), 1e-9);
  EXPECT_EQ(dut_.counts().events, 2);
}

TEST_F(RecognizerTest, NanJointsAndBackwardsTimeAreCountedAndSkipped) {
  const Eigen::Vector3d ws1 = CellLayout().position(Station::kWs1);
  send(frame(1000000, ws1));
  send(frame(1033333, Eigen::Vector3d::Constant(std::nan(""))));
  send(frame(1033333, ws1));  // repeated time
  send(frame(900000, ws1));   // backwards
  auto bad = frame(1100000, ws1);
  bad.num_joints = 3;
  bad.position.resize(3);
  bad.confidence.resize(3);
  send(bad);
  auto inf = frame(1133333, ws1);
  inf.position[4][1] = INFINITY;
  send(inf);
  EXPECT_EQ(dut_.counts().frames, 6);
  EXPECT_EQ(dut_.counts().nan_wrist, 2);
  EXPECT_EQ(dut_.counts().backwards_time, 2);
  EXPECT_EQ(dut_.counts().malformed, 1);
  send(frame(1166666, ws1));  // still tracking afterwards
  EXPECT_EQ(dut_.counts().frames, 7);
}

TEST_F(RecognizerTest, RandomGarbageFramesNeverThrow) {
  std::mt19937_64 rng(77);
  std::uniform_real_distribution<double> pos(-1.0, 1.0);
  std::uniform_int_distribution<int64_t> dt(-50000, 100000);
  std::bernoulli_distribution nan(0.2);
  int64_t t = 0;
  for (int i = 0; i < 2000; ++i) {
    t += dt(rng);
    Eigen::Vector3d w(pos(rng), pos(rng), 0.8 + 0.1 * pos(rng));
    if (nan(rng)) w.y() = std::nan("");
    ASSERT_NO_THROW(send(frame(t, w)));
  }
  const auto& c = dut_.counts();
  EXPECT_EQ(c.frames, 2000);
  EXPECT_GT(c.backwards_time, 0);
  EXPECT_GT(c.nan_wrist, 0);
  // Events come in ENTER/EXIT pairs per SKT, in time order.
  for (size_t i = 1; i < events_.size(); ++i) EXPECT_GE(events_[i].utime, events_[i - 1].utime);
}

TEST(EstimatorComponentTest, PublishesOnEventsAndCountsRejectedOnes) {
  const model::CellModel model =
      model::load_cell_model(testing::write_station_model("estimator_test_model"));
  bus::LcmBus bus("memq://");
  TaskEstimatorComponent dut(model, 500000);
  dut.on_start(bus, 0);
  std::vector<hrc::task_estimate_t> got;
  bus.subscribe_msg<hrc::task_estimate_t>(
      bus::kChannelTaskEstimate,
      [&](const std::string&, const hrc::task_estimate_t& e) { got.push_back(e); });
  auto event = [&](int64_t t, int skt, int8_t kind, double dur) {
    hrc::access_event_t e{};
    e.utime = t;
    e.skt = skt;
    e.kind = kind;
    e.duration_s = dur;
    bus.publish_msg(bus::kChannelAccess, e);
  };
  event(1000000, 0, hrc::access_event_t::ENTER, 0.0);
  bus.handle_pending();
  dut.on_tick(1010000);
  bus.handle_pending();
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].current_skt, 0);
  EXPECT_EQ(got[0].num_skts, 4);
  event(4000000, 0, hrc::access_event_t::EXIT, 3.0);  // 3 s > WS1 threshold 1 s
  event(4100000, 2, hrc::access_event_t::EXIT, 0.1);  // exit from an SKT never entered
  bus.handle_pending();
  dut.on_tick(4110000);
  bus.handle_pending();
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[1].current_skt, -1);
  EXPECT_EQ(got[1].previous_skt, 0);
  EXPECT_FALSE(got[1].human_error);
  EXPECT_NE(got[1].estimated_next_skt, 0);  // no self-transition
  EXPECT_EQ(dut.rejected(), 1);
  dut.on_tick(4700000);  // periodic estimate
  bus.handle_pending();
  EXPECT_EQ(got.size(), 3u);
}

TEST(CommandGateTest, StartsThenFinishesOrTimesOut) {
  CommandGate dut(1000);
  EXPECT_TRUE(dut.idle(0));
  dut.commanded(Task::kRetrieveWs3, 0);
  hrc::robot_state_t s{};
  s.task = 0;
  EXPECT_FALSE(dut.update(s).has_value());
  EXPECT_FALSE(dut.idle(500));
  s.task = 3;
  EXPECT_FALSE(dut.update(s).has_value());
  EXPECT_FALSE(dut.idle(5000));  // started: no timeout while running
  s.task = 0;
  const auto done = dut.update(s);
  ASSERT_TRUE(done.has_value());
  EXPECT_EQ(done->task, Task::kRetrieveWs3);
  EXPECT_TRUE(done->completed);
  EXPECT_TRUE(dut.idle(5000));
  dut.commanded(Task::kRefillBlocks, 10000);
  std::optional<Task> lost;
  EXPECT_FALSE(dut.idle(10500, &lost));
  EXPECT_TRUE(dut.idle(11001, &lost));
  EXPECT_EQ(lost, Task::kRefillBlocks);
}

// A task that fails part-way (task = -T on HRC_ROBOT_STATE) ends as not done, so the
// selector can retry it; one that fails at once is not left to time out as lost.
TEST(CommandGateTest, FailureIsNotDone) {
  CommandGate dut(1000000);
  dut.commanded(Task::kRetrieveWs4, 0);
  hrc::robot_state_t s{};
  s.task = 4;
  EXPECT_FALSE(dut.update(s).has_value());
  s.task = -4;
  auto end = dut.update(s);
  ASSERT_TRUE(end.has_value());
  EXPECT_EQ(end->task, Task::kRetrieveWs4);
  EXPECT_FALSE(end->completed);
  EXPECT_TRUE(dut.idle(10));
  dut.commanded(Task::kRefillBlocks, 20);
  s.task = -1;  // failed at once: nothing to pick up
  end = dut.update(s);
  ASSERT_TRUE(end.has_value());
  EXPECT_FALSE(end->completed);
  std::optional<Task> lost;
  EXPECT_TRUE(dut.idle(30, &lost));
  EXPECT_FALSE(lost.has_value());
}

// paper 000 §IV: a visit under the threshold is a human error; back in that SKT the worker
// is where the estimate says they work next, and the robot waits as a human error. The
// aborted visit must not add to the need counts ("the robot erroneously recognizes that
// additional work is required").
TEST(HumanErrorTest, ErrorVisitGivesHumanErrorWaitAndNoExtraNeed) {
  const model::CellModel model =
      model::load_cell_model(testing::write_station_model("human_error_model"));
  bus::LcmBus bus("memq://");
  TaskEstimatorComponent estimator(model, 100000);
  SelectorComponent selector(model, std::make_unique<selection::RuleBasedSelector>(), {},
                                   100000);
  estimator.on_start(bus, 0);
  selector.on_start(bus, 0);
  std::vector<hrc::selection_decision_t> decisions;
  bus.subscribe_msg<hrc::selection_decision_t>(
      bus::kChannelDecision,
      [&](const std::string&, const hrc::selection_decision_t& d) { decisions.push_back(d); });
  auto access = [&](int64_t utime, int8_t kind, double duration) {
    hrc::access_event_t e{};
    e.utime = utime;
    e.skt = 0;  // WS1, threshold 1 s
    e.kind = kind;
    e.duration_s = duration;
    bus.publish_msg(bus::kChannelAccess, e);
  };
  auto run_until = [&](int64_t from, int64_t to) {
    for (int64_t t = from; t <= to; t += 100000) {
      bus.handle_pending();
      estimator.on_tick(t);
      bus.handle_pending();
      selector.on_tick(t);
      bus.handle_pending();
    }
  };
  hrc::cell_state_t cell{};
  cell.blocks_ws1 = 5;  // every robot task could run: only the human error makes it wait
  cell.products_ws3 = 1;
  cell.products_ws4 = 1;
  cell.assemblies_total = 4;
  bus.publish_msg(bus::kChannelCell, cell);
  access(0, hrc::access_event_t::ENTER, 0.0);
  run_until(0, 400000);
  access(500000, hrc::access_event_t::EXIT, 0.5);  // aborted: 0.5 s < 1 s
  run_until(500000, 900000);
  access(1000000, hrc::access_event_t::ENTER, 0.0);  // the redo
  const size_t before_redo = decisions.size();
  run_until(1000000, 1500000);
  ASSERT_GT(decisions.size(), before_redo);
  const auto& d = decisions.back();
  EXPECT_TRUE(d.human_error);
  EXPECT_EQ(d.task, 0);
  EXPECT_EQ(d.current_skt, 0);
  EXPECT_EQ(d.estimated_next_skt, 0);
  EXPECT_NE(d.reason.find("human error"), std::string::npos) << d.reason;
  EXPECT_EQ(selector.last_input().skt_access_count, (std::vector<int64_t>{0, 0, 0, 0}));
  // The redo completes (2.5 s >= 1 s): one access of WS1, and the robot owes its work.
  access(3500000, hrc::access_event_t::EXIT, 2.5);
  run_until(3500000, 4000000);
  EXPECT_EQ(selector.last_input().skt_access_count, (std::vector<int64_t>{1, 0, 0, 0}));
  EXPECT_FALSE(decisions.back().human_error);
}

}  // namespace
}  // namespace hrc::cell
