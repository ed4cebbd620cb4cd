#include "learning/mdp.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/error.h"

namespace hrc::learning {
namespace {

// Two states A = 0, B = 1; actions stay = 0, move = 1; deterministic; γ = 0.5.
//   A stay → A, r = 0      A move → B, r = 1
//   B stay → B, r = 2      B move → A, r = 0
// Solved by hand: at B, staying forever gives V(B) = 2 / (1 − 0.5) = 4; moving gives
// 0 + 0.5 V(A). At A, moving gives 1 + 0.5 · 4 = 3; staying gives 0.5 V(A).
// So V = (3, 4); Q(A,stay) = 0.5·3 = 1.5, Q(A,move) = 3, Q(B,stay) = 4,
// Q(B,move) = 0.5·3 = 1.5; policy (move, stay).
Mdp two_state(double move_success = 1.0) {
  Mdp m(2, 2);
  m.set_transition(0, 0, 0, 1.0, 0.0);
  m.set_transition(0, 1, 1, move_success, 1.0);
  if (move_success < 1.0) m.set_transition(0, 1, 0, 1.0 - move_success, 0.0);
  m.set_transition(1, 0, 1, 1.0, 2.0);
  m.set_transition(1, 1, 0, 1.0, 0.0);
  m.validate();
  return m;
}

TEST(ValueIteration, HandSolvedTwoStateDeterministic) {
  const Mdp dut = two_state();
  const ValueIterationResult r = value_iteration(dut, 0.5, 1e-12);
  EXPECT_NEAR(r.value(0), 3.0, 1e-9);
  EXPECT_NEAR(r.value(1), 4.0, 1e-9);
  EXPECT_NEAR(r.q(0, 0), 1.5, 1e-9);
  EXPECT_NEAR(r.q(0, 1), 3.0, 1e-9);
  EXPECT_NEAR(r.q(1, 0), 4.0, 1e-9);
  EXPECT_NEAR(r.q(1, 1), 1.5, 1e-9);
  EXPECT_EQ(r.policy, (std::vector<int>{1, 0}));
  EXPECT_LT(r.residual, 1e-12);
  EXPECT_GT(r.iterations, 1);
}

// Same, but A move succeeds with p = 0.8 and otherwise stays at A with r = 0.
// V(B) = 4 as before. Q(A,move) = 0.8 (1 + 0.5·4) + 0.2 (0 + 0.5 V(A)) = 2.4 + 0.1 V(A);
// with move optimal V(A) = 2.4 / 0.9 = 8/3; Q(A,stay) = 0.5 · 8/3 = 4/3 < 8/3 ✓;
// Q(B,move) = 0.5 · 8/3 = 4/3 < 4 ✓.
TEST(ValueIteration, HandSolvedTwoStateStochastic) {
  const Mdp dut = two_state(0.8);
  const ValueIterationResult r = value_iteration(dut, 0.5, 1e-12);
  EXPECT_NEAR(r.value(0), 8.0 / 3.0, 1e-9);
  EXPECT_NEAR(r.value(1), 4.0, 1e-9);
  EXPECT_NEAR(r.q(0, 0), 4.0 / 3.0, 1e-9);
  EXPECT_NEAR(r.q(1, 1), 4.0 / 3.0, 1e-9);
  EXPECT_EQ(r.policy, (std::vector<int>{1, 0}));
  EXPECT_NEAR(dut.expected_reward(0, 1), 0.8, 1e-12);
}

// Russell & Norvig, AIMA 3rd ed. §17.1, Fig. 17.3: the 4×3 world, γ = 1, R = −0.04 in
// non-terminal states, +1 at (4,3), −1 at (4,2), wall at (2,2); the intended move
// succeeds with 0.8, slips to either side with 0.1, bumping into walls stays put.
// Published utilities:  row 3: 0.812 0.868 0.918 +1
//                       row 2: 0.762  ###  0.660 −1
//                       row 1: 0.705 0.655 0.611 0.388
class RussellNorvigWorld {
 public:
  // States: cells (x, y) for x = 1..4, y = 1..3 except the wall, plus one absorbing "done".
  int index(int x, int y) const { return idx_[x][y]; }
  int done() const { return 11; }

  Mdp build() const {
    Mdp m(12, 4);  // actions: up, right, down, left
    const int dx[4] = {0, 1, 0, -1};
    const int dy[4] = {1, 0, -1, 0};
    for (int x = 1; x <= 4; ++x) {
      for (int y = 1; y <= 3; ++y) {
        const int s = index(x, y);
        if (s < 0) continue;
        if (x == 4 && y >= 2) {  // terminals: one "exit" action collecting ±1
          const double r = y == 3 ? 1.0 : -1.0;
          for (int a = 0; a < 4; ++a) m.set_transition(s, a, done(), 1.0, r);
          continue;
        }
        for (int a = 0; a < 4; ++a) {
          const int dirs[3] = {a, (a + 1) % 4, (a + 3) % 4};
          const double probs[3] = {0.8, 0.1, 0.1};
          for (int k = 0; k < 3; ++k) {
            int nx = x + dx[dirs[k]], ny = y + dy[dirs[k]];
            if (nx < 1 || nx > 4 || ny < 1 || ny > 3 || index(nx, ny) < 0) {
              nx = x;
              ny = y;
            }
            const int s2 = index(nx, ny);
            m.set_transition(s, a, s2, m.probability(s, a, s2) + probs[k], -0.04);
          }
        }
      }
    }
    m.validate();
    return m;
  }

  RussellNorvigWorld() {
    int n = 0;
    for (int x = 0; x <= 4; ++x)
      for (int y = 0; y <= 3; ++y) idx_[x][y] = -1;
    for (int y = 1; y <= 3; ++y)
      for (int x = 1; x <= 4; ++x)
        if (!(x == 2 && y == 2)) idx_[x][y] = n++;
  }

 private:
  int idx_[5][4];
};

TEST(ValueIteration, RussellNorvig4x3World) {
  const RussellNorvigWorld w;
  const Mdp dut = w.build();
  const ValueIterationResult r = value_iteration(dut, 1.0, 1e-12);
  const double expected[3][4] = {{0.705, 0.655, 0.611, 0.388},
                                 {0.762, NAN, 0.660, -1.0},
                                 {0.812, 0.868, 0.918, 1.0}};
  for (int y = 1; y <= 3; ++y) {
    for (int x = 1; x <= 4; ++x) {
      if (w.index(x, y) < 0) continue;
      EXPECT_NEAR(r.value(w.index(x, y)), expected[y - 1][x - 1], 5e-4)
          << "cell (" << x << ", " << y << ")";
    }
  }
  EXPECT_TRUE(dut.terminal(w.done()));
  EXPECT_EQ(r.policy[w.done()], -1);
  // AIMA Fig. 17.2(a) optimal policy: (1,1) up, (3,1) left, (3,2) up, (1,3) right.
  EXPECT_EQ(r.policy[w.index(1, 1)], 0);
  EXPECT_EQ(r.policy[w.index(3, 1)], 3);
  EXPECT_EQ(r.policy[w.index(3, 2)], 0);
  EXPECT_EQ(r.policy[w.index(1, 3)], 1);
}

// Sutton & Barto 2nd ed., Example 4.1 / Fig. 4.1: 4×4 grid, terminal corners, reward −1
// per step, γ = 1, equiprobable random policy. Published v_π:
//    0 −14 −20 −22 / −14 −18 −20 −20 / −20 −20 −18 −14 / −22 −20 −14 0
TEST(PolicyEvaluation, SuttonBartoGridworld) {
  Mdp m(16, 4);
  const int dr[4] = {-1, 0, 1, 0};
  const int dc[4] = {0, 1, 0, -1};
  for (int s = 1; s < 15; ++s) {
    for (int a = 0; a < 4; ++a) {
      int r = s / 4 + dr[a], c = s % 4 + dc[a];
      if (r < 0 || r > 3 || c < 0 || c > 3) {
        r = s / 4;
        c = s % 4;
      }
      m.set_transition(s, a, r * 4 + c, 1.0, -1.0);
    }
  }
  m.validate();
  const Eigen::MatrixXd random = Eigen::MatrixXd::Constant(16, 4, 0.25);
  const Eigen::VectorXd v = policy_evaluation(m, random, 1.0, 1e-10);
  const double expected[16] = {0,   -14, -20, -22, -14, -18, -20, -20,
                               -20, -20, -18, -14, -22, -20, -14, 0};
  for (int s = 0; s < 16; ++s) EXPECT_NEAR(v(s), expected[s], 1e-6) << "state " << s;
  // The optimal values (Fig. 4.1 right, k = ∞ greedy): minus the steps to the nearest corner.
  const ValueIterationResult opt = value_iteration(m, 1.0);
  for (int s = 0; s < 16; ++s) {
    const int r = s / 4, c = s % 4;
    const int steps = std::min(r + c, (3 - r) + (3 - c));
    EXPECT_NEAR(opt.value(s), -steps, 1e-9) << "state " << s;
  }
}

TEST(PolicyEvaluation, DeterministicMatchesHandSolution) {
  const Mdp dut = two_state();
  // Always stay: V(A) = 0, V(B) = 2 / (1 − 0.5) = 4.
  const Eigen::VectorXd v = policy_evaluation(dut, std::vector<int>{0, 0}, 0.5, 1e-12);
  EXPECT_NEAR(v(0), 0.0, 1e-9);
  EXPECT_NEAR(v(1), 4.0, 1e-9);
  // Always move: V(A) = 1 + 0.5 V(B), V(B) = 0.5 V(A) ⇒ V(A) = 1 / 0.75 = 4/3, V(B) = 2/3.
  const Eigen::VectorXd w = policy_evaluation(dut, std::vector<int>{1, 1}, 0.5, 1e-12);
  EXPECT_NEAR(w(0), 4.0 / 3.0, 1e-9);
  EXPECT_NEAR(w(1), 2.0 / 3.0, 1e-9);
}

TEST(PolicyEvaluation, RejectsMalformedPolicies) {
  const Mdp dut = two_state();
  EXPECT_THROW(policy_evaluation(dut, Eigen::MatrixXd::Constant(2, 2, 0.4), 0.5), ModelError);
  EXPECT_THROW(policy_evaluation(dut, Eigen::MatrixXd::Constant(3, 2, 0.5), 0.5), ModelError);
  EXPECT_THROW(policy_evaluation(dut, std::vector<int>{0, 2}, 0.5), ModelError);
  EXPECT_THROW(policy_evaluation(dut, std::vector<int>{0}, 0.5), ModelError);
  Mdp partial(2, 2);
  partial.set_transition(0, 0, 1, 1.0, 1.0);  // only action 0 in state 0; state 1 terminal
  Eigen::MatrixXd pi(2, 2);
  pi << 0.5, 0.5, 0.0, 0.0;
  EXPECT_THROW(policy_evaluation(partial, pi, 0.9), ModelError);
  pi << 1.0, 0.0, 0.0, 0.0;
  EXPECT_NEAR(policy_evaluation(partial, pi, 0.9)(0), 1.0, 1e-12);
}

TEST(ValueIteration, RejectsBadArguments) {
  const Mdp dut = two_state();
  EXPECT_THROW(value_iteration(dut, 1.5), ModelError);
  EXPECT_THROW(value_iteration(dut, -0.1), ModelError);
  EXPECT_THROW(value_iteration(dut, NAN), ModelError);
  EXPECT_THROW(value_iteration(dut, 0.5, 0.0), ModelError);
  // γ = 1 with a reward loop never converges: must say so rather than return garbage.
  try {
    value_iteration(dut, 1.0, 1e-10, 50);
    FAIL() << "expected ModelError";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("did not converge"), std::string::npos);
  }
}

TEST(ValueIteration, UnavailableActionsAreNanAndIgnored) {
  Mdp dut(3, 2);
  dut.set_transition(0, 0, 1, 1.0, 1.0);
  dut.set_transition(1, 0, 2, 1.0, 10.0);
  dut.set_transition(1, 1, 0, 1.0, 0.0);
  const ValueIterationResult r = value_iteration(dut, 0.9);
  EXPECT_TRUE(std::isnan(r.q(0, 1)));
  EXPECT_TRUE(std::isnan(r.q(2, 0)));
  EXPECT_EQ(r.policy, (std::vector<int>{0, 0, -1}));
  EXPECT_NEAR(r.value(1), 10.0, 1e-9);
  EXPECT_NEAR(r.value(0), 1.0 + 0.9 * 10.0, 1e-9);
  EXPECT_DOUBLE_EQ(r.value(2), 0.0);
}

TEST(Mdp, ValidatesConstruction) {
  EXPECT_THROW(Mdp(0, 2), InputError);
  EXPECT_THROW(Mdp(2, 0), InputError);
  std::vector<Eigen::MatrixXd> p(2, Eigen::MatrixXd::Identity(2, 2));
  std::vector<Eigen::MatrixXd> r(2, Eigen::MatrixXd::Zero(2, 2));
  EXPECT_NO_THROW(Mdp(p, r));
  EXPECT_THROW(Mdp(p, std::vector<Eigen::MatrixXd>(1, Eigen::MatrixXd::Zero(2, 2))),
               ModelError);
  auto bad = p;
  bad[1](0, 1) = 0.5;  // row sums to 1.5
  EXPECT_THROW(Mdp(bad, r), ModelError);
  bad = p;
  bad[0](1, 1) = NAN;
  EXPECT_THROW(Mdp(bad, r), ModelError);
  auto bad_r = r;
  bad_r[0](0, 0) = INFINITY;
  EXPECT_THROW(Mdp(p, bad_r), ModelError);
  bad = p;
  bad[0].resize(3, 3);
  EXPECT_THROW(Mdp(bad, r), ModelError);
  Mdp m(2, 2);
  EXPECT_THROW(m.set_transition(2, 0, 0, 1.0, 0.0), InputError);
  EXPECT_THROW(m.set_transition(0, 0, 0, -0.1, 0.0), InputError);
  EXPECT_THROW(m.set_transition(0, 0, 0, 0.5, NAN), InputError);
}

TEST(MdpFromExperience, CountsGiveMaximumLikelihoodAndMeanReward) {
  // (0, a=1) observed 4 times: 3× → 1 with rewards 1, 2, 3 and 1× → 0 with reward −5.
  const std::vector<Transition> log = {{0, 1, 1.0, 1}, {0, 1, 2.0, 1}, {0, 1, -5.0, 0},
                                       {0, 1, 3.0, 1}, {1, 0, 7.0, 2}};
  const Mdp dut = Mdp::from_experience(log, 3, 2);
  EXPECT_EQ(dut.count(0, 1), 4);
  EXPECT_EQ(dut.count(0, 1, 1), 3);
  EXPECT_EQ(dut.count(0, 1, 0), 1);
  EXPECT_DOUBLE_EQ(dut.probability(0, 1, 1), 0.75);
  EXPECT_DOUBLE_EQ(dut.probability(0, 1, 0), 0.25);
  EXPECT_DOUBLE_EQ(dut.reward(0, 1, 1), 2.0);
  EXPECT_DOUBLE_EQ(dut.reward(0, 1, 0), -5.0);
  EXPECT_DOUBLE_EQ(dut.probability(1, 0, 2), 1.0);
  EXPECT_DOUBLE_EQ(dut.reward(1, 0, 2), 7.0);
  EXPECT_TRUE(dut.available(0, 1));
  EXPECT_FALSE(dut.available(0, 0));
  EXPECT_TRUE(dut.terminal(2));
  EXPECT_DOUBLE_EQ(dut.expected_reward(0, 1), 0.75 * 2.0 + 0.25 * -5.0);
  EXPECT_NO_THROW(dut.validate());
}

TEST(MdpFromExperience, RejectsBadTransitions) {
  EXPECT_THROW(Mdp::from_experience({{0, 0, 1.0, 3}}, 3, 2), InputError);
  EXPECT_THROW(Mdp::from_experience({{-1, 0, 1.0, 0}}, 3, 2), InputError);
  EXPECT_THROW(Mdp::from_experience({{0, 2, 1.0, 0}}, 3, 2), InputError);
  EXPECT_THROW(Mdp::from_experience({{0, 0, NAN, 0}}, 3, 2), InputError);
}

// Property: sampling a random MDP's transitions many times and estimating it back gives
// probabilities within a few standard errors and value-iteration values close to the truth.
TEST(MdpFromExperience, SeededSweepRecoversRandomMdps) {
  std::mt19937_64 rng(20261212);
  for (int trial = 0; trial < 10; ++trial) {
    const int ns = 3 + trial % 3, na = 2 + trial % 2;
    std::vector<Eigen::MatrixXd> p(na, Eigen::MatrixXd::Zero(ns, ns));
    std::vector<Eigen::MatrixXd> r(na, Eigen::MatrixXd::Zero(ns, ns));
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int a = 0; a < na; ++a) {
      for (int s = 0; s < ns; ++s) {
        for (int s2 = 0; s2 < ns; ++s2) {
          p[a](s, s2) = u(rng) + 0.05;
          r[a](s, s2) = 2.0 * u(rng) - 1.0;
        }
        p[a].row(s) /= p[a].row(s).sum();
      }
    }
    const Mdp truth(p, r);
    std::vector<Transition> log;
    const int per_pair = 4000;
    for (int s = 0; s < ns; ++s) {
      for (int a = 0; a < na; ++a) {
        std::vector<double> row(ns);
        for (int j = 0; j < ns; ++j) row[j] = p[a](s, j);
        std::discrete_distribution<int> next(row.begin(), row.end());
        for (int k = 0; k < per_pair; ++k) {
          const int s2 = next(rng);
          log.push_back({s, a, r[a](s, s2), s2});
        }
      }
    }
    const Mdp dut = Mdp::from_experience(log, ns, na);
    for (int a = 0; a < na; ++a) {
      for (int s = 0; s < ns; ++s) {
        EXPECT_EQ(dut.count(s, a), per_pair);
        for (int s2 = 0; s2 < ns; ++s2) {
          const double q = p[a](s, s2);
          const double se = std::sqrt(q * (1 - q) / per_pair);
          EXPECT_NEAR(dut.probability(s, a, s2), q, 5 * se);
          EXPECT_NEAR(dut.reward(s, a, s2), r[a](s, s2), 1e-12);  // reward is deterministic
        }
      }
    }
    const auto vt = value_iteration(truth, 0.8);
    const auto ve = value_iteration(dut, 0.8);
    EXPECT_LT((vt.value - ve.value).cwiseAbs().maxCoeff(), 0.1) << "trial " << trial;
  }
}

}  // namespace
}  // namespace hrc::learning
