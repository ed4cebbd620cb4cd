#include "estimation/task_process.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/error.h"

namespace hrc::estimation {
namespace {

TEST(WorkTimeClassesTest, ClassifyCountsEdgesAtOrBelow) {
  const WorkTimeClasses dut({{0.8, 6.0}, {1.0}});
  EXPECT_EQ(dut.num_skts(), 2);
  EXPECT_EQ(dut.num_classes(), 3);
  EXPECT_EQ(dut.threshold(0), 0.8);
  EXPECT_EQ(dut.classify(0, 0.0), 0);
  EXPECT_EQ(dut.classify(0, 0.79), 0);
  EXPECT_EQ(dut.classify(0, 0.8), 1);
  EXPECT_EQ(dut.classify(0, 5.99), 1);
  EXPECT_EQ(dut.classify(0, 6.0), 2);
  EXPECT_EQ(dut.classify(1, 100.0), 1);
  EXPECT_THROW(dut.classify(2, 1.0), InputError);
  EXPECT_THROW(dut.classify(0, std::nan("")), InputError);
  EXPECT_THROW(dut.classify(0, -1.0), InputError);
  EXPECT_THROW(dut.threshold(-1), InputError);
}

TEST(WorkTimeClassesTest, RejectsBadEdges) {
  EXPECT_THROW(WorkTimeClasses({}), ModelError);
  EXPECT_THROW(WorkTimeClasses({{1.0}, {}}), ModelError);
  EXPECT_THROW(WorkTimeClasses({{2.0, 1.0}}), ModelError);
  EXPECT_THROW(WorkTimeClasses({{1.0, 1.0}}), ModelError);
  EXPECT_THROW(WorkTimeClasses({{0.0, 1.0}}), ModelError);
  EXPECT_THROW(WorkTimeClasses({{1.0, INFINITY}}), ModelError);
}

TEST(WorkTimeHmmTest, ExpectedWorkTimeIsLogNormalMean) {
  const WorkTimeHmm dut{Hmm(Eigen::Vector2d(0.5, 0.5), Eigen::Matrix2d::Identity()),
                        Eigen::Vector2d(std::log(2.0), std::log(10.0)),
                        Eigen::Vector2d(0.1, 0.2)};
  EXPECT_NO_THROW(dut.validate());
  EXPECT_NEAR(dut.expected_work_time(Eigen::Vector2d(0.25, 0.75)),
              0.25 * 2.0 * std::exp(0.05) + 0.75 * 10.0 * std::exp(0.1), 1e-13);
  EXPECT_THROW(dut.expected_work_time(Eigen::Vector3d(0.2, 0.3, 0.5)), InputError);
  EXPECT_THROW(dut.expected_work_time(Eigen::Vector2d(0.5, 0.6)), InputError);
  WorkTimeHmm bad = dut;
  bad.vars[1] = 0.0;
  EXPECT_THROW(bad.validate(), ModelError);
}

// Three SKTs, classes [1 s, 5 s) and [5 s, ∞), a two-regime HMM at SKT 0 only.
class TaskProcessTest : public ::testing::Test {
 protected:
  static ConditionalMarkov make_markov() {
    ConditionalMarkov m(3, 3, 1.0);
    // (-,0,2)->2, (0,2,1)->0, (2,0,1)->1, (0,1,1)->0, (1,0,2)->2
    m.fit({{{0, 2}, {2, 1}, {0, 1}, {1, 1}, {0, 2}, {2, 1}}});
    return m;
  }
  static WorkTimeHmm make_hmm() {
    return {Hmm(Eigen::Vector2d(0.5, 0.5),
                (Eigen::Matrix2d() << 0.9, 0.1, 0.1, 0.9).finished()),
            Eigen::Vector2d(std::log(2.0), std::log(8.0)), Eigen::Vector2d(0.05, 0.05)};
  }
  TaskProcessTest()
      : markov_(make_markov()),
        dut_(markov_, WorkTimeClasses({{1.0, 5.0}, {1.0, 5.0}, {1.0, 5.0}}),
             {make_hmm(), std::nullopt, std::nullopt}) {}
  ConditionalMarkov markov_;
  TaskProcessEstimator dut_;
};

TEST_F(TaskProcessTest, ScriptedWorkLog) {
  TaskEstimate e = dut_.estimate(0);
  EXPECT_EQ(e.current_skt, -1);
  EXPECT_EQ(e.estimated_next_skt, -1);
  EXPECT_NEAR(e.next_skt_prob.sum(), 1.0, 1e-15);

  // In SKT 0: the HMM expects 0.5·2·e^0.025 + 0.5·8·e^0.025 = 5.13 s -> class 2.
  e = dut_.on_enter(0, 0);
  EXPECT_EQ(e.current_skt, 0);
  EXPECT_EQ(e.previous_skt, -1);
  EXPECT_NEAR(e.expected_work_time_s, 5.0 * std::exp(0.025), 1e-12);
  EXPECT_EQ(e.work_time_class, 2);
  EXPECT_EQ(e.next_skt_prob, markov_.next_distribution(0, -1, 2));
  EXPECT_EQ(e.estimated_next_skt, 2);  // (-,0,2): n = (0, 0, 1) -> (0, 1/3, 2/3)
  EXPECT_FALSE(e.human_error);
  e = dut_.estimate(2'000'000);
  EXPECT_NEAR(e.elapsed_s, 2.0, 1e-12);

  // Leaves after 3 s: class 1, the process moves on and the HMM sees log 3.
  e = dut_.on_exit(3'000'000, 0, 3.0);
  EXPECT_EQ(e.current_skt, -1);
  EXPECT_EQ(e.previous_skt, 0);
  EXPECT_EQ(e.work_time_class, 1);
  EXPECT_FALSE(e.human_error);
  EXPECT_EQ(e.next_skt_prob, markov_.next_distribution(0, -1, 1));
  {
    const double x = std::log(3.0);
    const double b0 = std::exp(-std::pow(x - std::log(2.0), 2) / 0.1);
    const double b1 = std::exp(-std::pow(x - std::log(8.0), 2) / 0.1);
    const double f0 = b0 / (b0 + b1), f1 = b1 / (b0 + b1);
    const double p0 = 0.9 * f0 + 0.1 * f1, p1 = 0.1 * f0 + 0.9 * f1;
    EXPECT_NEAR(dut_.expected_work_time(0),
                (p0 * 2.0 + p1 * 8.0) * std::exp(0.025), 1e-12);
  }
  EXPECT_TRUE(std::isnan(dut_.expected_work_time(1)));

  // SKT 1 has no HMM: class at least 1, then from the elapsed time.
  e = dut_.on_enter(4'000'000, 1);
  EXPECT_EQ(e.previous_skt, 0);
  EXPECT_EQ(e.work_time_class, 1);
  EXPECT_EQ(e.next_skt_prob, markov_.next_distribution(1, 0, 1));
  EXPECT_EQ(e.estimated_next_skt, 0);
  e = dut_.estimate(10'000'000);
  EXPECT_EQ(e.work_time_class, 2);
  EXPECT_EQ(e.next_skt_prob, markov_.next_distribution(1, 0, 2));

  // Leaves after 0.5 s < threshold: human error, no transition, redo SKT 1 expected.
  e = dut_.on_exit(10'500'000, 1, 0.5);
  EXPECT_TRUE(e.human_error);
  EXPECT_EQ(e.work_time_class, 0);
  EXPECT_EQ(e.previous_skt, 0);
  EXPECT_EQ(e.estimated_next_skt, 1);
  EXPECT_EQ(e.next_skt_prob, Eigen::Vector3d(0, 1, 0));
  EXPECT_TRUE(dut_.estimate(10'600'000).human_error);

  EXPECT_EQ(e.completed_accesses, (std::vector<int64_t>{1, 0, 0}));  // the error does not count

  // The redo, still after SKT 0: the worker is where the estimate said they would work
  // next (§IV: current = estimated next, the robot waits as a human error) until the
  // redo passes SKT 1's 1 s threshold.
  e = dut_.on_enter(11'000'000, 1);
  EXPECT_TRUE(e.human_error);
  EXPECT_EQ(e.current_skt, 1);
  EXPECT_EQ(e.estimated_next_skt, 1);
  EXPECT_EQ(e.work_time_class, 0);
  EXPECT_EQ(e.previous_skt, 0);
  e = dut_.estimate(11'900'000);
  EXPECT_TRUE(e.human_error);
  EXPECT_EQ(e.estimated_next_skt, 1);
  e = dut_.estimate(12'000'000);  // 1 s in: real work now
  EXPECT_FALSE(e.human_error);
  EXPECT_EQ(e.work_time_class, 1);
  EXPECT_EQ(e.next_skt_prob, markov_.next_distribution(1, 0, 1));
  e = dut_.on_exit(14'000'000, 1, 3.0);
  EXPECT_FALSE(e.human_error);
  EXPECT_EQ(e.previous_skt, 1);
  EXPECT_EQ(e.next_skt_prob, markov_.next_distribution(1, 0, 1));
  EXPECT_EQ(e.completed_accesses, (std::vector<int64_t>{1, 1, 0}));

  // Re-entering the SKT just completed continues that access.
  e = dut_.on_enter(15'000'000, 1);
  EXPECT_EQ(e.previous_skt, 0);
  e = dut_.on_exit(16'000'000, 1, 6.0);
  EXPECT_EQ(e.previous_skt, 1);
  EXPECT_EQ(e.work_time_class, 2);
  EXPECT_EQ(e.next_skt_prob, markov_.next_distribution(1, 0, 2));
  EXPECT_EQ(e.completed_accesses, (std::vector<int64_t>{1, 1, 0}));  // one access, not two

  dut_.reset();
  EXPECT_EQ(dut_.estimate(0).completed_accesses, (std::vector<int64_t>{0, 0, 0}));
  EXPECT_EQ(dut_.estimate(0).estimated_next_skt, -1);
  EXPECT_NEAR(dut_.expected_work_time(0), 5.0 * std::exp(0.025), 1e-12);
}

TEST_F(TaskProcessTest, InvalidEvents) {
  EXPECT_THROW(dut_.on_enter(0, 3), InputError);
  EXPECT_THROW(dut_.on_exit(0, 0, 1.0), InputError);  // never entered
  dut_.on_enter(1'000'000, 0);
  EXPECT_THROW(dut_.on_enter(2'000'000, 1), InputError);  // still in 0
  EXPECT_THROW(dut_.on_exit(500'000, 0, 1.0), InputError);  // time goes back
  EXPECT_THROW(dut_.estimate(500'000), InputError);
  EXPECT_THROW(dut_.on_exit(2'000'000, 1, 1.0), InputError);  // wrong SKT
  EXPECT_THROW(dut_.on_exit(2'000'000, 0, std::nan("")), InputError);
  EXPECT_THROW(dut_.on_exit(2'000'000, 0, -1.0), InputError);
  EXPECT_NO_THROW(dut_.on_exit(2'000'000, 0, 1.0));
}

TEST_F(TaskProcessTest, InconsistentModels) {
  EXPECT_THROW(TaskProcessEstimator(markov_, WorkTimeClasses({{1.0, 5.0}, {1.0, 5.0}}),
                                    {std::nullopt, std::nullopt, std::nullopt}),
               ModelError);
  EXPECT_THROW(TaskProcessEstimator(markov_, WorkTimeClasses({{1.0}, {1.0}, {1.0}}),
                                    {std::nullopt, std::nullopt, std::nullopt}),
               ModelError);
  EXPECT_THROW(TaskProcessEstimator(markov_,
                                    WorkTimeClasses({{1.0, 5.0}, {1.0, 5.0}, {1.0, 5.0}}),
                                    {std::nullopt, std::nullopt}),
               ModelError);
  WorkTimeHmm bad = make_hmm();
  bad.means.resize(3);
  EXPECT_THROW(TaskProcessEstimator(markov_,
                                    WorkTimeClasses({{1.0, 5.0}, {1.0, 5.0}, {1.0, 5.0}}),
                                    {bad, std::nullopt, std::nullopt}),
               ModelError);
}

// Seeded random event streams: estimates are always distributions over the SKTs, the
// estimated next SKT is never the current one unless a human error was just seen, and a
// human error always points back at the SKT it happened in.
TEST_F(TaskProcessTest, RandomEventStreams) {
  std::mt19937_64 rng(99);
  std::uniform_int_distribution<int> skt(0, 2);
  std::exponential_distribution<double> dwell(1.0 / 3.0);
  int64_t t = 0;
  int error_at = -1;  // SKT of the human error just seen
  int last_done = -1;
  std::vector<int64_t> completed(3, 0);
  for (int i = 0; i < 500; ++i) {
    const int k = skt(rng);
    TaskEstimate e = dut_.on_enter(t, k);
    if (k == error_at) {  // the redo of §IV: current = estimated next, a human-error wait
      EXPECT_EQ(e.estimated_next_skt, k);
      EXPECT_TRUE(e.human_error);
    } else {
      EXPECT_NE(e.estimated_next_skt, k);
      EXPECT_FALSE(e.human_error);
    }
    const double d = dwell(rng);
    t += static_cast<int64_t>(d * 1e6);
    e = dut_.estimate(t);
    EXPECT_NEAR(e.next_skt_prob.sum(), 1.0, 1e-12);
    e = dut_.on_exit(t, k, d);
    EXPECT_EQ(e.human_error, d < 1.0);
    if (e.human_error) {
      EXPECT_EQ(e.estimated_next_skt, k);
    } else {
      EXPECT_EQ(e.previous_skt, k);
    }
    EXPECT_NEAR(e.next_skt_prob.sum(), 1.0, 1e-12);
    // Completed accesses: exits at or over the threshold, a repeat of one SKT once.
    error_at = e.human_error ? k : -1;
    if (!e.human_error && k != last_done) {
      ++completed[static_cast<size_t>(k)];
      last_done = k;
    }
    EXPECT_EQ(e.completed_accesses, completed);
    t += 100'000;
  }
}

}  // namespace
}  // namespace hrc::estimation
