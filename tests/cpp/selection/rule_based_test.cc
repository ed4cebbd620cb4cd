#include "selection/rule_based.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdlib>
#include <optional>
#include <random>

#include "common/error.h"

namespace hrc::selection {
namespace {

constexpr int kRefill = 0, kSupply = 1, kWs3 = 2, kWs4 = 3;  // index = task − 1

// The study cell: SKT 0 at WS1, 1 at WS2, 2 at WS3, 3 at WS4, 4 at no station.
SelectionInput cell_input(int current, int next, std::vector<int64_t> accesses) {
  SelectionInput in;
  in.utime = 1'000'000;
  in.current_skt = current;
  in.estimated_next_skt = next;
  in.skt_station = {Station::kWs1, Station::kWs2, Station::kWs3, Station::kWs4, std::nullopt};
  in.skt_access_count = std::move(accesses);
  return in;
}

class RuleBasedTest : public ::testing::Test {
 protected:
  RuleBasedSelector dut_;
};

TEST_F(RuleBasedTest, PicksTheMostNeededTaskAndExplainsWhy) {
  // Worker at WS1, next at WS2. WS3 accessed 2×, retrieve_ws3 served once → need 1.
  SelectionInput in = cell_input(0, 1, {1, 3, 2, 0, 0});
  in.task_executed_count = {0, 0, 1, 0};
  const Decision d = dut_.decide(in);
  EXPECT_EQ(d.task, Task::kRetrieveWs3);
  EXPECT_EQ(d.reason,
            "retrieve_ws3: WS3 accessed 2× vs served 1×; excluded refill_blocks, "
            "supply_container (worker at WS1)");
  EXPECT_FALSE(d.executable[kRefill]);
  EXPECT_FALSE(d.executable[kSupply]);
  EXPECT_TRUE(d.executable[kWs3]);
  EXPECT_TRUE(d.executable[kWs4]);
  EXPECT_DOUBLE_EQ(d.priority[kRefill], 1.0);
  EXPECT_DOUBLE_EQ(d.priority[kWs3], 1.0);
  EXPECT_DOUBLE_EQ(d.priority[kWs4], 0.0);
  EXPECT_EQ(d.mode, Mode::kRuleBased);
  EXPECT_EQ(d.decision_id, 1);
  EXPECT_EQ(d.current_skt, 0);
  EXPECT_EQ(d.estimated_next_skt, 1);
  EXPECT_FALSE(d.human_error);
  EXPECT_NE(d.to_string().find("retrieve_ws3"), std::string::npos);
}

TEST_F(RuleBasedTest, ExcludesTasksAtTheCurrentSkt) {
  // WS1 most needed (3), but the worker is at WS1: WS4 (need 1) is chosen instead.
  const Decision d = dut_.decide(cell_input(0, 4, {3, 0, 0, 1, 0}));
  EXPECT_EQ(d.task, Task::kRetrieveWs4);
  EXPECT_FALSE(d.executable[kRefill]);
  EXPECT_FALSE(d.executable[kSupply]);
}

TEST_F(RuleBasedTest, ExcludesTasksAtTheEstimatedNextSkt) {
  // WS3 most needed (2), but the worker goes to WS3 next: refill (need 1) is chosen.
  const Decision d = dut_.decide(cell_input(1, 2, {1, 0, 2, 0, 0}));
  EXPECT_EQ(d.task, Task::kRefillBlocks);
  EXPECT_FALSE(d.executable[kWs3]);
  EXPECT_TRUE(d.executable[kWs4]);
  EXPECT_NE(d.reason.find("retrieve_ws3 (worker next at WS3)"), std::string::npos) << d.reason;
}

TEST_F(RuleBasedTest, SktAtNoStationExcludesNothing) {
  const Decision d = dut_.decide(cell_input(4, -1, {0, 0, 0, 2, 0}));
  EXPECT_EQ(d.task, Task::kRetrieveWs4);
  for (bool e : d.executable) EXPECT_TRUE(e);
}

TEST_F(RuleBasedTest, WaitsAsHumanErrorWhenCurrentEqualsEstimatedNext) {
  // Plenty is needed at WS4, yet current = next = SKT 1: wait (paper 000 §IV).
  const Decision d = dut_.decide(cell_input(1, 1, {0, 2, 0, 5, 0}));
  EXPECT_EQ(d.task, Task::kWait);
  EXPECT_TRUE(d.human_error);
  EXPECT_TRUE(d.executable[kWs4]);
  EXPECT_NE(d.reason.find("human error"), std::string::npos);
  EXPECT_NE(d.reason.find("SKT 1 (WS2)"), std::string::npos) << d.reason;
}

TEST_F(RuleBasedTest, WaitsWhenTheEstimatorFlagsHumanError) {
  SelectionInput in = cell_input(1, 2, {0, 2, 0, 5, 0});
  in.human_error = true;
  const Decision d = dut_.decide(in);
  EXPECT_EQ(d.task, Task::kWait);
  EXPECT_TRUE(d.human_error);
}

TEST_F(RuleBasedTest, UnknownSktsAreNotAHumanError) {
  const Decision d = dut_.decide(cell_input(-1, -1, {1, 0, 0, 0, 0}));
  EXPECT_FALSE(d.human_error);
  EXPECT_EQ(d.task, Task::kRefillBlocks);
}

TEST_F(RuleBasedTest, WaitsWhenNothingIsExecutable) {
  SelectionInput in = cell_input(2, 3, {2, 0, 1, 1, 0});
  in.robot_can_run = {false, false, true, true};  // WS3, WS4 excluded by the worker
  const Decision d = dut_.decide(in);
  EXPECT_EQ(d.task, Task::kWait);
  EXPECT_FALSE(d.human_error);
  for (bool e : d.executable) EXPECT_FALSE(e);
  EXPECT_EQ(d.reason,
            "wait: no executable task; excluded refill_blocks, supply_container (robot "
            "cannot run it now); retrieve_ws3 (worker at WS3); retrieve_ws4 (worker next at "
            "WS4)");
}

TEST_F(RuleBasedTest, WaitsWhenNoTaskIsNeeded) {
  SelectionInput in = cell_input(1, -1, {2, 5, 1, 0, 0});
  in.task_executed_count = {2, 2, 1, 0};
  const Decision d = dut_.decide(in);
  EXPECT_EQ(d.task, Task::kWait);
  EXPECT_NE(d.reason.find("no task needed"), std::string::npos);
}

TEST_F(RuleBasedTest, RanksByAccessesMinusExecutions) {
  SelectionInput in = cell_input(1, -1, {4, 0, 3, 2, 0});
  in.task_executed_count = {3, 2, 0, 0};  // needs 1, 2, 3, 2
  EXPECT_EQ(dut_.decide(in).task, Task::kRetrieveWs3);
  in.task_executed_count = {3, 1, 2, 0};  // needs 1, 3, 1, 2
  EXPECT_EQ(dut_.decide(in).task, Task::kSupplyContainer);
  in.task_executed_count = {3, 4, 2, 0};  // needs 1, 0, 1, 2
  EXPECT_EQ(dut_.decide(in).task, Task::kRetrieveWs4);
}

TEST_F(RuleBasedTest, SeveralSktsAtOneStationAddUp) {
  SelectionInput in = cell_input(-1, -1, {1, 0, 1, 0, 0});
  in.skt_station.push_back(Station::kWs3);
  in.skt_access_count.push_back(2);  // WS3 total 3 > WS1 1
  EXPECT_EQ(dut_.decide(in).task, Task::kRetrieveWs3);
}

TEST_F(RuleBasedTest, TiesGoToTheFixedTaskOrder) {
  // refill and supply tie (same station, same counts): refill comes first.
  const Decision d = dut_.decide(cell_input(-1, -1, {1, 0, 1, 1, 0}));
  EXPECT_EQ(d.task, Task::kRefillBlocks);
  RuleBasedParams p;
  p.tie_order = {4, 3, 2, 1};
  RuleBasedSelector reversed(p);
  EXPECT_EQ(reversed.decide(cell_input(-1, -1, {1, 0, 1, 1, 0})).task, Task::kRetrieveWs4);
  p.tie_order = {1, 1, 2, 3};
  EXPECT_THROW(RuleBasedSelector{p}, ModelError);
}

TEST_F(RuleBasedTest, KeepsExecutedCountsFromStartAndDone) {
  const SelectionInput in = cell_input(-1, -1, {1, 0, 2, 0, 0});
  EXPECT_EQ(dut_.decide(in).task, Task::kRetrieveWs3);
  dut_.on_task_started(Task::kRetrieveWs3, 1'000'000);
  EXPECT_EQ(dut_.executed_counts()[kWs3], 1);  // running counts
  EXPECT_THROW(dut_.on_task_started(Task::kRefillBlocks, 1'000'001), InputError);
  EXPECT_THROW(dut_.on_task_done(Task::kRefillBlocks, 1'000'001), InputError);
  dut_.on_task_done(Task::kRetrieveWs3, 2'000'000, true);
  EXPECT_EQ(dut_.executed_counts()[kWs3], 1);
  // WS3 need 2 − 1 = 1 ties with refill's 1; refill comes first in the task order.
  EXPECT_EQ(dut_.decide(in).task, Task::kRefillBlocks);
  dut_.on_task_started(Task::kRefillBlocks, 2'000'000);
  dut_.on_task_done(Task::kRefillBlocks, 3'000'000, false);  // aborted: not counted
  EXPECT_EQ(dut_.executed_counts()[kRefill], 0);
  EXPECT_EQ(dut_.decide(in).task, Task::kRefillBlocks);
  EXPECT_EQ(dut_.num_decisions(), 3);
  EXPECT_THROW(dut_.on_task_started(Task::kWait, 0), InputError);
  EXPECT_THROW(dut_.on_task_started(static_cast<Task>(7), 0), InputError);
}

TEST_F(RuleBasedTest, DecisionIdsIncreaseAndTimeMustNotGoBack) {
  SelectionInput in = cell_input(-1, -1, {0, 0, 0, 0, 0});
  EXPECT_EQ(dut_.decide(in).decision_id, 1);
  EXPECT_EQ(dut_.decide(in).decision_id, 2);  // same time is fine
  in.utime -= 1;
  EXPECT_THROW(dut_.decide(in), InputError);
  in.utime += 10;
  EXPECT_EQ(dut_.decide(in).decision_id, 3);
}

TEST_F(RuleBasedTest, ClearanceMarginExcludesStationsNearTheWrist) {
  RuleBasedParams p;
  p.min_clearance_m = 0.30;
  RuleBasedSelector guarded(p);
  SelectionInput in = cell_input(1, -1, {0, 0, 0, 2, 0});
  in.wrist_distance_m = {0.6, 0.1, 0.5, 0.12, 1.2};
  const Decision d = guarded.decide(in);
  EXPECT_EQ(d.task, Task::kWait);
  EXPECT_FALSE(d.executable[kWs4]);
  EXPECT_NE(d.reason.find("wrist 0.12 m from WS4"), std::string::npos) << d.reason;
  EXPECT_EQ(dut_.decide(in).task, Task::kRetrieveWs4);  // default: margin off
  p.min_clearance_m = -1.0;
  EXPECT_THROW(RuleBasedSelector{p}, ModelError);
}

TEST_F(RuleBasedTest, RejectsInvalidInput) {
  auto expect_input_error = [this](SelectionInput in, const char* needle) {
    try {
      dut_.decide(in);
      ADD_FAILURE() << "expected InputError mentioning " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  const SelectionInput ok = cell_input(0, 1, {0, 0, 0, 0, 0});
  SelectionInput in = ok;
  in.current_skt = 5;
  expect_input_error(in, "current_skt");
  in = ok;
  in.estimated_next_skt = -2;
  expect_input_error(in, "estimated_next_skt");
  in = ok;
  in.skt_access_count.pop_back();
  expect_input_error(in, "skt_access_count");
  in = ok;
  in.skt_access_count[2] = -1;
  expect_input_error(in, "negative");
  in = ok;
  in.task_executed_count = {1, 2, 3};
  expect_input_error(in, "task_executed_count");
  in = ok;
  in.robot_can_run = {true, true, true, true, true};
  expect_input_error(in, "robot_can_run");
  in = ok;
  in.wrist_distance_m = {0.1, 0.2, NAN, 0.3, 0.4};
  expect_input_error(in, "wrist_distance_m");
  in = ok;
  in.wrist_distance_m = {0.1, 0.2};
  expect_input_error(in, "wrist_distance_m");
  in = ok;
  in.skt_station[1] = static_cast<Station>(9);
  expect_input_error(in, "skt_station");
  in = ok;
  in.utime = -5;
  expect_input_error(in, "utime");
  EXPECT_THROW(task_from_number(5), InputError);
  EXPECT_THROW(task_from_number(-1), InputError);
  EXPECT_EQ(dut_.num_decisions(), 0);  // rejected input makes no decision
}

// Seeded property sweep: random cell models (several SKTs per station, some at none),
// counts, positions and preconditions. Size from HRC_SWEEP_N (default 5000).
TEST(RuleBasedSweep, NeverChoosesATaskWhereTheWorkerIsOrGoesNext) {
  const char* env = std::getenv("HRC_SWEEP_N");
  const int n = env ? std::atoi(env) : 5000;
  std::mt19937_64 rng(0x5e1ec7);
  RuleBasedSelector dut, twin;
  // The study's tasks and their stations (paper 000 §VI.A): refill and supply at WS1.
  const std::optional<Station> kTaskStation[kNumTasks] = {Station::kWs1, Station::kWs1,
                                                          Station::kWs3, Station::kWs4};
  std::array<int64_t, kNumTasks> served{};  // tasks the test ran to completion
  int chosen = 0, waited_error = 0;
  for (int trial = 0; trial < n; ++trial) {
    SelectionInput in;
    in.utime = trial;
    const int skts = std::uniform_int_distribution<int>(1, 9)(rng);
    for (int k = 0; k < skts; ++k) {
      const int st = std::uniform_int_distribution<int>(-1, kNumStations - 1)(rng);
      in.skt_station.push_back(st < 0 ? std::nullopt
                                      : std::optional<Station>(static_cast<Station>(st)));
      in.skt_access_count.push_back(std::uniform_int_distribution<int>(0, 4)(rng));
    }
    in.current_skt = std::uniform_int_distribution<int>(-1, skts - 1)(rng);
    in.estimated_next_skt = std::uniform_int_distribution<int>(-1, skts - 1)(rng);
    in.human_error = std::bernoulli_distribution(0.05)(rng);
    if (std::bernoulli_distribution(0.5)(rng)) {
      for (int t = 0; t < kNumTasks; ++t)
        in.task_executed_count.push_back(std::uniform_int_distribution<int>(0, 3)(rng));
    }
    if (std::bernoulli_distribution(0.5)(rng)) {
      for (int t = 0; t < kNumTasks; ++t)
        in.robot_can_run.push_back(std::bernoulli_distribution(0.8)(rng));
    }
    const Decision d = dut.decide(in);
    EXPECT_EQ(d.decision_id, trial + 1);
    const Decision e = twin.decide(in);
    EXPECT_EQ(d.task, e.task);
    EXPECT_EQ(d.reason, e.reason);

    // Paper 000 §IV, recomputed here from the input: a task may run unless its station is
    // the worker's current or next SKT's (or the robot cannot run it); its priority is the
    // accesses of the SKTs at its station minus the times it ran; the robot waits on a
    // human error, else runs the most needed task (> 0), ties to the lower task number.
    std::array<double, kNumTasks> need{};
    std::array<bool, kNumTasks> may_run{};
    int expected = 0;  // task number, 0 = wait
    for (int j = 0; j < kNumTasks; ++j) {
      const int64_t ran = in.task_executed_count.empty() ? served[j] : in.task_executed_count[j];
      need[j] = -static_cast<double>(ran);
      for (size_t k = 0; k < in.skt_station.size(); ++k) {
        if (in.skt_station[k] == kTaskStation[j]) need[j] += in.skt_access_count[k];
      }
      may_run[j] = in.robot_can_run.empty() || in.robot_can_run[j];
      for (int skt : {in.current_skt, in.estimated_next_skt}) {
        if (skt >= 0 && in.skt_station[skt] == kTaskStation[j]) may_run[j] = false;
      }
      if (may_run[j] && need[j] > 0 && (expected == 0 || need[j] > need[expected - 1])) {
        expected = j + 1;
      }
      EXPECT_EQ(d.priority[j], need[j]) << "trial " << trial << " task " << j + 1;
      EXPECT_EQ(d.executable[j], may_run[j]) << "trial " << trial << " task " << j + 1;
    }
    const bool same_skt = in.current_skt >= 0 && in.current_skt == in.estimated_next_skt;
    if (same_skt || in.human_error) expected = 0;
    ASSERT_EQ(static_cast<int>(d.task), expected) << "trial " << trial << ": " << d.to_string();

    const bool same = in.current_skt >= 0 && in.current_skt == in.estimated_next_skt;
    if (same || in.human_error) {
      EXPECT_EQ(d.task, Task::kWait);
      EXPECT_TRUE(d.human_error);
      ++waited_error;
    }
    if (d.task == Task::kWait) continue;
    ++chosen;
    const Station st = task_station(d.task);
    for (int skt : {in.current_skt, in.estimated_next_skt}) {
      if (skt >= 0 && in.skt_station[skt]) {
        EXPECT_NE(*in.skt_station[skt], st) << "trial " << trial << ": " << d.to_string();
      }
    }
    const int i = static_cast<int>(d.task) - 1;
    if (!in.robot_can_run.empty()) {
      EXPECT_TRUE(in.robot_can_run[i]);
    }
    // Serve the chosen task so later counts move, exercising the kept counts too.
    ++served[i];
    dut.on_task_started(d.task, in.utime);
    dut.on_task_done(d.task, in.utime, true);
    twin.on_task_started(d.task, in.utime);
    twin.on_task_done(d.task, in.utime, true);
  }
  // The sweep must exercise both outcomes, or it proves nothing.
  EXPECT_GT(chosen, n / 10);
  EXPECT_GT(waited_error, n / 50);
}

}  // namespace
}  // namespace hrc::selection
