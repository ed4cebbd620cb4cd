#include "estimation/hmm.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>
#include <random>

#include "common/error.h"

// Counts heap allocations so the online filter can be shown not to allocate.
namespace {
std::atomic<bool> g_count_allocations{false};
std::atomic<long> g_allocations{0};
}  // namespace

// Out of line so that GCC does not pair the inlined free() with the builtin new.
[[gnu::noinline]] void* operator new(std::size_t size) {
  if (g_count_allocations.load()) ++g_allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace hrc::estimation {
namespace {

constexpr double kNegInf = -std::numeric_limits<double>::infinity();

// The "Healthy/Fever" example of the Wikipedia article "Viterbi algorithm".
// States: 0 Healthy, 1 Fever. Observations: 0 normal, 1 cold, 2 dizzy.
class WikipediaHmmTest : public ::testing::Test {
 protected:
  WikipediaHmmTest()
      : dut_(Eigen::Vector2d(0.6, 0.4),
             (Eigen::Matrix2d() << 0.7, 0.3, 0.4, 0.6).finished()) {
    emission_ = (Eigen::Matrix<double, 2, 3>() << 0.5, 0.4, 0.1, 0.1, 0.3, 0.6).finished();
    obs_.resize(3);
    obs_ << 0, 1, 2;
  }
  Hmm dut_;
  Eigen::MatrixXd emission_;
  Eigen::VectorXi obs_;
};

TEST_F(WikipediaHmmTest, ViterbiPathIsHealthyHealthyFever) {
  const auto [log_p, path] = dut_.viterbi(categorical_log_emission(obs_, emission_));
  EXPECT_NEAR(std::exp(log_p), 0.01512, 1e-12);
  ASSERT_EQ(path.size(), 3);
  EXPECT_EQ(path[0], 0);
  EXPECT_EQ(path[1], 0);
  EXPECT_EQ(path[2], 1);
}

TEST_F(WikipediaHmmTest, ForwardValuesByHand) {
  // α_0 = (0.3, 0.04); α_1 = (0.0904, 0.0342); α_2 = (0.007696, 0.028584).
  const Eigen::MatrixXd log_b = categorical_log_emission(obs_, emission_);
  EXPECT_NEAR(std::exp(dut_.log_likelihood(log_b)), 0.03628, 1e-12);
  const Eigen::MatrixXd f = dut_.filter(log_b);
  EXPECT_NEAR(f(0, 0), 0.3 / 0.34, 1e-12);
  EXPECT_NEAR(f(1, 0), 0.0904 / 0.1246, 1e-12);
  EXPECT_NEAR(f(2, 1), 0.028584 / 0.03628, 1e-12);
  // Backward: β_1 = A·(b_2 ∘ 1) = (0.7·0.1 + 0.3·0.6, 0.4·0.1 + 0.6·0.6) = (0.25, 0.40).
  const Eigen::MatrixXd post = dut_.posteriors(log_b);
  EXPECT_NEAR(post(1, 0), 0.0904 * 0.25 / 0.03628, 1e-12);
  EXPECT_NEAR(post(1, 1), 0.0342 * 0.40 / 0.03628, 1e-12);
  EXPECT_NEAR(post(2, 0), 0.007696 / 0.03628, 1e-12);
}

TEST_F(WikipediaHmmTest, OnlineFilterMatchesBatch) {
  CategoricalHmmFilter dut(dut_, emission_);
  const Eigen::MatrixXd f = dut_.filter(categorical_log_emission(obs_, emission_));
  EXPECT_EQ(dut.count(), 0);
  EXPECT_NEAR(dut.predict()[0], 0.6, 1e-15);
  for (int t = 0; t < 3; ++t) {
    const Eigen::VectorXd& p = dut.update(obs_[t]);
    EXPECT_NEAR(p[0], f(t, 0), 1e-14);
    EXPECT_NEAR(p[1], f(t, 1), 1e-14);
  }
  EXPECT_EQ(dut.count(), 3);
  EXPECT_NEAR(std::exp(dut.log_likelihood()), 0.03628, 1e-14);
  const Eigen::VectorXd next = dut.predict();
  EXPECT_NEAR(next[0], f(2, 0) * 0.7 + f(2, 1) * 0.4, 1e-14);
  dut.reset();
  EXPECT_EQ(dut.count(), 0);
  EXPECT_EQ(dut.log_likelihood(), 0.0);
  EXPECT_THROW(dut.update(3), InputError);
  EXPECT_THROW(dut.update(-1), InputError);
}

TEST(HmmTest, RejectsInvalidParameters) {
  const Eigen::Matrix2d a = (Eigen::Matrix2d() << 0.9, 0.1, 0.2, 0.8).finished();
  EXPECT_THROW(Hmm(Eigen::Vector2d(0.5, 0.6), a), ModelError);
  EXPECT_THROW(Hmm(Eigen::Vector2d(1.5, -0.5), a), ModelError);
  EXPECT_THROW(Hmm(Eigen::Vector2d(std::nan(""), 1.0), a), ModelError);
  EXPECT_THROW(Hmm(Eigen::Vector3d(0.2, 0.3, 0.5), a), ModelError);
  EXPECT_THROW(Hmm(Eigen::VectorXd(0), Eigen::MatrixXd(0, 0)), ModelError);
  Eigen::Matrix2d bad = a;
  bad(1, 1) = 0.7;
  try {
    Hmm(Eigen::Vector2d(0.5, 0.5), bad);
    FAIL() << "row 1 sums to 0.9";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("transmat row 1"), std::string::npos) << e.what();
  }
  // Within the 1e-6 tolerance is accepted.
  EXPECT_NO_THROW(Hmm(Eigen::Vector2d(0.5, 0.5 + 5e-7), a));
}

TEST(HmmTest, RejectsInvalidLogLikelihoods) {
  const Hmm dut(Eigen::Vector2d(0.5, 0.5),
                (Eigen::Matrix2d() << 0.9, 0.1, 0.2, 0.8).finished());
  EXPECT_THROW(dut.log_likelihood(Eigen::MatrixXd::Zero(4, 3)), InputError);
  EXPECT_THROW(dut.viterbi(Eigen::MatrixXd::Zero(0, 2)), InputError);
  Eigen::MatrixXd log_b = Eigen::MatrixXd::Zero(4, 2);
  log_b(2, 1) = std::nan("");
  EXPECT_THROW(dut.posteriors(log_b), InputError);
  log_b(2, 1) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(dut.filter(log_b), InputError);
  // An observation impossible in every state.
  log_b(2, 0) = log_b(2, 1) = kNegInf;
  EXPECT_EQ(dut.log_likelihood(log_b), kNegInf);
  EXPECT_THROW(dut.posteriors(log_b), InputError);
  EXPECT_THROW(dut.filter(log_b), InputError);
  HmmFilter f(dut);
  f.update(log_b.row(0).transpose());
  EXPECT_THROW(f.update(log_b.row(2).transpose()), InputError);
  EXPECT_EQ(f.count(), 1);  // unchanged by the failed update
  EXPECT_THROW(f.update(Eigen::Vector3d::Zero()), InputError);
}

TEST(HmmTest, ZerosInParametersAreLogZero) {
  // A left-to-right model: state 0 -> 1 -> 2, never back; starts in state 0.
  const Eigen::Vector3d start(1.0, 0.0, 0.0);
  Eigen::Matrix3d a;
  a << 0.5, 0.5, 0.0, 0.0, 0.5, 0.5, 0.0, 0.0, 1.0;
  const Hmm dut(start, a);
  EXPECT_EQ(dut.log_startprob()[1], kNegInf);
  EXPECT_EQ(dut.log_transmat()(2, 0), kNegInf);
  const Eigen::MatrixXd log_b = Eigen::MatrixXd::Zero(4, 3);
  // Paths over 4 steps start at 0 and are non-decreasing: p(path) = 0.5^(#steps out of
  // states 0 and 1). Sum over all paths = P(any) = 1 since b = 1.
  EXPECT_NEAR(dut.log_likelihood(log_b), 0.0, 1e-15);
  const Eigen::MatrixXd post = dut.posteriors(log_b);
  EXPECT_DOUBLE_EQ(post(0, 0), 1.0);
  EXPECT_EQ(post(0, 1), 0.0);
  EXPECT_NEAR(post(1, 0), 0.5, 1e-15);
  EXPECT_NEAR(post(2, 2), 0.25, 1e-15);
  const auto [log_p, path] = dut.viterbi(log_b);
  // Best path: 0 -> 1 -> 2 -> 2 (0.5 · 0.5 · 1); staying in 0 has only 0.5³.
  EXPECT_NEAR(log_p, 2 * std::log(0.5), 1e-15);
  EXPECT_EQ(path, Eigen::Vector4i(0, 1, 2, 2));
  HmmFilter f(dut);
  for (int t = 0; t < 4; ++t) f.update(log_b.row(t).transpose());
  EXPECT_NEAR(f.state()[2], post(3, 2), 1e-15);
}

TEST(HmmTest, ViterbiBreaksTiesAsHmmlearn) {
  // Every path of a uniform model ties: the last state is the lowest index, each
  // backtracked predecessor the highest (hmmlearn's viterbi kernel).
  const Hmm dut(Eigen::Vector3d::Constant(1.0 / 3), Eigen::Matrix3d::Constant(1.0 / 3));
  const auto [log_p, path] = dut.viterbi(Eigen::MatrixXd::Zero(4, 3));
  EXPECT_NEAR(log_p, 4 * std::log(1.0 / 3), 1e-14);
  EXPECT_EQ(path, Eigen::Vector4i(2, 2, 2, 0));
}

TEST(HmmTest, FilterKeepsRelativePrecisionOnTinyEvidence) {
  // P(state 1) = 1e-300 a priori and state 0 explains the observation e^-720 times worse:
  // the scaled products are subnormal, so the filter must take the log-space step.
  const Hmm dut(Eigen::Vector2d(1.0, 1e-300),
                (Eigen::Matrix2d() << 0.5, 0.5, 0.5, 0.5).finished());
  Eigen::MatrixXd log_b(1, 2);
  log_b << -720.0, 0.0;
  HmmFilter f(dut);
  f.update(log_b.row(0).transpose());
  const Eigen::MatrixXd batch = dut.filter(log_b);
  const double expected0 = std::exp(-720.0 - std::log(1e-300));  // ≈ 2e-13, odds ratio
  EXPECT_NEAR(batch(0, 0) / expected0, 1.0, 1e-9);
  EXPECT_NEAR(f.state()[0] / batch(0, 0), 1.0, 1e-12);
  EXPECT_NEAR(f.log_likelihood() / dut.log_likelihood(log_b), 1.0, 1e-12);
}

TEST(HmmTest, UpdateDoesNotAllocate) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int n = 5;
  Eigen::MatrixXd a(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) a(i, j) = u(rng) + 0.01;
    a.row(i) /= a.row(i).sum();
  }
  HmmFilter dut(Hmm(Eigen::VectorXd::Constant(n, 1.0 / n), a));
  Eigen::VectorXd row(n);
  g_allocations = 0;
  g_count_allocations = true;
  for (int t = 0; t < 200; ++t) {
    for (int i = 0; i < n; ++i) row[i] = -10.0 * u(rng);
    dut.update(row);
  }
  g_count_allocations = false;
  EXPECT_EQ(g_allocations.load(), 0);
}

TEST(HmmTest, GaussianEmissionByHand) {
  Eigen::MatrixXd X(2, 2);
  X << 0.0, 1.0, 2.0, -1.0;
  Eigen::MatrixXd means(1, 2), vars(1, 2);
  means << 0.0, 0.0;
  vars << 1.0, 4.0;
  const Eigen::MatrixXd out = gaussian_log_emission(X, means, vars);
  const double c = -std::log(2.0 * M_PI) - 0.5 * std::log(4.0);
  EXPECT_NEAR(out(0, 0), c - 0.5 * (0.0 + 1.0 / 4.0), 1e-14);
  EXPECT_NEAR(out(1, 0), c - 0.5 * (4.0 + 1.0 / 4.0), 1e-14);
  X(1, 1) = std::nan("");
  EXPECT_THROW(gaussian_log_emission(X, means, vars), InputError);
  EXPECT_THROW(gaussian_log_emission(Eigen::MatrixXd::Zero(2, 3), means, vars), InputError);
  vars(0, 1) = 0.0;
  EXPECT_THROW(gaussian_log_emission(Eigen::MatrixXd::Zero(2, 2), means, vars), ModelError);
}

TEST(HmmTest, CategoricalEmissionRejectsBadSymbolsAndRows) {
  Eigen::MatrixXd e(2, 2);
  e << 0.5, 0.5, 1.0, 0.0;
  const Eigen::MatrixXd out = categorical_log_emission(Eigen::Vector2i(0, 1), e);
  EXPECT_EQ(out(1, 1), kNegInf);
  EXPECT_THROW(categorical_log_emission(Eigen::Vector2i(0, 2), e), InputError);
  e(1, 1) = 0.1;
  EXPECT_THROW(categorical_log_emission(Eigen::Vector2i(0, 1), e), ModelError);
}

// Brute force over every state path of a small random model: the likelihood is the sum,
// the Viterbi score the maximum, the posteriors the marginals.
TEST(HmmTest, RandomModelsMatchPathEnumeration) {
  std::mt19937_64 rng(20240611);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    const int n = 2 + trial % 3;
    const int T = 1 + trial % 6;
    Eigen::VectorXd start(n);
    Eigen::MatrixXd a(n, n), log_b(T, n);
    for (int i = 0; i < n; ++i) {
      start[i] = (trial % 4 == 0 && i == 1) ? 0.0 : u(rng);
      for (int j = 0; j < n; ++j) a(i, j) = (trial % 5 == 0 && i == j) ? 0.0 : u(rng);
      a.row(i) /= a.row(i).sum();
    }
    start /= start.sum();
    for (int t = 0; t < T; ++t) {
      for (int i = 0; i < n; ++i) log_b(t, i) = -5.0 * u(rng);
    }
    const Hmm dut(start, a);
    long paths = 1;
    for (int t = 0; t < T; ++t) paths *= n;
    double total = 0.0, best = -1.0;
    Eigen::MatrixXd marg = Eigen::MatrixXd::Zero(T, n);
    for (long code = 0; code < paths; ++code) {
      std::vector<int> s(T);
      long c = code;
      for (int t = T - 1; t >= 0; --t) {
        s[t] = static_cast<int>(c % n);
        c /= n;
      }
      double p = start[s[0]] * std::exp(log_b(0, s[0]));
      for (int t = 1; t < T; ++t) p *= a(s[t - 1], s[t]) * std::exp(log_b(t, s[t]));
      total += p;
      best = std::max(best, p);
      for (int t = 0; t < T; ++t) marg(t, s[t]) += p;
    }
    EXPECT_NEAR(dut.log_likelihood(log_b), std::log(total), 1e-12) << "trial " << trial;
    const auto [log_p, path] = dut.viterbi(log_b);
    EXPECT_NEAR(log_p, std::log(best), 1e-12) << "trial " << trial;
    double p_path = start[path[0]] * std::exp(log_b(0, path[0]));
    for (int t = 1; t < T; ++t) p_path *= a(path[t - 1], path[t]) * std::exp(log_b(t, path[t]));
    EXPECT_NEAR(std::log(p_path), log_p, 1e-12) << "trial " << trial;
    const Eigen::MatrixXd post = dut.posteriors(log_b);
    EXPECT_LT((post - marg / total).cwiseAbs().maxCoeff(), 1e-12) << "trial " << trial;
    HmmFilter f(dut);
    for (int t = 0; t < T; ++t) f.update(log_b.row(t).transpose());
    EXPECT_LT((f.state().transpose() - post.row(T - 1)).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_NEAR(f.log_likelihood(), std::log(total), 1e-12);
  }
}

}  // namespace
}  // namespace hrc::estimation
