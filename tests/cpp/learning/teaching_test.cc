// Learning from feedback (paper 000 §V.B): the three reward cases of eq. (3) by hand, a
// revision, the experience MDP, and the journal surviving torn and damaged writes.
#include "learning/teaching.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "common/error.h"

namespace hrc::learning {
namespace {

QLearningParams paper_params() {
  QLearningParams p;
  p.alpha = 0.1;  // paper 000 §VI.A
  p.gamma = 0.9;
  return p;
}

TaughtStep step(int64_t id, int s, int a, int s2, int taught = -1, bool revision = false) {
  TaughtStep t;
  t.utime = id * 1000;
  t.decision_id = id;
  t.state = s;
  t.action = a;
  t.next_state = s2;
  t.taught = taught;
  t.revision = revision;
  return t;
}

/// A late correction: decision @p id should have been @p taught.
TaughtStep revise(int64_t id, int taught) {
  TaughtStep t = step(id, 0, 0, 0, taught, true);
  t.utime = 100000 + id;
  return t;
}

std::string temp_path(const std::string& name) {
  const auto p = std::filesystem::path(::testing::TempDir()) / name;
  std::filesystem::remove(p);
  return p.string();
}

// Q values worked out by hand with α = 0.1, γ = 0.9, R = 1; Q starts at R / (1 − γ) = 10.
TEST(FeedbackLearnerTest, ThreeRewardCasesByHand) {
  FeedbackLearner dut(2, 3, paper_params());
  EXPECT_DOUBLE_EQ(dut.q().value(1, 2), 10.0);
  // 1. No feedback: the executed action is rewarded. Q(0,1) = 10 + 0.1 (1 + 0.9·10 − 10)
  //    = 10: an action that is always right keeps the value of being right.
  dut.apply(step(1, 0, 1, 1));
  EXPECT_NEAR(dut.q().value(0, 1), 10.0, 1e-12);
  // 2. Feedback 2 for action 0 in state 1: Q(1,0) = 10 + 0.1 (−1 + 9 − 10) = 9.8, and
  //    Q(1,2) = 10 + 0.1 (1 + 9 − 10) = 10: the taught task is now above the corrected one.
  dut.apply(step(2, 1, 0, 0, 2));
  EXPECT_NEAR(dut.q().value(1, 0), 9.8, 1e-12);
  EXPECT_NEAR(dut.q().value(1, 2), 10.0, 1e-12);
  EXPECT_EQ(dut.greedy_action(1), 2);  // among what state 1 has seen: 0 (9.8) and 2 (10)
  // Corrected again: Q(1,0) = 9.8 + 0.1 (−1 + 9 − 9.8) = 9.62.
  dut.apply(step(3, 1, 0, 0, 2));
  EXPECT_NEAR(dut.q().value(1, 0), 9.62, 1e-12);
  // 3. Feedback naming the executed action itself is a reward, as no feedback: from
  //    9.62, Q(1,0) = 9.62 + 0.1 (1 + 0.9·10 − 9.62) = 9.658.
  dut.apply(step(4, 1, 0, 0, 0));
  EXPECT_NEAR(dut.q().value(1, 0), 9.658, 1e-12);
  // A revision of decision 2: task 1, not 2. Q(1,2) = 10 + 0.1 (−1 + 9 − 10) = 9.8;
  // Q(1,1) = 10 + 0.1 (1 + 9 − 10) = 10.
  dut.apply(revise(2, 1));
  EXPECT_EQ(dut.steps(), 5);
  EXPECT_NEAR(dut.q().value(1, 2), 9.8, 1e-12);
  EXPECT_NEAR(dut.q().value(1, 1), 10.0, 1e-12);
  EXPECT_EQ(dut.greedy_action(1), 1);
  // Revision of a decision never seen, and bad numbers.
  TaughtStep bad = step(99, 0, 0, 0, 1, true);
  EXPECT_THROW(dut.apply(bad), InputError);
  EXPECT_THROW(dut.apply(step(6, 0, 0, 0, 3)), InputError);
  EXPECT_THROW(dut.apply(step(6, 2, 0, 0)), InputError);
}

TEST(FeedbackLearnerTest, ExperienceMdpHasTaughtTransitionsAndQAsReward) {
  FeedbackLearner dut(2, 3, paper_params());
  dut.apply(step(1, 0, 1, 1));
  dut.apply(step(2, 1, 0, 0, 2));
  dut.apply(step(3, 0, 1, 1, 1));
  dut.apply(revise(2, 1));
  const Mdp m = dut.mdp();
  EXPECT_EQ(m.probability(0, 1, 1), 1.0);
  EXPECT_EQ(m.probability(1, 0, 0), 1.0);
  EXPECT_EQ(m.probability(1, 1, 0), 1.0);  // taught by the revision
  EXPECT_FALSE(m.available(1, 2));         // revised away
  EXPECT_FALSE(m.available(0, 0));
  EXPECT_DOUBLE_EQ(m.reward(1, 1, 0), dut.q().value(1, 1));
  EXPECT_TRUE(dut.visited(0));
  EXPECT_TRUE(dut.visited(1));
}

TEST(TeachingJournalTest, RoundTripAndReplayGiveTheSameQ) {
  const std::string path = temp_path("journal_roundtrip.bin");
  FeedbackLearner a(4, 5, paper_params());
  {
    TeachingJournal j(path, 4, 5, true);
    const std::vector<TaughtStep> steps{step(1, 0, 1, 2), step(2, 2, 0, 3, 4), step(3, 3, 4, 1),
                                        step(4, 1, 2, 0, 0), revise(2, 3)};
    for (const auto& s : steps) {
      j.append(s, s.taught >= 0 || s.revision);
      a.apply(s);
    }
  }
  TeachingJournal back(path, 4, 5, false);
  ASSERT_EQ(back.steps().size(), 5u);
  EXPECT_EQ(back.torn_bytes(), 0);
  FeedbackLearner b(4, 5, paper_params());
  b.replay(back);
  EXPECT_EQ(a.q().values(), b.q().values());  // bit for bit
}

TEST(TeachingJournalTest, TornLastRecordIsCutDamagedMiddleIsAnError) {
  const std::string path = temp_path("journal_torn.bin");
  {
    TeachingJournal j(path, 3, 5, true);
    for (int i = 1; i <= 3; ++i) j.append(step(i, 0, 1, 2, i % 2 ? -1 : 3));
  }
  const auto size = std::filesystem::file_size(path);
  std::filesystem::resize_file(path, size - 10);  // the last write cut short by a kill
  {
    TeachingJournal j(path, 3, 5, true);
    EXPECT_EQ(j.steps().size(), 2u);
    EXPECT_EQ(j.torn_bytes(), 38);
    j.append(step(4, 1, 0, 0, 2));  // appends after the cut, parseable
  }
  TeachingJournal again(path, 3, 5, false);
  ASSERT_EQ(again.steps().size(), 3u);
  EXPECT_EQ(again.steps()[2].decision_id, 4);
  // A flipped byte in record 0 with records after it: damage, not a torn write.
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(32 + 5);
    f.put('\x7f');
  }
  try {
    TeachingJournal bad(path, 3, 5, false);
    FAIL() << "a damaged record was accepted";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("record 0"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("byte 32"), std::string::npos) << e.what();
  }
}

TEST(TeachingJournalTest, ForeignFilesAndOtherStateSpacesAreRefused) {
  const std::string path = temp_path("journal_foreign.bin");
  { TeachingJournal j(path, 3, 5, true); }
  EXPECT_THROW(TeachingJournal(path, 4, 5, false), ModelError);
  std::ofstream(path, std::ios::binary | std::ios::trunc) << "this is not a journal at all, "
                                                             "just text";
  EXPECT_THROW(TeachingJournal(path, 3, 5, true), ModelError);
  const std::string missing = temp_path("journal_missing.bin");
  EXPECT_TRUE(TeachingJournal(missing, 3, 5, false).steps().empty());
  TeachingJournal ro(missing, 3, 5, false);
  EXPECT_THROW(ro.append(step(1, 0, 0, 0)), InputError);
}

}  // namespace
}  // namespace hrc::learning
