#include "skt/access_tracker.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>

#include "common/error.h"

namespace hrc::skt {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int64_t kStep = 100000;  // 10 Hz [us]

Skt unit_sphere(const Eigen::Vector3d& mean, double access_radius) {
  Skt s;
  s.mean = mean;
  s.covariance = Eigen::Matrix3d::Identity();
  s.access_radius = access_radius;
  return s;
}

TrackerParams params(double hysteresis, double min_dwell_s, double max_gap_s) {
  TrackerParams p;
  p.hysteresis = hysteresis;
  p.min_dwell_s = min_dwell_s;
  p.max_gap_s = max_gap_s;
  return p;
}

// Feeds x positions along the x axis at 10 Hz from utime 0; collects all events.
std::vector<AccessEvent> feed_x(AccessTracker& dut, const std::vector<double>& xs,
                                int64_t t0 = 0) {
  std::vector<AccessEvent> all;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    for (const auto& e :
         dut.update(t0 + static_cast<int64_t>(i) * kStep, {xs[i], 0, 0})) {
      all.push_back(e);
    }
  }
  return all;
}

TEST(TrackerParamsTest, ValidateAndToString) {
  EXPECT_NO_THROW(TrackerParams().validate());
  EXPECT_EQ(TrackerParams().to_string(),
            "TrackerParams(hysteresis=0.15, min_dwell_s=0.2, max_gap_s=0.5)");
  EXPECT_THROW(params(-0.1, 0.2, 0.5).validate(), ModelError);
  EXPECT_THROW(params(kNaN, 0.2, 0.5).validate(), ModelError);
  EXPECT_THROW(params(0.1, -0.2, 0.5).validate(), ModelError);
  EXPECT_THROW(params(0.1, 0.2, 0.0).validate(), ModelError);
  EXPECT_THROW(params(0.1, 0.2, std::numeric_limits<double>::infinity()).validate(),
               ModelError);
  try {
    params(0.1, 0.2, -1).validate();
    FAIL() << "max_gap_s = -1 accepted";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("max_gap_s"), std::string::npos) << e.what();
  }
  EXPECT_THROW(AccessTracker(SktSet({}), params(0.1, kNaN, 0.5)), ModelError);
}

// Radius 1, hysteresis 0.15 (exit beyond 1.15), dwell 0.2 s, samples every 0.1 s.
TEST(WristSpeedTest, TwoFrameDifferencesAveragedOverATrailingWindow) {
  WristSpeed v(0.2, 0.5);
  EXPECT_EQ(v.update(0, {0, 0, 0}), 0.0);  // no speed from fewer than three samples
  EXPECT_EQ(v.update(kStep, {0.1, 0, 0}), 0.0);
  EXPECT_NEAR(v.update(2 * kStep, {0.2, 0, 0}), 1.0, 1e-12);  // 0.2 m in 0.2 s
  EXPECT_NEAR(v.update(3 * kStep, {0.2, 0, 0}), 0.75, 1e-12);  // (1 + 0.1 / 0.2) / 2
  EXPECT_NEAR(v.update(4 * kStep, {0.2, 0, 0}), (1.0 + 0.5 + 0.0) / 3, 1e-12);
  EXPECT_NEAR(v.update(5 * kStep, {0.2, 0, 0}), (0.5 + 0.0 + 0.0) / 3, 1e-12);  // 0.2 s back
  EXPECT_EQ(v.update(20 * kStep, {5, 0, 0}), 0.0);  // after a gap: starts over
  // Batch as streamed; NaN rows get NaN and are skipped.
  Eigen::VectorX<int64_t> t(4);
  t << 0, kStep, 2 * kStep, 3 * kStep;
  RowMatrixX3d p(4, 3);
  p << 0, 0, 0, 0.1, 0, 0, kNaN, kNaN, kNaN, 0.3, 0, 0;
  const Eigen::VectorXd out = wrist_speeds(t, p, 0.2, 0.5);
  EXPECT_EQ(out[0], 0.0);
  EXPECT_TRUE(std::isnan(out[2]));
  EXPECT_NEAR(out[3], 1.0, 1e-12);  // 0.3 m in 0.3 s
  EXPECT_THROW(wrist_speeds(t, p.topRows(3), 0.2, 0.5), InputError);
}

TEST(AccessTrackerTest, AnExitSpeedEndsNoAccessOfAStillWristAndStartsNoneOfAPassingOne) {
  TrackerParams gated = params(0.15, 0.2, 0.5);
  gated.exit_speed_mps = 0.5;
  gated.speed_window_s = 0.0;  // the latest two-frame speed alone
  EXPECT_NE(gated.to_string().find("exit_speed_mps=0.5"), std::string::npos);
  // Through the unit SKT at 1 m/s (2 s inside), then back in and still at x = 0 for 1 s.
  std::vector<double> xs;
  for (int i = 0; i <= 60; ++i) xs.push_back(-3.0 + 0.1 * i);
  for (int i = 0; i < 10; ++i) xs.push_back(0.0);
  const std::vector<double> pass(xs.begin(), xs.begin() + 61);
  AccessTracker paper(SktSet({unit_sphere({0, 0, 0}, 1.0)}), params(0.15, 0.2, 0.5));
  feed_x(paper, pass);
  ASSERT_EQ(paper.work_log().size(), 1u);  // by region alone the pass is an access
  AccessTracker dut(SktSet({unit_sphere({0, 0, 0}, 1.0)}), gated);
  feed_x(dut, xs);
  dut.finish(static_cast<int64_t>(xs.size()) * kStep);
  ASSERT_EQ(dut.work_log().size(), 1u);
  // The jump from x = 3 to 0 is fast for two samples; the access starts when it is not.
  EXPECT_EQ(dut.work_log()[0].start_utime, 63 * kStep);
  EXPECT_EQ(dut.work_log()[0].end_utime, 71 * kStep);
  TrackerParams bad = gated;
  for (double v : {0.0, -1.0, kNaN}) {
    bad.exit_speed_mps = v;
    EXPECT_THROW(bad.validate(), ModelError) << v;
  }
  bad = gated;
  bad.speed_window_s = -0.1;
  EXPECT_THROW(bad.validate(), ModelError);
}

TEST(AccessTrackerTest, ScriptedPathEnterAndExitTimes) {
  AccessTracker dut(SktSet({unit_sphere({0, 0, 0}, 1.0)}), params(0.15, 0.2, 0.5));
  //                t = 0.0  0.1  0.2  0.3  0.4  0.5  0.6  0.7  0.8  0.9
  const std::vector<double> xs{3.0, 2.0, 0.9, 0.5, 0.0, 0.5, 1.1, 1.14, 1.2, 3.0};
  std::vector<AccessEvent> events;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    const int64_t t = static_cast<int64_t>(i) * kStep;
    const auto ev = dut.update(t, {xs[i], 0, 0});
    if (i < 4) {
      EXPECT_TRUE(ev.empty()) << "t=" << t;
      EXPECT_EQ(dut.current(), -1) << "before the dwell is reached";
    }
    if (i == 4) {  // 0.4 - 0.2 = min_dwell: ENTER, stamped with the entry time
      ASSERT_EQ(ev.size(), 1u);
      EXPECT_EQ(ev[0].kind, AccessEvent::kEnter);
      EXPECT_EQ(ev[0].utime, 2 * kStep);
      EXPECT_EQ(ev[0].skt, 0);
      EXPECT_DOUBLE_EQ(ev[0].position.x(), 0.9);
      EXPECT_DOUBLE_EQ(ev[0].mahalanobis, 0.9);
      EXPECT_EQ(ev[0].duration_s, 0.0);
    }
    if (i >= 4 && i <= 7) {
      EXPECT_EQ(dut.current(), 0) << "inside or in the band at t=" << t;
    }
    if (i == 8) {  // 1.2 > 1.15: EXIT
      ASSERT_EQ(ev.size(), 1u);
      EXPECT_EQ(ev[0].kind, AccessEvent::kExit);
      EXPECT_EQ(ev[0].utime, 8 * kStep);
      EXPECT_NEAR(ev[0].duration_s, 0.6, 1e-12);
      EXPECT_NEAR(ev[0].mahalanobis, 1.2, 1e-12);
      EXPECT_EQ(dut.current(), -1);
    }
    if (i == 9) {
      EXPECT_TRUE(ev.empty());
    }
    events.insert(events.end(), ev.begin(), ev.end());
  }
  ASSERT_EQ(dut.work_log().size(), 1u);
  EXPECT_EQ(dut.work_log()[0].skt, 0);
  EXPECT_EQ(dut.work_log()[0].start_utime, 2 * kStep);
  EXPECT_EQ(dut.work_log()[0].end_utime, 8 * kStep);
  EXPECT_NEAR(dut.work_log()[0].duration_s(), 0.6, 1e-12);
  EXPECT_TRUE(dut.finish(10 * kStep).empty());
  EXPECT_EQ(dut.skipped(), 0);
}

TEST(AccessTrackerTest, MinDwellDiscardsShortPasses) {
  AccessTracker dut(SktSet({unit_sphere({0, 0, 0}, 1.0)}), params(0.15, 0.2, 0.5));
  // In for 0.1 s (one sample), out, in for 0.1 s again: both shorter than 0.2 s.
  const auto events = feed_x(dut, {3.0, 0.5, 2.0, 3.0, 0.0, 2.0, 3.0});
  EXPECT_TRUE(events.empty());
  EXPECT_TRUE(dut.work_log().empty());
  EXPECT_TRUE(dut.finish(7 * kStep).empty());

  // An access exactly min_dwell long is kept: entered at 0.1, left at 0.3. It was never
  // confirmed while inside (0.2 - 0.1 < 0.2), so ENTER and EXIT come together.
  AccessTracker exact(SktSet({unit_sphere({0, 0, 0}, 1.0)}), params(0.15, 0.2, 0.5));
  const auto ev = feed_x(exact, {3.0, 0.5, 0.5, 2.0});
  ASSERT_EQ(ev.size(), 2u);
  EXPECT_EQ(ev[0].kind, AccessEvent::kEnter);
  EXPECT_EQ(ev[0].utime, kStep);
  EXPECT_EQ(ev[1].kind, AccessEvent::kExit);
  EXPECT_EQ(ev[1].utime, 3 * kStep);
  EXPECT_NEAR(ev[1].duration_s, 0.2, 1e-12);

  // With min_dwell 0, ENTER comes at the entry sample itself.
  AccessTracker eager(SktSet({unit_sphere({0, 0, 0}, 1.0)}), params(0.15, 0.0, 0.5));
  const auto e0 = eager.update(0, {0.5, 0, 0});
  ASSERT_EQ(e0.size(), 1u);
  EXPECT_EQ(e0[0].kind, AccessEvent::kEnter);
  EXPECT_EQ(eager.current(), 0);
}

TEST(AccessTrackerTest, SwitchesToNearerSktAndFinishCloses) {
  // Two spheres 1.5 m apart, radius 1: their inner balls overlap between 0.5 and 1.
  AccessTracker dut(SktSet({unit_sphere({0, 0, 0}, 1.0), unit_sphere({1.5, 0, 0}, 1.0)}),
                    params(0.5, 0.0, 0.5));
  // 0.7: inside both, 0 nearer (0.7 < 0.8). 0.74: 0 still nearer. 0.76: 1 is nearer
  // (0.74 < 0.76): switch at 0.2 s. 0.74 again: back to 0 at 0.3 s.
  auto ev = feed_x(dut, {0.7, 0.74, 0.76, 0.74});
  ASSERT_EQ(ev.size(), 5u);
  EXPECT_EQ(ev[0].kind, AccessEvent::kEnter);
  EXPECT_EQ(ev[0].skt, 0);
  EXPECT_EQ(ev[1].kind, AccessEvent::kExit);
  EXPECT_EQ(ev[1].skt, 0);
  EXPECT_EQ(ev[1].utime, 2 * kStep);
  EXPECT_EQ(ev[2].kind, AccessEvent::kEnter);
  EXPECT_EQ(ev[2].skt, 1);
  EXPECT_EQ(ev[2].utime, 2 * kStep);
  EXPECT_EQ(ev[3].kind, AccessEvent::kExit);
  EXPECT_EQ(ev[3].skt, 1);
  EXPECT_EQ(ev[4].skt, 0);
  EXPECT_EQ(dut.current(), 0);

  // -1.2 and -1.4 are in SKT 0's hysteresis band (<= 1.5) and outside SKT 1: no change.
  ev = feed_x(dut, {-1.2, -1.4}, 4 * kStep);
  EXPECT_TRUE(ev.empty());
  EXPECT_EQ(dut.current(), 0);
  ev = dut.finish(6 * kStep);
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, AccessEvent::kExit);
  EXPECT_EQ(ev[0].utime, 6 * kStep);
  EXPECT_EQ(dut.current(), -1);
  ASSERT_EQ(dut.work_log().size(), 3u);
  EXPECT_EQ(dut.work_log()[2].start_utime, 3 * kStep);
  EXPECT_EQ(dut.work_log()[2].end_utime, 6 * kStep);
  EXPECT_THROW(dut.finish(5 * kStep), InputError);
}

TEST(AccessTrackerTest, TimestampsMustIncrease) {
  AccessTracker dut(SktSet({unit_sphere({0, 0, 0}, 1.0)}), TrackerParams());
  dut.update(1000, {0, 0, 0});
  try {
    dut.update(999, {0, 0, 0});
    FAIL() << "backwards time accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(
        std::string(e.what()).rfind("timestamps must increase: got 999 after 1000", 0),
        0u)
        << e.what();
  }
  EXPECT_THROW(dut.update(1000, {0, 0, 0}), InputError);  // equal
  EXPECT_THROW(dut.update(900, {kNaN, kNaN, kNaN}),
               InputError);  // missing, still ordered
  EXPECT_NO_THROW(dut.update(1001, {0, 0, 0}));
  EXPECT_THROW(dut.update(2000, {std::numeric_limits<double>::infinity(), 0, 0}),
               InputError);
}

TEST(AccessTrackerTest, NaNSamplesCountedAndGapsEndAccess) {
  AccessTracker dut(SktSet({unit_sphere({0, 0, 0}, 1.0)}), params(0.15, 0.2, 0.5));
  // In at 0 .. 0.3, then NaN at 0.4 .. 0.8 (gap since last valid 0.5 s: not > max_gap),
  // valid again at 0.8: the access survives.
  feed_x(dut, {0.0, 0.0, 0.0, 0.0});
  EXPECT_EQ(dut.current(), 0);
  for (int i = 4; i < 8; ++i) EXPECT_TRUE(dut.update(i * kStep, {kNaN, 0, 0}).empty());
  EXPECT_EQ(dut.skipped(), 4);
  EXPECT_TRUE(dut.update(8 * kStep, {0.1, 0, 0}).empty());
  EXPECT_EQ(dut.current(), 0);
  // NaN from 0.9; at 1.4 the gap since 0.8 is 0.6 s > 0.5 s: EXIT stamped 0.8.
  std::vector<AccessEvent> ev;
  for (int i = 9; i <= 14; ++i) {
    auto e = dut.update(i * kStep, {kNaN, kNaN, kNaN});
    if (i < 14) {
      EXPECT_TRUE(e.empty()) << i;
    }
    ev.insert(ev.end(), e.begin(), e.end());
  }
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, AccessEvent::kExit);
  EXPECT_EQ(ev[0].utime, 8 * kStep);
  EXPECT_NEAR(ev[0].duration_s, 0.8, 1e-12);
  EXPECT_DOUBLE_EQ(ev[0].position.x(), 0.1);
  EXPECT_EQ(dut.skipped(), 10);
  EXPECT_EQ(dut.current(), -1);

  // Dropped frames (no samples at all) count as a gap too; the next valid sample starts a
  // new access.
  AccessTracker drop(SktSet({unit_sphere({0, 0, 0}, 1.0)}), params(0.15, 0.2, 0.5));
  feed_x(drop, {0.0, 0.0, 0.0});
  ev = drop.update(9 * kStep, {0, 0, 0});
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].utime, 2 * kStep);
  ASSERT_EQ(drop.work_log().size(), 1u);
  EXPECT_EQ(drop.current(), -1);  // the new access has not dwelled yet
  // finish after a long gap closes at the last valid sample.
  drop.update(10 * kStep, {0, 0, 0});
  drop.update(11 * kStep, {0, 0, 0});
  ev = drop.finish(30 * kStep);
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].utime, 11 * kStep);
  EXPECT_EQ(drop.work_log().back().start_utime, 9 * kStep);
}

// Property: a wrist held on an SKT's boundary with noise that stays inside the hysteresis
// band never flickers: one ENTER, one EXIT at finish. Without hysteresis the same path
// flickers, so the test can tell the two apart. Seeded sweep over SKTs and noise levels.
TEST(AccessTrackerTest, HysteresisNeverFlickersOnBoundary) {
  std::mt19937_64 rng(42);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> axis(0.02, 0.2);
  std::uniform_real_distribution<double> radius(1.0, 3.0);
  std::uniform_real_distribution<double> hyst(0.05, 0.5);
  int flickering_without = 0;
  int cases = 0;
  for (int rep = 0; rep < 200; ++rep) {
    const Eigen::Matrix3d r = Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng))
                                  .normalized()
                                  .toRotationMatrix();
    const Eigen::Vector3d sd(axis(rng), axis(rng), axis(rng));
    Skt skt;
    skt.mean = Eigen::Vector3d(n(rng), n(rng), n(rng)) * 0.3;
    skt.covariance = r * sd.cwiseAbs2().asDiagonal() * r.transpose();
    skt.covariance = (0.5 * (skt.covariance + skt.covariance.transpose())).eval();
    skt.access_radius = radius(rng);
    const double h = hyst(rng);
    const Eigen::Matrix3d l = skt.covariance.llt().matrixL();
    Eigen::Vector3d dir(n(rng), n(rng), n(rng));
    dir.normalize();
    for (const double noise_fraction : {0.1, 0.5, 0.95}) {
      ++cases;
      const double noise = noise_fraction * h;  // |d / r - 1| <= noise < h
      std::uniform_real_distribution<double> u(-noise, noise);
      std::vector<Eigen::Vector3d> path;
      path.push_back(skt.mean + l * dir * (0.5 * skt.access_radius));  // clearly inside
      for (int i = 0; i < 300; ++i) {
        path.push_back(skt.mean + l * dir * (skt.access_radius * (1.0 + u(rng))));
      }
      for (const double hysteresis : {h, 0.0}) {
        AccessTracker dut(SktSet({skt}), params(hysteresis, 0.0, 0.5));
        int enters = 0;
        int exits = 0;
        for (std::size_t i = 0; i < path.size(); ++i) {
          for (const auto& e : dut.update(static_cast<int64_t>(i) * 33333, path[i])) {
            (e.kind == AccessEvent::kEnter ? enters : exits)++;
          }
        }
        if (hysteresis > 0.0) {
          ASSERT_EQ(enters, 1) << "rep " << rep << " noise " << noise_fraction;
          ASSERT_EQ(exits, 0) << "rep " << rep << " noise " << noise_fraction;
          ASSERT_EQ(dut.current(), 0);
          const auto last = dut.finish(static_cast<int64_t>(path.size()) * 33333);
          ASSERT_EQ(last.size(), 1u);
          ASSERT_EQ(dut.work_log().size(), 1u);
          ASSERT_EQ(dut.work_log()[0].start_utime, 0);
        } else if (exits > 10) {
          ++flickering_without;
        }
      }
    }
  }
  EXPECT_EQ(flickering_without, cases);
}

// Property: on a random walk over several SKTs, with missing samples, the work log equals
// the events (ENTER/EXIT pairs), intervals do not overlap, each lasts >= min_dwell, and
// track() gives the same log as the update loop.
TEST(AccessTrackerTest, WorkLogEqualsEventsRandomSweep) {
  std::mt19937_64 rng(1234);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int rep = 0; rep < 30; ++rep) {
    std::vector<Skt> skts;
    const int k = 2 + rep % 6;
    for (int j = 0; j < k; ++j) {
      Skt s;
      s.mean = Eigen::Vector3d(0.3 * j, 0.1 * std::sin(j), 0.0);
      s.covariance = Eigen::Vector3d(0.004, 0.003, 0.002).asDiagonal();
      s.covariance(0, 1) = s.covariance(1, 0) = 0.001 * ((j % 3) - 1);
      s.access_radius = 1.5 + 0.5 * unit(rng);
      skts.push_back(s);
    }
    const SktSet set(skts);
    const TrackerParams p = params(0.05 + 0.3 * unit(rng), 0.1 + 0.3 * unit(rng), 0.3);
    const int count = 3000;
    Eigen::VectorX<int64_t> utimes(count);
    RowMatrixX3d points(count, 3);
    Eigen::Vector3d pos = skts[0].mean;
    int target = 0;
    int64_t t = 1'000'000;
    for (int i = 0; i < count; ++i) {
      if (unit(rng) < 0.02) target = static_cast<int>(unit(rng) * k);
      pos += 0.15 * (skts[target].mean - pos) +
             0.01 * Eigen::Vector3d(n(rng), n(rng), n(rng));
      t += 20000 + static_cast<int64_t>(30000 * unit(rng));
      if (unit(rng) < 0.01) t += 400000;  // an occasional camera dropout
      utimes[i] = t;
      points.row(i) = pos.transpose();
      if (unit(rng) < 0.05) points.row(i).setConstant(kNaN);
    }

    AccessTracker dut(set, p);
    std::vector<AccessEvent> events;
    int64_t missing = 0;
    for (int i = 0; i < count; ++i) {
      const auto ev = dut.update(utimes[i], points.row(i).transpose());
      if (std::isnan(points(i, 0))) {
        ++missing;
      }
      for (const auto& e : ev) {
        ASSERT_LE(e.utime, utimes[i]);
        ASSERT_GE(e.skt, 0);
        ASSERT_LT(e.skt, k);
      }
      events.insert(events.end(), ev.begin(), ev.end());
      ASSERT_TRUE(dut.current() == -1 ||
                  (!events.empty() && events.back().kind == AccessEvent::kEnter &&
                   events.back().skt == dut.current()));
    }
    const auto last = dut.finish(utimes[count - 1]);
    events.insert(events.end(), last.begin(), last.end());
    EXPECT_EQ(dut.skipped(), missing);

    const auto& log = dut.work_log();
    ASSERT_EQ(events.size(), 2 * log.size());
    ASSERT_GT(log.size(), 5u) << "the walk should visit SKTs";
    for (std::size_t j = 0; j < log.size(); ++j) {
      const AccessEvent& enter = events[2 * j];
      const AccessEvent& exit = events[2 * j + 1];
      ASSERT_EQ(enter.kind, AccessEvent::kEnter);
      ASSERT_EQ(exit.kind, AccessEvent::kExit);
      ASSERT_EQ(enter.skt, log[j].skt);
      ASSERT_EQ(exit.skt, log[j].skt);
      ASSERT_EQ(enter.utime, log[j].start_utime);
      ASSERT_EQ(exit.utime, log[j].end_utime);
      ASSERT_DOUBLE_EQ(exit.duration_s, log[j].duration_s());
      ASSERT_GE(log[j].duration_s(), p.min_dwell_s - 1e-9);
      ASSERT_LE(enter.mahalanobis, skts[enter.skt].access_radius);
      if (j > 0) {
        ASSERT_LE(log[j - 1].end_utime, log[j].start_utime);
      }
    }

    int64_t skipped = -1;
    const auto batch = track(set, p, utimes, points, &skipped);
    EXPECT_EQ(skipped, missing);
    ASSERT_EQ(batch.size(), log.size());
    for (std::size_t j = 0; j < log.size(); ++j) {
      ASSERT_EQ(batch[j].skt, log[j].skt);
      ASSERT_EQ(batch[j].start_utime, log[j].start_utime);
      ASSERT_EQ(batch[j].end_utime, log[j].end_utime);
    }
  }
}

TEST(TrackTest, BadInput) {
  const SktSet set({unit_sphere({0, 0, 0}, 1.0)});
  Eigen::VectorX<int64_t> utimes(3);
  utimes << 0, 10, 5;
  const RowMatrixX3d points = RowMatrixX3d::Zero(3, 3);
  try {
    track(set, TrackerParams(), utimes, points, nullptr);
    FAIL() << "unsorted utimes accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("row 2: timestamps must increase", 0), 0u)
        << e.what();
  }
  EXPECT_THROW(track(set, TrackerParams(), utimes.head(2), points, nullptr), InputError);
  const Eigen::VectorX<int64_t> none(0);
  EXPECT_TRUE(track(set, TrackerParams(), none, RowMatrixX3d(0, 3), nullptr).empty());
}

}  // namespace
}  // namespace hrc::skt
