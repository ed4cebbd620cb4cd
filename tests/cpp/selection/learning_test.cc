// The learning-time and after-learning selectors of paper 000 §V: the rule acts while the
// worker's feedback teaches; after learning the taught task is chosen where the rule
// would not choose it, safety first; the journal resumes what was taught.
#include "selection/learning.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <set>

#include "common/error.h"

namespace hrc::selection {
namespace {

std::string temp_path(const std::string& name) {
  const auto p = std::filesystem::path(::testing::TempDir()) / name;
  std::filesystem::remove(p);
  return p.string();
}

// Two SKTs: 0 at WS1, 1 at WS3; two work-time classes.
SelectionInput input(int64_t utime, int cur, int prev, int cls, int64_t ws1, int64_t ws3) {
  SelectionInput in;
  in.utime = utime;
  in.current_skt = cur;
  in.previous_skt = prev;
  in.work_time_class = cls;
  in.skt_station = {Station::kWs1, Station::kWs3};
  in.skt_access_count = {ws1, ws3};
  return in;
}

TEST(LearningStatesTest, EveryTripleHasItsOwnState) {
  const LearningStates dut(3, 2);
  EXPECT_EQ(dut.num_states(), 4 * 4 * 3);
  std::set<int> seen;
  for (int cur = -1; cur < 3; ++cur) {
    for (int prev = -1; prev < 3; ++prev) {
      for (int cls = -1; cls < 2; ++cls) {
        SelectionInput in;
        in.current_skt = cur;
        in.previous_skt = prev;
        in.work_time_class = cls;
        const int s = dut.state(in);
        EXPECT_GE(s, 0);
        EXPECT_LT(s, dut.num_states());
        seen.insert(s);
      }
    }
  }
  EXPECT_EQ(seen.size(), 48u);
  EXPECT_THROW(LearningStates(0, 2), ModelError);
}

class LearningSelectorTest : public ::testing::Test {
 protected:
  LearningStates states_{2, 2};
  // One journal per test: ctest runs tests of one executable in parallel.
  std::string path_ = temp_path(
      std::string("journal_") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
};

TEST_F(LearningSelectorTest, TrainingLearnsTheTaughtTaskAndResumes) {
  TrainingSelector dut(states_, path_);
  // WS3 never recognised (SKT too small): the rule sees no need and waits.
  const SelectionInput idle = input(1000000, -1, 0, 1, 0, 0);
  const Decision d1 = dut.decide(idle);
  EXPECT_EQ(d1.mode, Mode::kTraining);
  EXPECT_EQ(d1.task, Task::kWait);
  // The worker corrects the wait: retrieve from WS3.
  dut.on_feedback({3000000, d1.decision_id, Task::kRetrieveWs3});
  const auto& learner = dut.teacher().learner();
  const auto& q = learner.q();
  EXPECT_EQ(learner.greedy_action(states_.state(idle)), 3);
  EXPECT_EQ(dut.teacher().journal().steps().size(), 1u);
  // The rule refills after a WS1 access; no feedback: rewarded once the window passes.
  const SelectionInput after_ws1 = input(4000000, 1, 0, 1, 1, 0);
  const Decision d2 = dut.decide(after_ws1);
  EXPECT_EQ(d2.task, Task::kRefillBlocks);
  dut.on_task_started(d2.task, 4000000);
  dut.observe(input(9000000, 1, 0, 1, 1, 0));
  EXPECT_EQ(dut.teacher().journal().steps().size(), 1u);  // still open
  dut.observe(input(15000000, 1, 0, 1, 1, 0));
  EXPECT_EQ(dut.teacher().journal().steps().size(), 2u);
  EXPECT_EQ(learner.greedy_action(states_.state(after_ws1)), 1);
  // Bad feedback is refused and teaches nothing.
  EXPECT_THROW(dut.on_feedback({16000000, 99, Task::kRefillBlocks}), InputError);
  EXPECT_EQ(dut.teacher().journal().steps().size(), 2u);
  // A new process resumes from the journal with the same values.
  TrainingSelector resumed(states_, path_);
  EXPECT_EQ(resumed.teacher().learner().q().values(), q.values());
}

TEST_F(LearningSelectorTest, AfterLearningActsOnTheTaughtTaskSafetyFirst) {
  {
    TrainingSelector train(states_, path_);
    const Decision d = train.decide(input(1000000, -1, 0, 1, 0, 0));
    train.on_feedback({3000000, d.decision_id, Task::kRetrieveWs3});
    train.finish(input(20000000, -1, 0, 1, 0, 0));
  }
  AfterLearningSelector dut(states_, path_);
  // Where the rule would wait (no need counted), the learned task: retrieve from WS3.
  const Decision d = dut.decide(input(1000000, -1, 0, 1, 0, 0));
  EXPECT_EQ(d.mode, Mode::kAfterLearning);
  EXPECT_EQ(d.task, Task::kRetrieveWs3) << d.reason;
  EXPECT_NE(d.reason.find("taught"), std::string::npos);
  // Not when the worker is at WS3 (safety exclusion of §IV comes first).
  SelectionInput at_ws3 = input(2000000, 1, 0, 1, 0, 0);
  const Decision safe = dut.decide(at_ws3);
  EXPECT_NE(safe.task, Task::kRetrieveWs3);
  EXPECT_FALSE(safe.executable[2]);
  // Not when the robot cannot run it (nothing at WS3).
  SelectionInput empty = input(3000000, -1, 0, 1, 0, 0);
  empty.robot_can_run = {true, true, false, true};
  EXPECT_NE(dut.decide(empty).task, Task::kRetrieveWs3);
  // A human error waits, whatever was learned.
  SelectionInput error = input(4000000, -1, 0, 1, 0, 0);
  error.human_error = true;
  const Decision wait = dut.decide(error);
  EXPECT_TRUE(wait.human_error);
  EXPECT_EQ(wait.task, Task::kWait);
  // A state the training never saw: the §IV rule.
  const Decision unseen = dut.decide(input(5000000, 0, 1, 0, 1, 0));
  EXPECT_NE(unseen.reason.find("not in the training experience"), std::string::npos);
  // Without reteach the paper's after-learning system learns nothing more.
  const size_t n = dut.teacher().journal().steps().size();
  dut.on_feedback({6000000, d.decision_id, Task::kWait});
  EXPECT_EQ(dut.teacher().journal().steps().size(), n);
}

TEST_F(LearningSelectorTest, ReteachAndAskGoBeyondThePaper) {
  {
    TrainingSelector train(states_, path_);
    const Decision d = train.decide(input(1000000, -1, 0, 1, 0, 0));
    train.on_feedback({3000000, d.decision_id, Task::kRetrieveWs3});
  }
  LearningParams reteach;
  reteach.reteach = true;
  {
    AfterLearningSelector dut(states_, path_, reteach);
    const Decision d = dut.decide(input(1000000, -1, 0, 1, 0, 0));
    ASSERT_EQ(d.task, Task::kRetrieveWs3);
    // The worker re-teaches: in this state the robot should refill instead.
    for (int i = 0; i < 20; ++i) {
      const Decision again = dut.decide(input(2000000 + i * 20000000, -1, 0, 1, 0, 0));
      if (again.task == Task::kRefillBlocks) break;
      dut.on_feedback({2000000 + i * 20000000 + 1000, again.decision_id, Task::kRefillBlocks});
    }
    EXPECT_EQ(dut.decide(input(500000000, -1, 0, 1, 0, 0)).task, Task::kRefillBlocks);
  }
  LearningParams ask;
  ask.ask_margin = 100.0;  // always unsure: ask
  AfterLearningSelector dut(states_, path_, ask);
  const Decision d = dut.decide(input(1000000, -1, 0, 1, 0, 0));
  EXPECT_TRUE(d.asking);
  EXPECT_EQ(d.task, Task::kWait);
  EXPECT_EQ(dut.asks(), 1);
  dut.on_feedback({2000000, d.decision_id, Task::kSupplyContainer});  // the answer
  EXPECT_EQ(dut.decide(input(3000000, -1, 0, 1, 0, 0)).task, Task::kSupplyContainer);
}

}  // namespace
}  // namespace hrc::selection
