#include "learning/span_value_iteration.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/error.h"

namespace hrc::learning {
namespace {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

std::vector<DenseTransition> views(const std::vector<RowMatrix>& p) {
  std::vector<DenseTransition> out;
  for (const auto& m : p) out.emplace_back(m.data(), m.rows(), m.cols());
  return out;
}

std::vector<SparseTransition> views(
    const std::vector<Eigen::SparseMatrix<double, Eigen::RowMajor, int>>& p) {
  std::vector<SparseTransition> out;
  for (const auto& m : p) {
    out.emplace_back(m.rows(), m.cols(), m.nonZeros(), m.outerIndexPtr(), m.innerIndexPtr(),
                     m.valuePtr());
  }
  return out;
}

// Three states, actions back = 0 and on = 1, γ = 0.9, R(s, a) expected rewards:
//   s0: back → s0, on → s1;  s1: back → s0, on → s2 w.p. 0.8 else s1;  s2 absorbing, R = 1.
// By hand: V(s2) = 1/(1 − 0.9) = 10; V(s1) = 0.9 (0.8·10 + 0.2 V(s1)) ⇒ V(s1) = 7.2/0.82;
// V(s0) = 0.9 V(s1); policy (on, on, back: a tie at s2 goes to the lower index).
struct Chain {
  std::vector<RowMatrix> p{RowMatrix::Zero(3, 3), RowMatrix::Zero(3, 3)};
  Eigen::MatrixXd r = Eigen::MatrixXd::Zero(3, 2);
  Chain() {
    p[0](0, 0) = 1;
    p[1](0, 1) = 1;
    p[0](1, 0) = 1;
    p[1](1, 2) = 0.8;
    p[1](1, 1) = 0.2;
    p[0](2, 2) = 1;
    p[1](2, 2) = 1;
    r.row(2).setConstant(1.0);
  }
};

TEST(SpanValueIteration, HandSolvedChainDense) {
  const Chain c;
  const SpanValueIterationParams params{0.9, 1e-6, 10000};
  const ValueIterationResult r = value_iteration(views(c.p), c.r, params);
  EXPECT_EQ(r.policy, (std::vector<int>{1, 1, 0}));
  const double v1 = 7.2 / 0.82;
  const Eigen::Vector3d v_star(0.9 * v1, v1, 10.0);
  // From V₀ = 0 after k sweeps, |V_k − V*| ≤ γ^k max|R| / (1 − γ).
  const double bound = std::pow(0.9, r.iterations) / (1 - 0.9);
  EXPECT_LE((r.value - v_star).cwiseAbs().maxCoeff(), bound + 1e-12);
  EXPECT_LT(r.residual, 1e-6 * 0.1 / 0.9);
  EXPECT_GT(r.iterations, 1);
}

TEST(SpanValueIteration, SparseEqualsDenseOnTheChain) {
  const Chain c;
  std::vector<Eigen::SparseMatrix<double, Eigen::RowMajor, int>> sp;
  for (const auto& m : c.p) sp.push_back(m.sparseView());
  const SpanValueIterationParams params{0.9, 1e-6, 10000};
  const ValueIterationResult d = value_iteration(views(c.p), c.r, params);
  const ValueIterationResult s = value_iteration(views(sp), c.r, params);
  EXPECT_EQ(s.policy, d.policy);
  EXPECT_EQ(s.iterations, d.iterations);
  EXPECT_LT((s.value - d.value).cwiseAbs().maxCoeff(), 1e-12);
}

// One state: V_k − V_{k−1} = γ^{k−1} is the same everywhere, its span 0, so the span rule
// stops after one sweep where a sup-norm rule would need hundreds.
TEST(SpanValueIteration, SpanRuleStopsWhenTheChangeIsUniform) {
  std::vector<RowMatrix> p{RowMatrix::Ones(1, 1), RowMatrix::Ones(1, 1)};
  Eigen::MatrixXd r(1, 2);
  r << 1.0, 2.0;
  const ValueIterationResult res = value_iteration(views(p), r, SpanValueIterationParams{});
  EXPECT_EQ(res.iterations, 1);
  EXPECT_EQ(res.policy, (std::vector<int>{1}));
  EXPECT_DOUBLE_EQ(res.value(0), 2.0);
}

// Same policy as the sup-norm value iteration of mdp.h (run to 1e-12) on random MDPs.
TEST(SpanValueIteration, RandomMdpsMatchSupNormValueIteration) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const int ns = 5 + trial, na = 2 + trial % 3;
    std::vector<RowMatrix> p(na, RowMatrix::Zero(ns, ns));
    Eigen::MatrixXd r(ns, na);
    Mdp mdp(ns, na);
    for (int a = 0; a < na; ++a) {
      for (int s = 0; s < ns; ++s) {
        for (int j = 0; j < ns; ++j) p[a](s, j) = u(rng) < 0.3 ? u(rng) : 0.0;
        p[a](s, (s + a) % ns) += 0.1;
        p[a].row(s) /= p[a].row(s).sum();
        r(s, a) = u(rng);
        for (int j = 0; j < ns; ++j) {
          if (p[a](s, j) > 0) mdp.set_transition(s, a, j, p[a](s, j), r(s, a));
        }
      }
    }
    const ValueIterationResult ref = value_iteration(mdp, 0.9, 1e-12);
    const ValueIterationResult dut =
        value_iteration(views(p), r, SpanValueIterationParams{0.9, 1e-4, 1000});
    EXPECT_EQ(dut.policy, ref.policy) << "trial " << trial;
    EXPECT_LT(dut.iterations, ref.iterations) << "trial " << trial;
  }
}

TEST(SpanValueIteration, RejectsMalformedInput) {
  Chain c;
  Eigen::MatrixXd wrong_r = Eigen::MatrixXd::Zero(3, 3);
  EXPECT_THROW(value_iteration(views(c.p), wrong_r, SpanValueIterationParams{}), ModelError);
  c.p[1](0, 1) = 0.5;
  EXPECT_THROW(value_iteration(views(c.p), c.r, SpanValueIterationParams{}), ModelError);
  const Chain ok;
  EXPECT_THROW(value_iteration(views(ok.p), ok.r, SpanValueIterationParams{1.5, 0.01, 10}),
               ModelError);
  EXPECT_THROW(value_iteration(std::vector<DenseTransition>{}, ok.r, SpanValueIterationParams{}),
               ModelError);
}

}  // namespace
}  // namespace hrc::learning
