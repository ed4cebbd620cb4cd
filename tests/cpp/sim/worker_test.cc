#include "sim/worker.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include "common/error.h"
#include "harness.h"
#include "sim/oracle.h"

namespace hrc::sim {
namespace {

using testing::run_with_perfect_robot;

/// Size of the seeded sweeps; HRC_SIM_SWEEP overrides it.
int sweep_size(int fallback) {
  const char* env = std::getenv("HRC_SIM_SWEEP");
  return env ? std::max(1, std::atoi(env)) : fallback;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

TEST(SimulatedWorker, FinishesWithAPerfectRobotForEveryProfile) {
  const int seeds = sweep_size(6);
  for (const auto& [name, profile] : profiles()) {
    for (int seed = 0; seed < seeds; ++seed) {
      // Demonstration task and a task after the demonstrations (drift applies then).
      for (int task : {0, 12}) {
        SimulatedWorker dut(profile, 1000 + seed);
        const auto r = run_with_perfect_robot(dut, task);
        SCOPED_TRACE(name + " seed " + std::to_string(seed) + " task " + std::to_string(task));
        EXPECT_TRUE(dut.done());
        EXPECT_EQ(r.final_state.assemblies_made, 4);
        EXPECT_EQ(r.final_state.stored, 4);
        EXPECT_DOUBLE_EQ(r.final_state.achievement_rate, 1.0);
        EXPECT_LT(r.seconds, InventoryParams().time_limit);
        for (int n = 1; n <= kNumTasks; ++n) EXPECT_EQ(r.done[n], 2) << "robot task " << n;
      }
    }
  }
}

TEST(SimulatedWorker, FasterProfilesFinishSooner) {
  double total[3] = {0, 0, 0};
  const char* names[3] = {"skilled", "average", "slow"};
  for (int seed = 0; seed < 8; ++seed) {
    for (int i = 0; i < 3; ++i) {
      SimulatedWorker dut(profile(names[i]), seed);
      total[i] += run_with_perfect_robot(dut, 0).seconds;
    }
  }
  EXPECT_LT(total[0], total[1]);
  EXPECT_LT(total[1], total[2]);
}

std::vector<SkeletonFrame> stream(uint64_t seed, int frames) {
  SimulatedWorker dut(profile("average"), seed);
  Inventory inventory;
  dut.begin_task(0, inventory, 0);
  std::vector<SkeletonFrame> out;
  for (int i = 0; i < frames; ++i) {
    dut.step(1.0 / 30.0, inventory);
    out.push_back(dut.skeleton(dut.utime()));
  }
  return out;
}

TEST(SimulatedWorker, SameSeedSameSkeletonStreamDifferentSeedDiffers) {
  const auto a = stream(7, 3000);
  const auto b = stream(7, 3000);
  const auto c = stream(8, 3000);
  ASSERT_EQ(a.size(), b.size());
  double diff_c = 0.0;
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].utime, b[i].utime);
    ASSERT_TRUE(a[i].position == b[i].position) << "frame " << i;
    ASSERT_TRUE(a[i].confidence == b[i].confidence) << "frame " << i;
    diff_c = std::max(diff_c, (a[i].position - c[i].position).cwiseAbs().maxCoeff());
  }
  EXPECT_GT(diff_c, 0.05);
  // Frames are ~30 Hz.
  EXPECT_NEAR(static_cast<double>(a[1].utime - a[0].utime), 1e6 / 30.0, 1.0);
}

TEST(SimulatedWorker, SkeletonCallIsRepeatable) {
  SimulatedWorker dut(profile("average"), 3);
  Inventory inventory;
  dut.begin_task(0, inventory, 0);
  dut.step(2.0, inventory);
  const SkeletonFrame f1 = dut.skeleton(dut.utime());
  const SkeletonFrame f2 = dut.skeleton(dut.utime());
  EXPECT_TRUE(f1.position == f2.position);
}

TEST(SimulatedWorker, DwellTimesFollowTheProfile) {
  WorkerProfile p = profile("average");
  p.error_rate = 0.0;
  SimulatedWorker dut(p, 11);
  std::vector<double> ws1, small, large, place;
  for (int task = 0; task < 100; ++task) {
    run_with_perfect_robot(dut, task, InventoryParams(), 10.0, 0.1);
  }
  for (const WorkInterval& w : dut.work_log()) {
    ASSERT_FALSE(w.was_error);
    const double s = static_cast<double>(w.end_utime - w.start_utime) * 1e-6;
    if (w.station == Station::kWs1) ws1.push_back(s);
    if (w.station == Station::kWs2) (w.assembly_size == 7 ? small : large).push_back(s);
    if (w.station == Station::kWs3) {
      EXPECT_EQ(w.assembly_size, 7);
      place.push_back(s);
    }
    if (w.station == Station::kWs4) {
      EXPECT_EQ(w.assembly_size, 13);
      place.push_back(s);
    }
  }
  ASSERT_EQ(small.size(), 200u);
  ASSERT_EQ(large.size(), 200u);
  ASSERT_EQ(ws1.size(), 400u);
  ASSERT_EQ(place.size(), 400u);
  // The sample median of 200 lognormal draws with spread 0.2 has a relative sd ~1.8 %.
  EXPECT_NEAR(median(small) / p.dwell_ws2_small.median, 1.0, 0.07);
  EXPECT_NEAR(median(large) / p.dwell_ws2_large.median, 1.0, 0.07);
  EXPECT_NEAR(median(ws1) / p.dwell_ws1.median, 1.0, 0.07);
  EXPECT_NEAR(median(place) / p.dwell_place.median, 1.0, 0.07);
  EXPECT_GT(median(large), median(small) * 1.3);  // 13 blocks take longer than 7
  // The spread of ln(dwell) is the profile's.
  double m = 0, m2 = 0;
  for (double s : large) {
    m += std::log(s);
    m2 += std::log(s) * std::log(s);
  }
  m /= large.size();
  EXPECT_NEAR(std::sqrt(m2 / large.size() - m * m), p.dwell_ws2_large.spread, 0.04);
}

TEST(SimulatedWorker, WaitsAwayFromWs1WhenItIsEmpty) {
  InventoryParams params;
  params.initial_blocks = 0;
  Inventory inventory(params, 0);
  SimulatedWorker dut(profile("average"), 5);
  dut.begin_task(0, inventory, 0);
  const Eigen::Vector3d ws1 = CellLayout().position(Station::kWs1);
  for (int i = 0; i < 30 * 30; ++i) {
    dut.step(1.0 / 30.0, inventory);
    ASSERT_GT((dut.wrist() - ws1).head<2>().norm(), 0.2) << "went to an empty WS1";
  }
  WorkerTruth t = dut.truth();
  EXPECT_EQ(t.phase, Phase::kWaiting);
  EXPECT_EQ(t.waiting_for, Task::kRefillBlocks);
  EXPECT_EQ(t.next_station, Station::kWs1);
  EXPECT_FALSE(t.current_station.has_value());
  EXPECT_TRUE(dut.work_log().empty());
  EXPECT_EQ(inventory.blocks_ws1(), 0);
  // The robot refills; after enough blocks for the first assembly the worker collects.
  ASSERT_TRUE(inventory.apply(Task::kRefillBlocks));
  if (dut.assembly_order()[0] == 13) {
    for (int i = 0; i < 60; ++i) dut.step(1.0 / 30.0, inventory);
    EXPECT_EQ(dut.truth().phase, Phase::kWaiting);
    ASSERT_TRUE(inventory.apply(Task::kRefillBlocks));
  }
  for (int i = 0; i < 30 * 30 && dut.work_log().empty(); ++i) dut.step(1.0 / 30.0, inventory);
  ASSERT_FALSE(dut.work_log().empty());
  EXPECT_EQ(dut.work_log().front().station, Station::kWs1);
}

TEST(SimulatedWorker, WaitsForAFullWs3AndResumesAfterRetrieval) {
  Inventory inventory;
  SimulatedWorker dut(profile("skilled"), 21);
  dut.begin_task(0, inventory, 0);
  // No robot at all except the supplies: the second product of a size has to wait.
  bool waited = false;
  for (int i = 0; i < 30 * 400 && !dut.done(); ++i) {
    for (Task t : {Task::kRefillBlocks, Task::kSupplyContainer}) {
      if (inventory.useful(t) && dut.truth().current_station != Station::kWs1) inventory.apply(t);
    }
    dut.step(1.0 / 30.0, inventory);
    const WorkerTruth w = dut.truth();
    if (w.phase == Phase::kWaiting &&
        (w.waiting_for == Task::kRetrieveWs3 || w.waiting_for == Task::kRetrieveWs4)) {
      waited = true;
      inventory.apply(w.waiting_for);
    }
  }
  EXPECT_TRUE(waited);
  EXPECT_TRUE(dut.done());
}

TEST(SimulatedWorker, HumanErrorRateMatchesTheProfile) {
  for (double rate : {0.1, 0.3}) {
    WorkerProfile p = profile("average");
    p.error_rate = rate;
    SimulatedWorker dut(p, 99);
    for (int task = 0; task < 40; ++task) {
      run_with_perfect_robot(dut, task, InventoryParams(), 10.0, 0.1);
    }
    int errors = 0, visits = 0;
    for (const WorkInterval& w : dut.work_log()) (w.was_error ? errors : visits) += 1;
    ASSERT_EQ(visits, 40 * 12);
    // 480 visits: the binomial sd of the rate is <= 0.021.
    EXPECT_NEAR(static_cast<double>(errors) / visits, rate, 0.065) << "rate " << rate;
  }
}

TEST(SimulatedWorker, ErrorVisitsAreShortUnlessTheyAreLateErrors) {
  // Cause 3 (paper 000 §VI.B): late errors last about as long as real work.
  std::vector<double> medians;
  for (const char* name : {"average", "late_error"}) {
    WorkerProfile p = profile(name);
    p.error_rate = 0.5;
    SimulatedWorker dut(p, 4);
    for (int task = 0; task < 20; ++task)
      run_with_perfect_robot(dut, task, InventoryParams(), 10, 0.1);
    std::vector<double> ratio;
    const auto& log = dut.work_log();
    for (size_t i = 0; i + 1 < log.size(); ++i) {
      if (!log[i].was_error) continue;
      // The redone visit follows the aborted one at the same station.
      ASSERT_EQ(log[i + 1].station, log[i].station);
      ASSERT_FALSE(log[i + 1].was_error);
      ASSERT_GE(log[i + 1].start_utime, log[i].end_utime);
      ratio.push_back(static_cast<double>(log[i].end_utime - log[i].start_utime) /
                      static_cast<double>(log[i + 1].end_utime - log[i + 1].start_utime));
    }
    ASSERT_GT(ratio.size(), 50u);
    EXPECT_NEAR(median(ratio), p.error_dwell_fraction.median, 0.12) << name;
    medians.push_back(median(ratio));
  }
  // A late error's aborted visit lasts over half the redone one; an average worker's, a
  // fraction of it: the cause shows in the visits, not only in the profile's numbers.
  EXPECT_LT(medians[0], 0.3);
  EXPECT_GT(medians[1], 0.5);
}

TEST(SimulatedWorker, WorkLogIsOrderedAndMatchesTheWrist) {
  WorkerProfile p = profile("average");
  p.tremor = 0.0;
  SimulatedWorker dut(p, 17);
  int checked = 0;
  run_with_perfect_robot(dut, 0, InventoryParams(), 10.0, 1.0 / 30.0,
                         [&](const SimulatedWorker& w, const Inventory&) {
                           const WorkerTruth t = w.truth();
                           if (!t.current_station) return;
                           const double d =
                               (t.wrist - w.work_position(*t.current_station)).norm();
                           EXPECT_LT(d, 5 * p.visit_scatter + 1e-9);
                           EXPECT_NE(t.next_station, t.current_station);
                           ++checked;
                         });
  EXPECT_GT(checked, 1000);
  const auto& log = dut.work_log();
  for (size_t i = 0; i < log.size(); ++i) {
    EXPECT_LT(log[i].start_utime, log[i].end_utime);
    if (i) {
      EXPECT_LE(log[i - 1].end_utime, log[i].start_utime);
    }
  }
}

TEST(SimulatedWorker, SkeletonIsABodyWithConstantBonesAndTheWristAtIndex4) {
  WorkerProfile p = profile("close_skts");
  p.wrist_noise = 0.0;
  SimulatedWorker dut(p, 23);
  std::vector<double> bone0;
  const auto& bones = skeleton_bones();
  int frames = 0;
  double max_speed = 0.0;
  Eigen::Vector3d last = Eigen::Vector3d::Constant(std::nan(""));
  run_with_perfect_robot(dut, 9, InventoryParams(), 10.0, 1.0 / 30.0,
                         [&](const SimulatedWorker& w, const Inventory&) {
                           const SkeletonFrame f = w.skeleton(w.utime());
                           ASSERT_TRUE(f.position.allFinite());
                           ASSERT_TRUE((f.confidence.array() >= 0).all());
                           ASSERT_TRUE((f.confidence.array() <= 1).all());
                           ASSERT_LT((f.position.row(kRightWristIndex).transpose() - w.wrist())
                                         .norm(),
                                     1e-9);
                           std::vector<double> len;
                           for (const auto& b : bones) {
                             len.push_back(
                                 (f.position.row(b[0]) - f.position.row(b[1])).norm());
                           }
                           if (bone0.empty()) bone0 = len;
                           for (size_t i = 0; i < len.size(); ++i) {
                             ASSERT_NEAR(len[i], bone0[i], 1e-9) << "bone " << i;
                           }
                           // The body stands at the worker side (y < 0), head above hips.
                           EXPECT_LT(f.position(8, 1), 0.0);
                           EXPECT_GT(f.position(0, 2), f.position(8, 2));
                           if (last.allFinite()) {
                             max_speed = std::max(max_speed, (w.wrist() - last).norm() * 30.0);
                           }
                           last = w.wrist();
                           ++frames;
                         });
  EXPECT_GT(frames, 3000);
  EXPECT_NEAR(bone0[3], BodyModel().forearm, 1e-9);
  EXPECT_NEAR(bone0[2], BodyModel().upper_arm, 1e-9);
  // Minimum-jerk reaches at ~0.7 m/s mean peak below ~2.5 m/s: human-like, no jumps.
  EXPECT_LT(max_speed, 2.5);
  EXPECT_GT(max_speed, 0.5);
}

TEST(SimulatedWorker, CameraNoiseHasTheProfileSd) {
  WorkerProfile p = profile("average");
  p.wrist_noise = 0.02;
  SimulatedWorker noisy(p, 2);
  p.wrist_noise = 0.0;
  SimulatedWorker clean(p, 2);
  Inventory c1, c2;
  noisy.begin_task(0, c1, 0);
  clean.begin_task(0, c2, 0);
  double sum2 = 0.0;
  int n = 0;
  for (int i = 0; i < 600; ++i) {
    noisy.step(1.0 / 30.0, c1);
    clean.step(1.0 / 30.0, c2);
    const JointPositions d =
        noisy.skeleton(noisy.utime()).position - clean.skeleton(clean.utime()).position;
    sum2 += d.squaredNorm();
    n += d.size();
  }
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.02, 0.001);
}

TEST(SimulatedWorker, DropoutsGiveNanAndZeroConfidence) {
  WorkerProfile p = profile("average");
  p.dropout_rate = 0.25;
  SimulatedWorker dut(p, 2);
  Inventory inventory;
  dut.begin_task(0, inventory, 0);
  int lost = 0;
  for (int i = 0; i < 2000; ++i) {
    dut.step(1.0 / 30.0, inventory);
    const SkeletonFrame f = dut.skeleton(dut.utime());
    if (std::isnan(f.position(kRightWristIndex, 0))) {
      ++lost;
      EXPECT_EQ(f.confidence.maxCoeff(), 0.0f);
    }
  }
  EXPECT_NEAR(lost / 2000.0, 0.25, 0.04);
}

TEST(SimulatedWorker, SmallSktWorkerDriftsAfterTheDemonstrations) {
  // Cause 1 (paper 000 §VI.B): where the worker works moves away after the demos.
  const WorkerProfile p = profile("small_skt");
  auto mean_offset = [&](int task) {
    double sum = 0.0;
    int n = 0;
    for (int seed = 0; seed < 10; ++seed) {
      SimulatedWorker dut(p, seed);
      Inventory inventory;
      dut.begin_task(task, inventory, 0);
      for (Station s : {Station::kWs1, Station::kWs2, Station::kWs3, Station::kWs4}) {
        sum += (dut.work_position(s) - CellLayout().position(s)).head<2>().norm();
        ++n;
      }
    }
    return sum / n;
  };
  const double demo = mean_offset(3);
  const double late = mean_offset(p.demo_tasks + 5);
  EXPECT_LT(demo, 0.015);
  EXPECT_NEAR(late, p.drift_max, 0.02);
}

/// Frames whose wrist is within `radius` of a station it is not working at, outside the
/// moves that merely start or end there.
int false_access_frames(const WorkerProfile& p, uint64_t seed, double radius) {
  SimulatedWorker dut(p, seed);
  int n = 0;
  run_with_perfect_robot(dut, 0, InventoryParams(), 10.0, 1.0 / 30.0,
                         [&](const SimulatedWorker& w, const Inventory&) {
                           const WorkerTruth t = w.truth();
                           for (Station s : {Station::kWs1, Station::kWs2, Station::kWs3,
                                             Station::kWs4}) {
                             if (t.current_station == s) continue;
                             if ((t.wrist - w.work_position(s)).norm() < radius &&
                                 t.phase != Phase::kRedoing &&
                                 (t.phase == Phase::kResting || t.phase == Phase::kMoving) &&
                                 t.next_station != s) {
                               ++n;
                             }
                           }
                         });
  return n;
}

TEST(SimulatedWorker, CloseSktWorkerPassesOverNeighbouringStations) {
  // Cause 2 (paper 000 §VI.B): the habit makes the wrist linger at other stations.
  int close = 0, average = 0;
  for (int seed = 0; seed < 5; ++seed) {
    close += false_access_frames(profile("close_skts"), seed, 0.05);
    average += false_access_frames(profile("average"), seed, 0.05);
  }
  EXPECT_GT(close, 30 * 5 * 2);  // seconds' worth per task
  EXPECT_GT(close, 5 * average + 30);
}

TEST(SimulatedWorker, NoticeFollowsTheProfile) {
  std::vector<double> rates;
  for (const char* name : {"skilled", "careless"}) {
    const WorkerProfile p = profile(name);
    SimulatedWorker dut(p, 8);
    EXPECT_FALSE(dut.notice(0, Task::kRefillBlocks, Task::kRefillBlocks).has_value());
    int noticed = 0;
    std::vector<double> delays;
    const int n = 4000;
    for (int i = 0; i < n; ++i) {
      const int64_t t = 1'000'000LL * i;
      auto fb = dut.notice(t, Task::kRetrieveWs3, Task::kRefillBlocks);
      if (!fb) continue;
      ++noticed;
      EXPECT_EQ(fb->task, Task::kRefillBlocks);
      EXPECT_GT(fb->utime, t);
      delays.push_back(static_cast<double>(fb->utime - t) * 1e-6);
    }
    EXPECT_NEAR(static_cast<double>(noticed) / n, p.notice_prob, 0.03) << name;
    EXPECT_NEAR(median(delays) / p.notice_delay.median, 1.0, 0.1) << name;
    rates.push_back(static_cast<double>(noticed) / n);
  }
  // A careless worker lets most wrong choices pass; a skilled one reports nearly all.
  EXPECT_GT(rates[0], 0.9);
  EXPECT_LT(rates[1], 0.5);
}

TEST(SimulatedWorker, NoticeDoesNotChangeTheMotion) {
  SimulatedWorker a(profile("average"), 3), b(profile("average"), 3);
  Inventory ca, cb;
  a.begin_task(0, ca, 0);
  b.begin_task(0, cb, 0);
  for (int i = 0; i < 900; ++i) {
    if (i % 30 == 0) b.notice(b.utime(), Task::kWait, Task::kRefillBlocks);
    a.step(1.0 / 30.0, ca);
    b.step(1.0 / 30.0, cb);
    ASSERT_EQ(a.wrist(), b.wrist());
  }
}

TEST(SimulatedWorker, BadInputIsAnInputError) {
  SimulatedWorker dut(profile("average"), 1);
  Inventory inventory;
  EXPECT_THROW(dut.step(0.1, inventory), InputError);  // before begin_task
  EXPECT_THROW(dut.begin_task(-1, inventory, 0), InputError);
  dut.begin_task(0, inventory, 0);
  EXPECT_THROW(dut.step(std::nan(""), inventory), InputError);
  EXPECT_THROW(dut.step(-0.1, inventory), InputError);
  EXPECT_THROW(dut.step(0.0, inventory), InputError);
  WorkerProfile bad = profile("average");
  bad.hand_speed = -1.0;
  EXPECT_THROW(SimulatedWorker(bad, 1), ModelError);
  EXPECT_THROW(pose_body(BodyModel(), Eigen::Vector3d(std::nan(""), 0, 0)), InputError);
}

}  // namespace
}  // namespace hrc::sim
