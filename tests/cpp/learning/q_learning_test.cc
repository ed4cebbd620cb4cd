#include "learning/q_learning.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>

#include "common/error.h"
#include "learning/mdp.h"

namespace hrc::learning {
namespace {

TEST(QTable, GreedyTiesGoToLowestIndex) {
  QTable dut(2, 3, 0.5);
  EXPECT_EQ(dut.greedy_action(0), 0);
  dut.set_value(0, 2, 1.0);
  dut.set_value(0, 1, 1.0);
  EXPECT_EQ(dut.greedy_action(0), 1);
  EXPECT_DOUBLE_EQ(dut.max_value(0), 1.0);
  EXPECT_EQ(dut.greedy_action(0, {true, false, true}), 2);
  EXPECT_EQ(dut.greedy_policy(), (std::vector<int>{1, 0}));
}

TEST(QTable, RejectsBadInput) {
  EXPECT_THROW(QTable(0, 3), InputError);
  EXPECT_THROW(QTable(3, -1), InputError);
  EXPECT_THROW(QTable(2, 2, NAN), InputError);
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(2, 2);
  m(1, 1) = INFINITY;
  EXPECT_THROW(QTable{m}, InputError);
  QTable dut(2, 2);
  EXPECT_THROW(dut.value(2, 0), InputError);
  EXPECT_THROW(dut.value(0, -1), InputError);
  EXPECT_THROW(dut.set_value(0, 0, NAN), InputError);
  EXPECT_THROW(dut.greedy_action(0, {true}), InputError);
  EXPECT_THROW(dut.greedy_action(0, {false, false}), InputError);
}

TEST(QLearningParams, DefaultsArePaper001AndValidate) {
  const QLearningParams dut;
  EXPECT_DOUBLE_EQ(dut.alpha, 0.1);  // paper 001 §IV.A
  EXPECT_DOUBLE_EQ(dut.gamma, 0.6);
  EXPECT_DOUBLE_EQ(dut.epsilon_initial, 0.1);
  EXPECT_NO_THROW(dut.validate());
  auto bad = [](auto change) {
    QLearningParams p;
    change(p);
    return p;
  };
  EXPECT_THROW(bad([](auto& p) { p.alpha = 0.0; }).validate(), ModelError);
  EXPECT_THROW(bad([](auto& p) { p.alpha = 1.1; }).validate(), ModelError);
  EXPECT_THROW(bad([](auto& p) { p.alpha = NAN; }).validate(), ModelError);
  EXPECT_THROW(bad([](auto& p) { p.gamma = -0.1; }).validate(), ModelError);
  EXPECT_THROW(bad([](auto& p) { p.gamma = 1.01; }).validate(), ModelError);
  EXPECT_THROW(bad([](auto& p) { p.epsilon_initial = 1.5; }).validate(), ModelError);
  EXPECT_THROW(bad([](auto& p) { p.epsilon_decay = 0.0; }).validate(), ModelError);
  EXPECT_THROW(bad([](auto& p) { p.epsilon_min = 0.2; }).validate(), ModelError);
  try {
    bad([](auto& p) { p.alpha = 2.0; }).validate();
    FAIL() << "alpha = 2 accepted";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("alpha"), std::string::npos);
  }
  EXPECT_NE(dut.to_string().find("gamma=0.6"), std::string::npos);
}

TEST(QLearningParams, EpsilonScheduleDecaysGeometricallyToTheFloor) {
  QLearningParams dut;
  dut.epsilon_initial = 0.5;
  dut.epsilon_decay = 0.5;
  dut.epsilon_min = 0.1;
  EXPECT_DOUBLE_EQ(dut.epsilon_at(0), 0.5);
  EXPECT_DOUBLE_EQ(dut.epsilon_at(1), 0.25);
  EXPECT_DOUBLE_EQ(dut.epsilon_at(2), 0.125);
  EXPECT_DOUBLE_EQ(dut.epsilon_at(3), 0.1);
  EXPECT_DOUBLE_EQ(dut.epsilon_at(1000), 0.1);
  EXPECT_THROW(dut.epsilon_at(-1), InputError);
  QLearning learner(1, 2, dut, 1);
  EXPECT_DOUBLE_EQ(learner.epsilon(), 0.5);
  learner.end_episode();
  EXPECT_DOUBLE_EQ(learner.epsilon(), 0.25);
  EXPECT_EQ(learner.episodes(), 1);
}

// Past ε < 2^-33 the learner stops computing ε every episode; what it reports is still
// exactly epsilon_at, it never explores, and setting the count back explores again.
TEST(QLearning, EpsilonStaysExactOnceTooSmallToExplore) {
  const QLearningParams paper;  // 0.1 · 0.99^n < 2^-33 from n = 2047
  QLearning learner(1, 6, paper, 3);
  learner.set_q_table(QTable(Eigen::MatrixXd{{0.0, 0.0, 5.0, 0.0, 0.0, 0.0}}));
  for (int64_t n = 1; n <= 4000; ++n) {
    learner.end_episode();
    ASSERT_EQ(learner.epsilon(), paper.epsilon_at(n)) << "after " << n << " episodes";
  }
  for (int k = 0; k < 20000; ++k) ASSERT_EQ(learner.select_action(0), 2);
  learner.set_episodes(0);
  EXPECT_EQ(learner.epsilon(), 0.1);
  int explored = 0;
  for (int k = 0; k < 20000; ++k) explored += learner.select_action(0) != 2;
  EXPECT_NEAR(explored / 20000.0, 0.1 * 5.0 / 6.0, 0.01);  // ε · (5 of 6 actions not greedy)
}

TEST(QLearning, UpdateFollowsEquationThree) {
  QLearningParams p;
  p.alpha = 0.5;
  p.gamma = 0.9;
  QLearning dut(2, 2, p, 7);
  // Q(0,0) = 0 + 0.5 (1 + 0.9·0 − 0) = 0.5
  EXPECT_DOUBLE_EQ(dut.update(0, 0, 1.0, 1), 1.0);
  EXPECT_DOUBLE_EQ(dut.q_table().value(0, 0), 0.5);
  // Q(1,1) = 0 + 0.5 (2 + 0.9·max Q(0,·) − 0) = 0.5 (2 + 0.45) = 1.225
  EXPECT_DOUBLE_EQ(dut.update(1, 1, 2.0, 0), 2.45);
  EXPECT_DOUBLE_EQ(dut.q_table().value(1, 1), 1.225);
  // Terminal: no bootstrap. Q(0,0) = 0.5 + 0.5 (−1 − 0.5) = −0.25
  EXPECT_DOUBLE_EQ(dut.update(0, 0, -1.0, 1, true), -1.5);
  EXPECT_DOUBLE_EQ(dut.q_table().value(0, 0), -0.25);
  EXPECT_EQ(dut.num_updates(), 3);
  EXPECT_THROW(dut.update(0, 0, NAN, 1), InputError);
  EXPECT_THROW(dut.update(0, 2, 1.0, 1), InputError);
  EXPECT_THROW(dut.update(0, 0, 1.0, 2), InputError);
  EXPECT_EQ(dut.num_updates(), 3);
}

TEST(QLearning, EpsilonGreedyFrequenciesMatchEpsilon) {
  QLearningParams p;
  p.epsilon_initial = 0.3;
  p.epsilon_decay = 1.0;
  QLearning dut(1, 4, p, 12345);
  QTable q(1, 4);
  q.set_value(0, 2, 1.0);
  dut.set_q_table(q);
  std::map<int, int> counts;
  const int n = 40000;
  for (int i = 0; i < n; ++i) ++counts[dut.select_action(0)];
  // P(greedy) = 1 − ε + ε/4 = 0.775; P(other) = ε/4 = 0.075 each.
  EXPECT_NEAR(counts[2] / static_cast<double>(n), 0.775, 0.01);
  for (int a : {0, 1, 3}) EXPECT_NEAR(counts[a] / static_cast<double>(n), 0.075, 0.006);
  // Restricted to a mask the excluded actions never appear.
  for (int i = 0; i < 2000; ++i) {
    const int a = dut.select_action(0, {true, true, false, false});
    EXPECT_TRUE(a == 0 || a == 1);
  }
}

// Known answers: seed 0 gives the state of splitmix64's first four outputs from 0
// (published vectors e220a8397b1dcdaf, 6e789e6aa1b965f4, ...); the outputs are the
// reference xoshiro256plusplus.c's next() on that state, worked out by hand-transcribed
// 64-bit arithmetic.
TEST(Xoshiro256pp, MatchesTheReferenceFromSplitmixSeeding) {
  Xoshiro256pp dut(0);
  EXPECT_EQ(dut(), 0x53175d61490b23dfULL);
  EXPECT_EQ(dut(), 0x61da6f3dc380d507ULL);
  EXPECT_EQ(dut(), 0x5c0fdf91ec9a7bfcULL);
  Xoshiro256pp a(7), b(7), c(8);
  EXPECT_EQ(a(), b());
  EXPECT_NE(a(), c());
}

// Greedy ties are drawn uniformly (the pick-th tied action from one draw's low half),
// within a mask too, and a table wider than 64 actions takes the counted path.
TEST(QLearning, GreedyTiesAreUniform) {
  QLearningParams p;
  p.epsilon_initial = 0.0;
  p.epsilon_min = 0.0;
  QLearning dut(1, 6, p, 99);
  QTable q(1, 6);
  for (int a : {1, 3, 4}) q.set_value(0, a, 2.0);
  dut.set_q_table(q);
  std::map<int, int> counts;
  const int n = 30000;
  for (int i = 0; i < n; ++i) ++counts[dut.select_action(0)];
  ASSERT_EQ(counts.size(), 3u);
  for (int a : {1, 3, 4}) EXPECT_NEAR(counts[a] / static_cast<double>(n), 1.0 / 3.0, 0.012);
  counts.clear();
  for (int i = 0; i < n; ++i) ++counts[dut.select_action(0, {true, true, true, true, false, true})];
  ASSERT_EQ(counts.size(), 2u);  // 4 is masked out: 1 and 3 remain tied
  EXPECT_NEAR(counts[1] / static_cast<double>(n), 0.5, 0.012);

  const int wide = 100;
  QLearning big(1, wide, p, 5);
  QTable qb(1, wide);
  for (int a : {10, 70, 99}) qb.set_value(0, a, 1.0);
  big.set_q_table(qb);
  counts.clear();
  for (int i = 0; i < n; ++i) ++counts[big.select_action(0)];
  ASSERT_EQ(counts.size(), 3u);
  for (int a : {10, 70, 99}) EXPECT_NEAR(counts[a] / static_cast<double>(n), 1.0 / 3.0, 0.012);
}

TEST(QLearning, SameSeedSameChoices) {
  QLearningParams p;
  p.epsilon_initial = 0.5;
  QLearning a(3, 3, p, 99), b(3, 3, p, 99), c(3, 3, p, 100);
  std::vector<int> ra, rb, rc;
  for (int i = 0; i < 200; ++i) {
    ra.push_back(a.select_action(i % 3));
    rb.push_back(b.select_action(i % 3));
    rc.push_back(c.select_action(i % 3));
  }
  EXPECT_EQ(ra, rb);
  EXPECT_NE(ra, rc);
}

// A deterministic 5-state chain, actions left = 0 / right = 1; state 4 is terminal.
// Moving right from 3 into 4 pays +10 (paper 001's r = 10); every other step −1.
Mdp chain() {
  Mdp m(5, 2);
  for (int s = 0; s < 4; ++s) {
    m.set_transition(s, 0, std::max(0, s - 1), 1.0, -1.0);
    m.set_transition(s, 1, s + 1, 1.0, s + 1 == 4 ? 10.0 : -1.0);
  }
  m.validate();
  return m;
}

TEST(QLearning, ConvergesToValueIterationQOnDeterministicChain) {
  const Mdp mdp = chain();
  QLearningParams p;
  p.alpha = 0.5;
  p.gamma = 0.6;  // paper 001 §IV.A
  p.epsilon_initial = 1.0;
  p.epsilon_decay = 0.995;
  p.epsilon_min = 0.3;
  QLearning dut(5, 2, p, 2026);
  std::mt19937_64 start_rng(4242);
  std::uniform_int_distribution<int> start(0, 3);
  for (int episode = 0; episode < 3000; ++episode) {
    int s = start(start_rng);
    for (int step = 0; step < 50 && s != 4; ++step) {
      const int a = dut.select_action(s);
      const int s2 = a == 1 ? s + 1 : std::max(0, s - 1);
      const double r = mdp.reward(s, a, s2);
      dut.update(s, a, r, s2, mdp.terminal(s2));
      s = s2;
    }
    dut.end_episode();
  }
  const ValueIterationResult vi = value_iteration(mdp, p.gamma, 1e-13);
  // Known answer: V(3) = 10, V(2) = −1 + 0.6·10 = 5, V(1) = −1 + 3 = 2, V(0) = 0.2.
  EXPECT_NEAR(vi.value(3), 10.0, 1e-9);
  EXPECT_NEAR(vi.value(2), 5.0, 1e-9);
  EXPECT_NEAR(vi.value(1), 2.0, 1e-9);
  EXPECT_NEAR(vi.value(0), 0.2, 1e-9);
  for (int s = 0; s < 4; ++s) {
    for (int a = 0; a < 2; ++a) {
      EXPECT_NEAR(dut.q_table().value(s, a), vi.q(s, a), 1e-6) << "s=" << s << " a=" << a;
    }
    EXPECT_EQ(dut.greedy_action(s), vi.policy[s]);
  }
}

// Property: on random deterministic MDPs (γ < 1, no terminals) Q-learning with uniform
// exploration and α = 1 converges to the value-iteration Q (seeded sweep).
TEST(QLearning, SeededSweepMatchesValueIterationOnRandomDeterministicMdps) {
  std::mt19937_64 rng(777);
  for (int trial = 0; trial < 20; ++trial) {
    const int ns = 2 + trial % 5, na = 2 + trial % 3;
    std::uniform_int_distribution<int> next(0, ns - 1);
    std::uniform_real_distribution<double> rew(-1.0, 1.0);
    Mdp mdp(ns, na);
    for (int s = 0; s < ns; ++s)
      for (int a = 0; a < na; ++a) mdp.set_transition(s, a, next(rng), 1.0, rew(rng));
    QLearningParams p;
    p.alpha = 1.0;
    p.gamma = 0.7;
    p.epsilon_initial = 1.0;
    p.epsilon_decay = 1.0;
    QLearning dut(ns, na, p, 1000 + trial);
    std::uniform_int_distribution<int> any_state(0, ns - 1);
    for (int sweep = 0; sweep < 200; ++sweep) {
      const int s = any_state(rng);
      for (int k = 0; k < 50; ++k) {
        const int a = dut.select_action(s);
        int s2 = 0;
        for (int j = 0; j < ns; ++j)
          if (mdp.probability(s, a, j) == 1.0) s2 = j;
        dut.update(s, a, mdp.reward(s, a, s2), s2);
      }
      for (int s0 = 0; s0 < ns; ++s0) {
        for (int a = 0; a < na; ++a) {
          int s2 = 0;
          for (int j = 0; j < ns; ++j)
            if (mdp.probability(s0, a, j) == 1.0) s2 = j;
          dut.update(s0, a, mdp.reward(s0, a, s2), s2);
        }
      }
    }
    const ValueIterationResult vi = value_iteration(mdp, p.gamma, 1e-13);
    EXPECT_LT((dut.q_table().values() - vi.q).cwiseAbs().maxCoeff(), 1e-8) << "trial " << trial;
  }
}

TEST(QLearning, RejectsBadConstruction) {
  QLearningParams p;
  p.gamma = 2.0;
  EXPECT_THROW(QLearning(2, 2, p, 1), ModelError);
  EXPECT_THROW(QLearning(0, 2, QLearningParams{}, 1), InputError);
  QLearning dut(2, 2, QLearningParams{}, 1);
  EXPECT_THROW(dut.set_q_table(QTable(3, 2)), InputError);
  EXPECT_THROW(dut.set_episodes(-1), InputError);
  EXPECT_THROW(dut.select_action(5), InputError);
}

}  // namespace
}  // namespace hrc::learning
