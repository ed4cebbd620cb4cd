// The worker's safety around the arm (paper 000 §IV): ISO/TS 15066 speed and separation
// monitoring with power and force limiting, the gate that decides which skeleton frames
// are believed, and the hand's contact measured in Bullet.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "common/cell.h"
#include "common/error.h"
#include "robot/controller.h"
#include "robot/kinematics.h"
#include "robot/safety.h"
#include "robot/scara_world.h"
#include "robot/task_executor.h"

namespace hrc::robot {
namespace {

constexpr double kDt = 0.001;

// The reference the monitor is checked against, independent of its closed-form segment
// distances: the arm's joints from its own planar forward kinematics, each link's centre
// line and the forearm sampled densely, every pair of samples compared, point speeds by
// finite differences of the joints. The geometry is docs/safety.md's: links are capsules
// of link_radius_m (the tool grows by held_object_radius_m while holding), the forearm a
// capsule of forearm_radius_m from elbow to wrist, the hand a sphere of hand_radius_m.
struct Sampled {
  double distance_m;     // a lower bound on the surface-to-surface distance [m]
  double toward_mps;     // fastest approach of a link point toward the forearm [m/s]
  double max_speed_mps;  // fastest point of the arm [m/s]
};

constexpr int kLinkSamples = 64, kForearmSamples = 41;

using Joints = std::array<Eigen::Vector3d, 4>;  // base, elbow, wrist, tool [m]

Joints planar_joints(const ScaraParams& arm, const Eigen::Vector3d& q) {
  Joints j{arm.base_position};
  double angle = 0.0;
  for (int i = 0; i < 3; ++i) {
    angle += q(i);
    const Eigen::Vector3d along(std::cos(angle), std::sin(angle), 0.0);
    j[i + 1] = j[i] + arm.link_length(i) * along;
  }
  return j;
}

std::vector<Eigen::Vector3d> link_samples(const ScaraParams& arm,
                                          const Eigen::Vector3d& q) {
  const Joints j = planar_joints(arm, q);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < kLinkSamples; ++k) {
      pts.push_back(j[i] + (k / double(kLinkSamples)) * (j[i + 1] - j[i]));
    }
  }
  pts.push_back(j[3]);
  return pts;
}

Sampled sampled(const ScaraParams& arm, const SafetyParams& p, const Eigen::Vector3d& q,
                const Eigen::Vector3d& qd, const HumanPose& h, bool holding) {
  const auto a = link_samples(arm, q);
  const double dt = 1e-7;
  const auto ahead = link_samples(arm, q + dt * qd);
  const Eigen::Vector3d e = h.wrist - h.elbow;
  std::vector<Eigen::Vector3d> body;
  for (int k = 0; k < kForearmSamples; ++k) {
    body.push_back(h.elbow + (k / double(kForearmSamples - 1)) * e);
  }
  Sampled out{INFINITY, -INFINITY, 0.0};
  for (size_t i = 0; i < a.size(); ++i) {
    const bool tool = i + 1 == a.size();
    const double r = p.link_radius_m + (tool && holding ? p.held_object_radius_m : 0.0);
    const Eigen::Vector3d v = (ahead[i] - a[i]) / dt;
    out.max_speed_mps = std::max(out.max_speed_mps, v.norm());
    for (const Eigen::Vector3d& b : body) {
      const double d = (b - a[i]).norm() - r - p.forearm_radius_m;
      out.distance_m = std::min(out.distance_m, d);
    }
    const double to_hand = (h.wrist - a[i]).norm() - r - p.hand_radius_m;
    out.distance_m = std::min(out.distance_m, to_hand);
    // The forearm's nearest point: the sample's projection onto the elbow-wrist line.
    const double e2 = e.squaredNorm();
    const double u = e2 > 0.0 ? std::clamp((a[i] - h.elbow).dot(e) / e2, 0.0, 1.0) : 1.0;
    const Eigen::Vector3d gap = h.elbow + u * e - a[i];
    const double toward = gap.norm() > 1e-9 ? v.dot(gap.normalized()) : v.norm();
    out.toward_mps = std::max(out.toward_mps, toward);
  }
  // The true closest points are within half a sample spacing of a sample on each side.
  const double link_step = arm.link_length.maxCoeff() / kLinkSamples;
  out.distance_m -= 0.5 * (link_step + e.norm() / (kForearmSamples - 1));
  return out;
}

TEST(SafetyParams, ProtectiveDistanceIsIso15066WithAnHonestHandSpeedAndReactionTime) {
  const SafetyParams p;
  EXPECT_GE(p.human_speed_mps, 1.6);  // ISO/TS 15066 §5.5.4: at least 1.6 m/s
  // T_r = 1/30 s camera + 10 ms tick + 1 ms control period.
  EXPECT_NEAR(p.reaction_time_s(kDt), 0.0443333, 1e-6);
  // v_r = 0.5 m/s: S_h = 3.2 (0.044333 + 0.25), S_r = 0.5 · 0.044333, S_s = 0.5 · 0.25,
  // C + Z_d + Z_r = 0.05 + 0.04 + 0.005.
  const double s_p = 3.2 * 0.2943333 + 0.5 * 0.0443333 + 0.125 + 0.095;
  EXPECT_NEAR(p.protective_distance_m(0.5, kDt), s_p, 1e-6);
  EXPECT_NEAR(s_p, 1.1840, 1e-4);
}

TEST(SafetyParams, PflSpeedLimitIsAnnexAForTheHand) {
  const ScaraParams arm;
  const SafetyParams p;
  // m_R = (4 + 2.5 + 0.8) / 2 + 0.45 = 4.1 kg; μ = (1/0.6 + 1/4.1)⁻¹ = 0.523404 kg.
  EXPECT_NEAR(p.robot_effective_mass_kg(arm), 4.1, 1e-12);
  EXPECT_NEAR(p.reduced_mass_kg(arm), 0.5234043, 1e-6);
  // Free hand: 140 N / sqrt(0.523404 kg · 75000 N/m) = 0.70664 m/s; braced hand:
  // 280 N / sqrt(4.1 kg · 75000 N/m) = 0.50491 m/s. The smaller holds.
  EXPECT_NEAR(140.0 / std::sqrt(0.5234043 * 75000.0), 0.70664, 1e-4);
  EXPECT_NEAR(p.pfl_speed_limit_mps(arm), 280.0 / std::sqrt(4.1 * 75000.0), 1e-9);
  EXPECT_NEAR(p.pfl_speed_limit_mps(arm), 0.50491, 1e-4);
}

TEST(SafetyParams, BadValuesThrowModelErrorSayingWhatToChange) {
  SafetyParams p;
  p.human_speed_mps = 0.5;  // below ISO/TS 15066's 1.6 m/s
  EXPECT_THROW(p.validate(), ModelError);
  p = SafetyParams{};
  p.camera_period_s = 0.0;
  EXPECT_THROW(p.validate(), ModelError);
  p = SafetyParams{};
  p.hand_transient_force_n = 100.0;  // below the quasi-static limit
  EXPECT_THROW(p.validate(), ModelError);
  p = SafetyParams{};
  p.plausible_hand_speed_mps = 1.0;
  EXPECT_THROW(p.validate(), ModelError);
  p = SafetyParams{};
  p.cell_min.x() = 5.0;
  EXPECT_THROW(p.validate(), ModelError);
  p = SafetyParams{};
  p.separation_m = 0.0;
  EXPECT_THROW(SpeedSeparationMonitor(ScaraParams{}, p), ModelError);
}

HumanPose forearm_at(const Eigen::Vector3d& wrist) {
  return {wrist, wrist + Eigen::Vector3d(0.0, -0.2, 0.17)};
}

TEST(HumanGate, AFrameIsBelievedOnlyWhenConfidentInsideTheCellAndPlausible) {
  const SafetyParams p;
  HumanGate dut(p);
  const double t_r = p.reaction_time_s(kDt);
  EXPECT_FALSE(dut.current(0, t_r));  // never seen
  const HumanPose near = forearm_at({0.3, 0.0, 0.9});
  EXPECT_TRUE(dut.offer(0, near, 0.9, 0.9));
  ASSERT_TRUE(dut.current(44000, t_r));
  EXPECT_FALSE(dut.current(45000, t_r));  // older than T_r: unseen

  // Spoofed: a wrist at (5, 5, 5) is outside the cell.
  EXPECT_FALSE(dut.offer(33333, forearm_at({5.0, 5.0, 5.0}), 1.0, 1.0));
  EXPECT_FALSE(dut.offer(33333, forearm_at({NAN, 0.0, 0.9}), 1.0, 1.0));
  EXPECT_EQ(dut.counts().outside_cell, 2);
  // Low confidence at the wrist or the elbow.
  EXPECT_FALSE(dut.offer(33333, near, 0.3, 0.9));
  EXPECT_FALSE(dut.offer(33333, near, 0.9, 0.2));
  EXPECT_EQ(dut.counts().low_confidence, 2);
  // A jump of 0.5 m in one frame (15 m/s) is faster than any hand; 3.2 m/s is not.
  EXPECT_FALSE(dut.offer(33333, forearm_at({0.8, 0.0, 0.9}), 0.9, 0.9));
  EXPECT_TRUE(dut.offer(33333, forearm_at({0.3 + 3.2 / 30.0, 0.0, 0.9}), 0.9, 0.9));
  // Out of time order.
  EXPECT_FALSE(dut.offer(20000, near, 0.9, 0.9));
  EXPECT_EQ(dut.counts().implausible, 2);
  EXPECT_EQ(dut.counts().accepted, 2);
  // The spoofed frames changed nothing: the believed wrist is the real one.
  EXPECT_NEAR(dut.current(40000, t_r)->wrist.x(), 0.3 + 3.2 / 30.0, 1e-12);
}

TEST(SpeedSeparationMonitor, UnseenIsAProtectiveStopAndFarIsFullSpeed) {
  const ScaraParams arm;
  SpeedSeparationMonitor dut(arm, SafetyParams{});
  const Eigen::Vector3d q = home_joint_angles(arm), qd = Eigen::Vector3d::Zero();
  const Eigen::Vector3d yd(0.3, 0.0, 0.0);
  EXPECT_EQ(dut.update(nullptr, q, qd, yd, false, kDt), 0.0);
  EXPECT_TRUE(dut.protective_stop());
  EXPECT_TRUE(std::isnan(dut.separation_m()));
  const HumanPose far = forearm_at({0.0, -1.4, 1.0});
  for (int k = 0; k < 600; ++k) dut.update(&far, q, qd, yd, false, kDt);
  EXPECT_DOUBLE_EQ(dut.speed_scale(), 1.0);
  EXPECT_FALSE(dut.protective_stop());
  EXPECT_EQ(dut.protective_stop_steps(), 1);
}

// Feeds ContactAttribution steps of (force, arm approach, distance) with the arm not driven.
double attribute(ContactAttribution& c, const std::vector<std::array<double, 3>>& steps,
                 bool driven = false) {
  double last = 0.0;
  for (const auto& [f, toward, d] : steps) last = c.update(f, toward, d, driven, kDt);
  return last;
}

TEST(ContactAttribution, AHandStrikingAHeldArmIsTheWorkersAndTheArmPressingIsTheArms) {
  ContactAttribution strike;  // the hand closes at 2 m/s on an arm that does not move
  EXPECT_EQ(attribute(strike, {{0, 0, 0.004}, {0, 0, 0.002}, {300, 0.2, -0.001}}), 0.0);
  EXPECT_EQ(strike.max_force_n(), 0.0);
  EXPECT_EQ(strike.contacts(), 1);
  // The strike then moves the link toward the hand (the seen case): still the worker's.
  EXPECT_EQ(attribute(strike, {{250, 0.18, -0.001}, {200, 0.15, 0.0}}), 0.0);

  ContactAttribution press;  // the arm at 0.2 m/s meets a hand that stands still
  EXPECT_DOUBLE_EQ(attribute(press, {{0, 0.2, 0.0004}, {0, 0.2, 0.0002}, {120, 0.2, 0.0}}), 120.0);
  EXPECT_DOUBLE_EQ(press.share(), 1.0);
  EXPECT_DOUBLE_EQ(press.max_onset_approach_mps(), 0.2);
}

TEST(ContactAttribution, BothClosingTheArmsShareIsItsPartOfTheClosingSpeed) {
  // The arm braking at 0.24 m/s toward a hand that closes the gap at 2.4 m/s in all
  // (the 60 s sweep's seed 109683140): a tenth of each force of that contact is the arm's.
  ContactAttribution c;
  EXPECT_NEAR(attribute(c, {{0, 0.24, 0.0048}, {0, 0.24, 0.0024}, {335.5, 0.15, 0.0}}), 33.55,
              1e-9);
  EXPECT_NEAR(c.share(), 0.1, 1e-12);
  EXPECT_NEAR(attribute(c, {{100, 0.3, 0.0}}), 10.0, 1e-9);  // held for the contact
  EXPECT_NEAR(c.max_force_n(), 33.55, 1e-9);
  // The hand retreating as the arm meets it: all the arm's (never above 1).
  ContactAttribution r;
  EXPECT_DOUBLE_EQ(attribute(r, {{0, 0.2, 0.001}, {0, 0.2, 0.0012}, {50, 0.2, 0.0}}), 50.0);
}

TEST(ContactAttribution, AnArmDrivenIntoTheHandDuringAContactOwnsItAndANewContactStartsAnew) {
  ContactAttribution c;
  attribute(c, {{0, 0, 0.002}, {0, 0, 0.0}, {80, 0, 0.0}});  // the worker's press
  EXPECT_EQ(c.share(), 0.0);
  EXPECT_EQ(c.update(80, 0.03, 0.0, true, kDt), 0.0);    // driven but creeping: not yet
  EXPECT_EQ(c.update(90, 0.10, 0.0, true, kDt), 90.0);   // driven toward the hand
  EXPECT_EQ(c.update(95, 0.0, 0.0, false, kDt), 95.0);   // and it stays the arm's contact
  EXPECT_EQ(c.update(0, 0.0, 0.01, false, kDt), 0.0);    // apart
  EXPECT_EQ(c.share(), 0.0);
  EXPECT_EQ(attribute(c, {{0, 0.0, 0.005}, {60, 0.0, 0.0}}), 0.0);  // struck again: a new onset
  EXPECT_EQ(c.contacts(), 2);
  EXPECT_THROW(c.update(1, 0, 0, false, 0.0), InputError);
  EXPECT_THROW(c.update(1, 0, 0, false, NAN), InputError);
}

TEST(ArmProximity, DistanceToTheForearmIsSurfaceToSurface) {
  const ScaraParams arm;
  const SafetyParams p;
  const Eigen::Vector3d q(M_PI / 2, 0.0, 0.0);  // stretched out along +y
  const Eigen::Vector3d tool = forward_kinematics(arm, q);
  // A forearm lying across, 0.3 m beyond the tool (+y) in the arm plane: the gap is
  // 0.3 − link radius − forearm radius.
  const double z = arm.base_position.z();
  const HumanPose h{{tool.x() + 0.35, tool.y() + 0.3, z}, {tool.x() - 0.35, tool.y() + 0.3, z}};
  const ArmProximity a = arm_proximity(arm, p, q, Eigen::Vector3d::Zero(), h, false);
  EXPECT_NEAR(a.distance_m, 0.3 - p.link_radius_m - p.forearm_radius_m, 1e-9);
  EXPECT_NEAR(a.arm_point.y(), tool.y(), 1e-9);
  // Turning joint 1 at 1 rad/s moves every point of the arm across, neither toward nor
  // away from a forearm lying across beyond it; the tool (0.85 m from the base) fastest.
  const ArmProximity b = arm_proximity(arm, p, q, Eigen::Vector3d(1, 0, 0), h, false);
  EXPECT_NEAR(b.closest_speed_mps, 0.85, 1e-9);
  EXPECT_NEAR(b.toward_speed_mps, 0.0, 1e-9);
  EXPECT_NEAR(b.max_speed_mps, 0.85, 1e-9);
  // Joint 3 alone turning at 1 rad/s swings the tool (0.1 m out) across as well.
  EXPECT_NEAR(arm_proximity(arm, p, q, Eigen::Vector3d(0, 0, 1), h, false).max_speed_mps, 0.1, 1e-9);
}

// The monitor's closed-form closest points against the dense sampling, over seeded random
// arm states and forearms (some touching the arm, some far).
TEST(ArmProximity, AgreesWithDenseSamplingOverSeededRandomStates) {
  const ScaraParams arm;
  const SafetyParams p;
  std::mt19937_64 rng(4242);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI), rate(-1.5, 1.5),
      unit(-1.0, 1.0);
  double worst_toward = 0.0;
  int clear = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Eigen::Vector3d q(angle(rng), angle(rng), angle(rng));
    const Eigen::Vector3d qd(rate(rng), rate(rng), rate(rng));
    // A wrist near a random point of the arm, the elbow 0.27 m away, any direction.
    const auto j = planar_joints(arm, q);
    const int link = trial % 3;
    const double t = 0.5 * (1.0 + unit(rng));
    const Eigen::Vector3d on_arm = j[link] + t * (j[link + 1] - j[link]);
    const Eigen::Vector3d wrist =
        on_arm + 0.3 * Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
    const Eigen::Vector3d elbow =
        wrist + 0.27 * Eigen::Vector3d(unit(rng), unit(rng), unit(rng)).normalized();
    const HumanPose h{wrist, elbow};
    const bool holding = trial % 4 == 0;
    const ArmProximity x = arm_proximity(arm, p, q, qd, h, holding);
    const Sampled ref = sampled(arm, p, q, qd, h, holding);
    const double spacing =
        0.5 * (arm.link_length.maxCoeff() / kLinkSamples + 0.27 / (kForearmSamples - 1));
    ASSERT_GE(x.distance_m, ref.distance_m - 1e-9) << "trial " << trial;
    ASSERT_LE(x.distance_m, ref.distance_m + 2.0 * spacing + 1e-9) << "trial " << trial;
    ASSERT_NEAR(x.max_speed_mps, ref.max_speed_mps, 1e-5) << "trial " << trial;
    // The monitor takes 9 points a link (the reference 65): they agree on the approach
    // speed while the arm is clear of the forearm. Within a few cm (or overlapping) the
    // direction to the forearm turns fast along a link and 9 points see less of it.
    if (x.distance_m > 0.02) {
      const double diff = std::abs(x.toward_speed_mps - ref.toward_mps);
      worst_toward = std::max(worst_toward, diff);
      ASSERT_NEAR(x.toward_speed_mps, ref.toward_mps, 0.02 * ref.max_speed_mps + 1e-6)
          << "trial " << trial;
      ++clear;
    }
  }
  EXPECT_GT(clear, 1000);
  RecordProperty("worst_toward_difference_mps", std::to_string(worst_toward));
}

// The arm with its executor and a hand the monitor sees.
struct Arm {
  explicit Arm(double cruise_mps) {
    ExecutorParams e;
    e.cruise_speed_mps = cruise_mps;
    e.min_motion_s = 0.3;
    dut = std::make_unique<RobotTaskExecutor>(world, controller, e, layout);
  }
  ScaraParams arm;
  CellLayout layout;
  ScaraWorld world{arm};
  TaskSpaceController controller{arm, ControllerParams{}};
  std::unique_ptr<RobotTaskExecutor> dut;
};

struct RefillRun {
  double max_toward_inside = 0.0;  // fastest approach toward the hand within S_p [m/s]
  double max_speed = 0.0;          // fastest point of the arm [m/s]
  ExecStatus status = ExecStatus::kIdle;
};

// Runs a refill (Storage → WS1) with the hand at `h` seen (or no worker in the cell).
RefillRun refill(double cruise_mps, const HumanPose& h, bool seen) {
  Arm a(cruise_mps);
  a.dut->start(Task::kRefillBlocks);
  const SafetyParams& sp = a.dut->params().safety;
  RefillRun r;
  for (int k = 0; k < 40000 && a.dut->busy(); ++k) {
    a.dut->step(seen ? &h : nullptr, seen);
    if (k % 4 != 0) continue;
    const bool holding = a.world.held_object() >= 0;
    const Sampled x = sampled(a.arm, sp, a.world.q(), a.world.qd(), h, holding);
    r.max_speed = std::max(r.max_speed, x.max_speed_mps);
    if (x.distance_m < sp.protective_distance_m(x.max_speed_mps, kDt)) {
      r.max_toward_inside = std::max(r.max_toward_inside, x.toward_mps);
    }
  }
  r.status = a.dut->progress().status;
  return r;
}

TEST(SpeedSeparationMonitor, NearTheHandTheArmApproachesItNoFasterThanThePflLimit) {
  const double v_pfl = SafetyParams{}.pfl_speed_limit_mps(ScaraParams{});
  // A hand beside WS1, where the refill puts its blocks: within S_p all the way.
  const HumanPose h = forearm_at({-0.45, 0.02, 0.93});
  // A fast arm (1.2 m/s cruise) would come at the hand at well over the limit...
  const RefillRun free = refill(1.2, h, false);
  EXPECT_GT(free.max_toward_inside, 1.3 * v_pfl);
  // ...the monitor holds it under the limit and the task still gets done.
  const RefillRun held = refill(1.2, h, true);
  EXPECT_LE(held.max_toward_inside, v_pfl);
  EXPECT_GT(held.max_toward_inside, 0.5 * v_pfl);  // it does approach, just not faster
  EXPECT_EQ(held.status, ExecStatus::kDone);
  // The default arm (0.35 m/s cruise) is under the limit without slowing down.
  EXPECT_LE(refill(0.35, h, true).max_toward_inside, v_pfl);
}

// T_s: once the reference freezes the arm stops within stopping_time_s, and no point
// travels farther than v_r T_s (the stopping distance S_s in S_p).
TEST(SpeedSeparationMonitor, AProtectiveStopStopsTheArmWithinTsAndSs) {
  for (double cruise : {0.35, 1.2}) {
    Arm a(cruise);
    const SafetyParams& sp = a.dut->params().safety;
    a.dut->start(Task::kRefillBlocks);
    const HumanPose far{{0.0, -1.4, 1.0}, {0.0, -1.4, 1.0}};
    double v0 = 0.0;
    for (int k = 0; k < 20000 && a.dut->busy(); ++k) {  // until the tool is at its fastest
      a.dut->step(nullptr, false);
      const double v =
          sampled(a.arm, sp, a.world.q(), a.world.qd(), far, false).max_speed_mps;
      if (v < v0 && v0 > 0.5 * cruise) break;
      v0 = std::max(v0, v);
    }
    const auto start = planar_joints(a.arm, a.world.q());
    int steps = 0;
    double travelled = 0.0;
    for (; steps < 2000; ++steps) {
      a.dut->step(nullptr, true);  // worker present but unseen
      const auto now = planar_joints(a.arm, a.world.q());
      for (int i = 1; i <= 3; ++i) {
        travelled = std::max(travelled, (now[i] - start[i]).norm());
      }
      const Sampled now_s = sampled(a.arm, sp, a.world.q(), a.world.qd(), far, false);
      if (now_s.max_speed_mps < 0.01) break;
    }
    EXPECT_LE(steps * kDt, sp.stopping_time_s) << "cruise " << cruise;
    EXPECT_LE(travelled, v0 * sp.stopping_time_s) << "cruise " << cruise << " v0 " << v0;
    EXPECT_EQ(a.dut->monitor().speed_scale(), 0.0);
  }
}

// The hand in Bullet: the arm's tool pressed into a still hand by the PD law
// (paper 001 eq. (2)) settles where K_P (y_r − y) equals the hand's spring force k x, with
// x the tool's depth in the hand: F = K_P e / (1 + K_P / k) for a reference e beyond the
// hand's surface.
TEST(HumanBodies, QuasiStaticPushIsTheSeriesSpringOfTheControllerAndTheHand) {
  const ScaraParams arm;
  ScaraWorld world(arm);
  TaskSpaceController ctrl(arm, ControllerParams{});
  HumanBodyParams hb;
  hb.max_push_n = 2000.0;  // a braced hand: its drive holds it still against the arm
  world.add_human(hb);
  const Eigen::Vector3d y0 = world.y();  // home: tool at (0, 0.9), pointing +y
  const double z = arm.base_position.z();
  // The hand 1 mm beyond the link's end face, its forearm running away from the arm.
  const Eigen::Vector3d wrist(y0.x(), y0.y() + hb.hand_radius_m + 0.001, z);
  world.move_human(wrist + Eigen::Vector3d(0.0, 0.27, 0.0), wrist, true);
  const double e = 0.019;  // reference 2 cm past the tool, 1.9 cm past the hand's surface
  ctrl.set_reference(y0 + Eigen::Vector3d(0.0, 0.001 + e, 0.0));
  for (int k = 0; k < 3000; ++k) ctrl.step(world, 1.0);
  const double k_p = ControllerParams{}.k_p(1, 1);
  const double expected = k_p * e / (1.0 + k_p / hb.stiffness_n_per_m);  // 37.0 N
  EXPECT_NEAR(world.human_contact_force(), expected, 0.05 * expected);
  EXPECT_THROW(world.add_human(hb), InputError);
  EXPECT_THROW(world.move_human(wrist, Eigen::Vector3d(NAN, 0, 0)), InputError);
}

// The forearm pressed across the link's end face with its drive saturated (target 15 cm
// inside the link; the arm yields about 6 cm against its controller), the contact `off`
// from the forearm's middle: the steady force [N].
double forearm_press_n(double off) {
  const ScaraParams arm;
  ScaraWorld world(arm);
  TaskSpaceController ctrl(arm, ControllerParams{});
  const HumanBodyParams hb;
  world.add_human(hb);
  const Eigen::Vector3d y0 = world.y();  // home: tool at (0, 0.9), the end face at y = 0.9
  const double z = arm.base_position.z(), half = 0.5 * hb.forearm_length_m;
  const double y = y0.y() + hb.forearm_radius_m + 0.001;
  const Eigen::Vector3d mid(y0.x() + off, y, z), along(half, 0.0, 0.0);
  world.move_human(mid - along, mid + along, true);
  ctrl.set_reference(y0);
  const Eigen::Vector3d in(0.0, -0.15, 0.0);
  double sum = 0.0;
  for (int k = 0; k < 2000; ++k) {
    world.move_human(mid - along + in, mid + along + in);
    ctrl.step(world, 1.0);
    if (k >= 1800) sum += world.human_contact_force();
  }
  return sum / 200.0;
}

// The drive clamps the forearm's linear and angular changes separately; a rod model said an
// off-centre contact could need 1.5x the linear share (about 194 N for the limb). Measured:
// 138.9, 138.4 and 137.8 N, the limb's 140 N cap.
TEST(HumanBodies, AForearmPressingOffItsMiddleStaysWithinTheQuasiStaticLimit) {
  for (double off : {0.0, 0.045, 0.09}) {  // at the middle, L/6 and L/3 from it
    const double f = forearm_press_n(off);
    std::printf("forearm press %.3f m off its middle: %.1f N\n", off, f);
    EXPECT_GT(f, 50.0) << off;  // it does press
    EXPECT_LE(f, HumanBodyParams{}.max_push_n) << off;
  }
}

// A hand in the arm's way: the uncapped fast arm hits it above the hand's transient
// limit (the measurement is real); under the monitor the contact stays within it.
double peak_force_into_hand(double cruise_mps, bool monitored) {
  Arm a(cruise_mps);
  a.world.add_human(HumanBodyParams{});
  // A forearm hanging into the arm plane on the carry from Storage to WS1.
  const HumanPose h{{-0.25, 0.62, 0.95}, {-0.25, 0.50, 1.18}};
  a.world.move_human(h.elbow, h.wrist, true);
  a.dut->start(Task::kRefillBlocks);
  double peak = 0.0;
  for (int k = 0; k < 20000 && a.dut->busy(); ++k) {
    a.dut->step(monitored ? &h : nullptr, monitored);
    peak = std::max(peak, a.world.human_contact_force());
  }
  return peak;
}

TEST(HumanBodies, AContactUnderTheMonitorStaysWithinTheHandsLimits) {
  const SafetyParams sp;
  // The driven forearm recoils (2 kg, Annex A), so it takes the fastest cruise to exceed.
  const double free = peak_force_into_hand(2.0, false);
  std::printf("unmonitored 2.0 m/s arm into the forearm: %.0f N\n", free);
  EXPECT_GT(free, sp.hand_transient_force_n);
  const double held = peak_force_into_hand(1.2, true);
  EXPECT_LE(held, sp.hand_transient_force_n);
}


// A hand moving at `v` [m/s] into the last link of an arm standing in a protective stop
// (the worker unseen): from under it (`up`: the SCARA cannot give way vertically) or from
// its side at its height (the arm is shoved). It goes on 3 cm past touching, presses for
// 0.4 s, then is drawn back the way it came at 0.5 m/s.
struct Strike {
  double peak_n = 0.0;     // largest contact force [N]
  double pressed_n = 0.0;  // mean contact force over the last 0.1 s of pressing [N]
  double toward = 0.0;     // fastest approach of the arm toward the hand from the contact on [m/s]
  double v_pfl = 0.0;
};

Strike strike_a_stopped_arm(bool up, double v) {
  Arm a(0.35);
  HumanBodyParams hb;
  a.world.add_human(hb);
  const SafetyParams& sp = a.dut->params().safety;
  Strike out;
  out.v_pfl = sp.pfl_speed_limit_mps(a.arm);
  a.dut->start(Task::kRefillBlocks);  // a carry to WS1 that the stop holds at home
  for (int k = 0; k < 50; ++k) a.dut->step(nullptr, true);  // unseen: a protective stop
  EXPECT_EQ(a.dut->monitor().speed_scale(), 0.0);
  const Joints j = planar_joints(a.arm, a.world.q());
  const Eigen::Vector3d mid = 0.5 * (j[2] + j[3]);
  const Eigen::Vector3d across = Eigen::Vector3d::UnitZ().cross(j[3] - j[2]).normalized();
  const Eigen::Vector3d dir = up ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d(-across);
  const double gap = (up ? 0.5 * a.arm.link_height : 0.5 * a.arm.link_width) + hb.hand_radius_m;
  Eigen::Vector3d wrist = mid - (gap + 0.02) * dir;  // 2 cm from touching
  const Eigen::Vector3d down(0.0, 0.0, -hb.forearm_length_m);
  a.world.move_human(wrist + down, wrist, true);
  const int go = static_cast<int>(0.05 / v / kDt), back = static_cast<int>(0.05 / 0.5 / kDt);
  bool touched = false;
  for (int k = 0; k < go + 400 + back + 300; ++k) {
    if (k < go) wrist += kDt * v * dir;
    if (k >= go + 400 && k < go + 400 + back) wrist -= kDt * 0.5 * dir;
    a.world.move_human(wrist + down, wrist);
    a.dut->step(nullptr, true);
    const double f = a.world.human_contact_force();
    out.peak_n = std::max(out.peak_n, f);
    if (k >= go + 300 && k < go + 400) out.pressed_n += f / 100.0;
    touched = touched || f > 0.0;
    if (touched) {
      const HumanPose h{wrist + down, wrist};
      out.toward = std::max(
          out.toward, sampled(a.arm, sp, a.world.q(), a.world.qd(), h, false).toward_mps);
    }
  }
  EXPECT_TRUE(touched);
  return out;
}

TEST(HumanBodies, AHandStrikingAStoppedArmIsStoppedByItAndTheArmYieldsWithoutSpringingBack) {
  const HumanBodyParams hb;
  const SafetyParams sp;
  for (const auto& [up, v] : {std::pair{true, 1.0}, std::pair{true, 1.8}, std::pair{false, 1.0}}) {
    SCOPED_TRACE(std::string(up ? "from under" : "from the side") + " at " + std::to_string(v));
    const Strike s = strike_a_stopped_arm(up, v);
    std::printf("strike %s at %.1f m/s: peak %.0f N, pressed %.0f N, toward %.3f m/s\n",
                up ? "from under" : "from the side", v, s.peak_n, s.pressed_n, s.toward);
    // Against a link that cannot rise, hand and forearm bear their drive's push; a link
    // shoved sideways gives way (the reference follows it), so the push is less.
    if (up) {
      EXPECT_NEAR(s.pressed_n, hb.max_push_n, 0.1 * hb.max_push_n);
    }
    EXPECT_LE(s.pressed_n, sp.hand_quasi_static_force_n * 1.05);
    // The impact: at most the limb's mass (hand and forearm) on the contact spring,
    // pushed by its drive, F = F0 + sqrt(F0² + m k v²); a kinematic hand gave kilonewtons.
    const double f0 = hb.max_push_n, m = hb.hand_mass_kg + hb.forearm_mass_kg;
    const double bound = f0 + std::sqrt(f0 * f0 + m * hb.stiffness_n_per_m * v * v);
    EXPECT_LE(s.peak_n, 1.1 * bound);
    // The arm is never sprung back toward the hand, also not as the hand draws back: the
    // reference followed the shoved arm (a frozen reference sprang it back at 0.2 m/s).
    EXPECT_LE(s.toward, 0.1 * s.v_pfl);
  }
}

// The drive moves hand and forearm at most at F/m (140 N on 2.6 kg, 54 m/s²). Seen: a
// hand left 0.5–1 m behind its wrist (frozen while the arm idled) chased it at full push,
// could not brake, overshot by 0.4 m and struck the arm. Time-optimal pursuit arrives in
// 2 sqrt(d / a) and stops there.
TEST(HumanBodies, AHandFarFromItsWristReachesItWithoutOvershoot) {
  const ScaraParams arm;
  ScaraWorld world(arm);
  const HumanBodyParams hb;
  world.add_human(hb);
  world.set_fast_path(false);  // the drive, not a placement, moves the hand
  const Eigen::Vector3d from(-0.6, 0.3, 1.5), to(-0.1, 0.3, 1.5), up(0.0, 0.0, 0.27);
  const Eigen::Vector3d along = (to - from).normalized();
  world.move_human(from + up, from, true);
  double overshoot = -1.0, arrived_s = -1.0, fastest = 0.0;
  Eigen::Vector3d last = from;
  for (int k = 1; k <= 1000; ++k) {
    world.move_human(to + up, to);
    world.step(1);
    const Eigen::Vector3d p = world.hand_position();
    overshoot = std::max(overshoot, (p - to).dot(along));
    fastest = std::max(fastest, (p - last).norm() / kDt);
    last = p;
    if (arrived_s < 0.0 && (p - to).norm() < 0.01) arrived_s = k * kDt;
  }
  // Bang-bang at a = F / m, but no faster than a hand: 0.5 m would peak at 5.2 m/s.
  const double a = hb.max_push_n / (hb.hand_mass_kg + hb.forearm_mass_kg);
  const double d = (to - from).norm(), v = hb.max_speed_mps;
  EXPECT_LE(fastest, v * 1.001);
  EXPECT_LE(overshoot, 0.01);
  EXPECT_GT(arrived_s, 0.0);
  EXPECT_LE(arrived_s, 1.1 * (d / v + v / a));  // accelerate, cruise at v, brake
  EXPECT_LT((world.hand_position() - to).norm(), 0.002);
}

// While the arm idles the controller skips its physics steps; the worker's hand goes on
// moving: where it cannot touch the arm it is where the worker puts it, and reaching into
// the idle arm it meets a link (the physics runs again).
TEST(HumanBodies, AnIdleArmNeitherFreezesTheHandNorLetsItThrough) {
  const ScaraParams arm;
  ScaraWorld world(arm);
  TaskSpaceController ctrl(arm, ControllerParams{});
  const HumanBodyParams hb;
  world.add_human(hb);
  const Eigen::Vector3d up(0.0, 0.0, 0.27);
  Eigen::Vector3d wrist(-0.6, 0.2, 1.4);  // far above the arm at home
  world.move_human(wrist + up, wrist, true);
  for (int k = 0; k < 500; ++k) {
    wrist.x() += kDt * 1.0;  // 0.5 m at 1 m/s
    world.move_human(wrist + up, wrist);
    ctrl.step(world, 1.0);
  }
  EXPECT_GT(ctrl.skipped_steps(), 400);  // still idling
  EXPECT_LT((world.hand_position() - wrist).norm(), 0.001);
  // Down onto the last link (tool at (0, 0.9), the link ~0.11 m above the base plane).
  const Eigen::Vector3d y = world.y();
  const double top = arm.base_position.z() + 0.5 * arm.link_height;
  wrist = Eigen::Vector3d(y.x(), y.y() - 0.1, top + hb.hand_radius_m + 0.1);
  world.move_human(wrist + up, wrist, true);
  const int64_t skipped = ctrl.skipped_steps();
  double peak = 0.0;
  for (int k = 0; k < 400; ++k) {
    if (k < 200) wrist.z() -= kDt * 1.0;  // 0.2 m down at 1 m/s: 0.1 m into the link
    world.move_human(wrist + up, wrist);
    ctrl.step(world, 1.0);
    peak = std::max(peak, world.human_contact_force());
  }
  EXPECT_GT(peak, 0.0);
  EXPECT_GE(world.hand_position().z(), top + 0.9 * hb.hand_radius_m);  // held on top
  EXPECT_LT(ctrl.skipped_steps() - skipped, 100);
}

// Property over seeded random hand paths at up to v_h (hand and forearm as the monitor
// sees them): while the arm moves, it is at least S_p from the hand or approaches it no
// faster than the PFL limit.
TEST(SpeedSeparationMonitor, SeparationOrPflHoldsOverSeededRandomHandPaths) {
  const int kTrials = 6;
  int inside = 0;
  for (int trial = 0; trial < kTrials; ++trial) {
    Arm a(trial % 2 == 0 ? 0.35 : 0.7);
    const SafetyParams& sp = a.dut->params().safety;
    const double v_pfl = sp.pfl_speed_limit_mps(a.arm);
    a.world.add_object(ObjectKind::kProduct7, a.layout.position(Station::kWs3).head<2>());
    a.world.add_object(ObjectKind::kProduct13, a.layout.position(Station::kWs4).head<2>());
    std::mt19937_64 rng(1000 + trial);
    std::uniform_real_distribution<double> ux(-0.6, 0.6), uy(-0.3, 0.9), uz(0.85, 1.05),
        speed(0.2, sp.human_speed_mps);
    Eigen::Vector3d wrist(0.0, -0.1, 0.9), goal(ux(rng), uy(rng), uz(rng));
    double v = speed(rng);
    const Task tasks[] = {Task::kRefillBlocks, Task::kRetrieveWs3, Task::kSupplyContainer,
                          Task::kRetrieveWs4};
    int next_task = 0;
    for (int k = 0; k < 30000; ++k) {
      if (!a.dut->busy() && next_task < 4) a.dut->start(tasks[next_task++]);
      const Eigen::Vector3d to_goal = goal - wrist;
      if (to_goal.norm() <= v * kDt) {
        wrist = goal;
        goal = Eigen::Vector3d(ux(rng), uy(rng), uz(rng));
        v = speed(rng);
      } else {
        wrist += to_goal.normalized() * v * kDt;
      }
      const HumanPose h = forearm_at(wrist);
      a.dut->step(&h, true);
      if (k % 5 != 0) continue;
      const bool holding = a.world.held_object() >= 0;
      const Sampled x = sampled(a.arm, sp, a.world.q(), a.world.qd(), h, holding);
      if (x.max_speed_mps < 0.01) continue;
      if (x.distance_m >= sp.protective_distance_m(x.max_speed_mps, kDt)) continue;
      ++inside;
      ASSERT_LE(x.toward_mps, v_pfl)
          << "trial " << trial << " step " << k << " separation " << x.distance_m;
    }
  }
  EXPECT_GT(inside, 200);  // the arm does move inside S_p, near the hand
}

}  // namespace
}  // namespace hrc::robot
