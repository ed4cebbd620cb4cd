#include "estimation/markov.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/error.h"

namespace hrc::estimation {
namespace {

using Log = std::vector<std::vector<std::pair<int, int>>>;

void expect_distribution(const Eigen::VectorXd& p, std::initializer_list<double> expected) {
  ASSERT_EQ(p.size(), static_cast<Eigen::Index>(expected.size()));
  int j = 0;
  for (double e : expected) {
    EXPECT_NEAR(p[j], e, 1e-15) << "next SKT " << j;
    ++j;
  }
}

// Four SKTs, three classes; SKT 3 never visited. Hand-derived chains:
//   S1 0c1 1c2 2c0 1c1 2c1 0c1 1c1 -> error at 2 removed, 1c2 1c1 merge into 1c2:
//      0c1 -> 1c2 -> 2c1 -> 0c1 -> 1c1: (-,0,1)->1, (0,1,2)->2, (1,2,1)->0, (2,0,1)->1
//   S2 0c2 2c1: (-,0,2)->2      S3 0c1 2c1: (-,0,1)->2      S4 0c1 1c1: (-,0,1)->1
class MarkovTest : public ::testing::Test {
 protected:
  MarkovTest() : dut_(4, 3, 1.0) {
    dut_.fit({{{0, 1}, {1, 2}, {2, 0}, {1, 1}, {2, 1}, {0, 1}, {1, 1}},
              {{0, 2}, {2, 1}},
              {{0, 1}, {2, 1}},
              {{0, 1}, {1, 1}}});
  }
  ConditionalMarkov dut_;
};

TEST_F(MarkovTest, CountsByHand) {
  EXPECT_EQ(dut_.count(-1, 0, 1, 1), 2.0);
  EXPECT_EQ(dut_.count(-1, 0, 1, 2), 1.0);
  EXPECT_EQ(dut_.count(0, 1, 2, 2), 1.0);  // merged access keeps the larger class
  EXPECT_EQ(dut_.count(0, 1, 1, 2), 0.0);
  EXPECT_EQ(dut_.count(1, 2, 1, 0), 1.0);
  EXPECT_EQ(dut_.count(2, 0, 1, 1), 1.0);
  EXPECT_EQ(dut_.count(4, 0, 2, 2), 1.0);  // K is also "none"
  double total = 0.0;
  for (double c : dut_.counts()) total += c;
  EXPECT_EQ(total, 7.0);
  EXPECT_EQ(dut_.counts().size(), 5u * 4u * 3u * 4u);
}

TEST_F(MarkovTest, NextDistributionAndBackOff) {
  // (prev none, cur 0, class 1) seen: n = (0, 2, 1, 0), (n + 1) / (3 + 3).
  expect_distribution(dut_.next_distribution(0, -1, 1), {0, 3. / 6, 2. / 6, 1. / 6});
  // (prev 2, cur 0, class 1) seen: n = (0, 1, 0, 0).
  expect_distribution(dut_.next_distribution(0, 2, 1), {0, 2. / 4, 1. / 4, 1. / 4});
  // prev 1 unseen at (0, class 1): back off to (cur 0, class 1): n = (0, 3, 1, 0).
  expect_distribution(dut_.next_distribution(0, 1, 1), {0, 4. / 7, 2. / 7, 1. / 7});
  // class 0 never counted: back off to (cur 0): n = (0, 3, 2, 0).
  expect_distribution(dut_.next_distribution(0, -1, 0), {0, 4. / 8, 3. / 8, 1. / 8});
  // SKT 3 never visited: uniform over the others.
  expect_distribution(dut_.next_distribution(3, 0, 1), {1. / 3, 1. / 3, 1. / 3, 0});
}

TEST_F(MarkovTest, HumanErrorAtTheStartIsRemoved) {
  dut_.fit({{{3, 0}, {0, 1}, {1, 1}}});
  EXPECT_EQ(dut_.count(-1, 0, 1, 1), 1.0);
  double total = 0.0;
  for (double c : dut_.counts()) total += c;
  EXPECT_EQ(total, 1.0);  // fit replaces the counts
}

TEST_F(MarkovTest, ZeroSmoothingIsMaximumLikelihood) {
  const ConditionalMarkov dut(4, 3, dut_.counts(), 0.0);
  expect_distribution(dut.next_distribution(0, -1, 1), {0, 2. / 3, 1. / 3, 0});
}

TEST_F(MarkovTest, CountsRoundTrip) {
  const ConditionalMarkov dut(4, 3, dut_.counts(), 1.0);
  for (int cur = 0; cur < 4; ++cur) {
    for (int prev = -1; prev < 4; ++prev) {
      for (int cls = 0; cls < 3; ++cls) {
        EXPECT_EQ(dut.next_distribution(cur, prev, cls),
                  dut_.next_distribution(cur, prev, cls));
      }
    }
  }
}

TEST_F(MarkovTest, InvalidInput) {
  EXPECT_THROW(dut_.add(-1, 4, 1, 0), InputError);
  EXPECT_THROW(dut_.add(-2, 0, 1, 1), InputError);
  EXPECT_THROW(dut_.add(-1, 0, 3, 1), InputError);
  EXPECT_THROW(dut_.add(-1, 0, 1, 0), InputError);  // self-transition
  EXPECT_THROW(dut_.add(0, 0, 1, 1), InputError);   // prev == cur
  EXPECT_THROW(dut_.next_distribution(0, 5, 1), InputError);
  EXPECT_THROW(dut_.next_distribution(-1, 0, 1), InputError);
  const std::vector<double> before = dut_.counts();
  EXPECT_THROW(dut_.fit({{{0, 1}, {1, 1}}, {{0, 1}, {7, 1}}}), InputError);
  EXPECT_EQ(dut_.counts(), before);  // unchanged by the failed fit
  EXPECT_THROW(ConditionalMarkov(1, 3), ModelError);
  EXPECT_THROW(ConditionalMarkov(3, 0), ModelError);
  EXPECT_THROW(ConditionalMarkov(3, 2, -1.0), ModelError);
  EXPECT_THROW(ConditionalMarkov(3, 2, std::vector<double>(10, 0.0)), ModelError);
  std::vector<double> counts(4 * 3 * 2 * 3, 0.0);
  counts[1] = -1.0;
  EXPECT_THROW(ConditionalMarkov(3, 2, counts), ModelError);
  counts[1] = 0.0;
  counts[0] = 1.0;  // [prev 0, cur 0, class 0, next 0]: a self-transition
  EXPECT_THROW(ConditionalMarkov(3, 2, counts), ModelError);
}

// Seeded random work logs: every distribution is normalised and zero at cur, and the
// total count is the number of transitions of the cleaned chains.
TEST(MarkovSweepTest, RandomLogs) {
  std::mt19937_64 rng(42);
  for (int trial = 0; trial < 30; ++trial) {
    const int k = 2 + trial % 5;
    const int c = 2 + trial % 3;
    std::uniform_int_distribution<int> skt(0, k - 1), cls(0, c - 1), len(0, 40);
    Log log(3);
    long transitions = 0;
    for (auto& seq : log) {
      const int n = len(rng);
      int last = -1, chain = 0;
      for (int a = 0; a < n; ++a) {
        seq.emplace_back(skt(rng), cls(rng));
        if (seq.back().second == 0 || seq.back().first == last) continue;
        last = seq.back().first;
        ++chain;
      }
      transitions += std::max(0, chain - 1);
    }
    ConditionalMarkov dut(k, c, 0.5);
    dut.fit(log);
    double total = 0.0;
    for (double x : dut.counts()) total += x;
    EXPECT_EQ(total, static_cast<double>(transitions)) << "trial " << trial;
    for (int cur = 0; cur < k; ++cur) {
      for (int prev = -1; prev < k; ++prev) {
        for (int cl = 0; cl < c; ++cl) {
          const Eigen::VectorXd p = dut.next_distribution(cur, prev, cl);
          EXPECT_NEAR(p.sum(), 1.0, 1e-12);
          EXPECT_EQ(p[cur], 0.0);
          EXPECT_GE(p.minCoeff(), 0.0);
        }
      }
    }
  }
}

}  // namespace
}  // namespace hrc::estimation
