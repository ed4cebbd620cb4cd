// Peg into corner (paper 001 §V.B–D): the controller (2) on the task's arm, the contact
// wrench against K_P (y − y_r) at rest in the corner, the goal, the state
// representations and the contact categoriser, and learning on the reduced and
// categorised states.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <random>
#include <set>

#include "common/error.h"
#include "robot/kinematics.h"
#include "space/cognitive_env.h"
#include "space/cognitive_learning.h"
#include "space/cognitive_state.h"

namespace hrc::space {
namespace {

// Distance from point p to segment ab in the plane [m].
double segment_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                        const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (a + t * ab - p).norm();
}

TEST(PegInCorner, ContactPoseTouchesBothWallsByHand) {
  PegInCorner dut;
  const PegInCornerParams& p = dut.params();
  // α = 45°: the end face's corners sit w/2 (sin α, −cos α) and w/2 (−sin α, cos α) from
  // the tool point, 0.03 · 0.7071 = 0.02121 m in x and in y.
  const double off = 0.5 * p.arm.link_width * std::sqrt(0.5);
  EXPECT_NEAR(dut.contact_pose().x(), dut.corner().x() - off, 1e-12);
  EXPECT_NEAR(dut.contact_pose().y(), dut.corner().y() - off, 1e-12);
  EXPECT_NEAR(dut.wall_gaps(dut.contact_pose()).norm(), 0.0, 1e-12);
  // One reference step back in x opens gap_x by Δx.
  const Eigen::Vector3d back = dut.cell_reference(Eigen::Vector3i(-1, 0, 0));
  EXPECT_NEAR(dut.wall_gaps(back)(0), p.step_xy_m, 1e-12);
  EXPECT_NEAR(dut.wall_gaps(back)(1), 0.0, 1e-12);
  EXPECT_EQ(dut.goal_cell(), Eigen::Vector3i(2, 2, 0));  // 20 N = 2000 N/m · 2 · 5 mm
}

TEST(PegInCorner, ControllerDrivesTheArmToEveryFreeCell) {
  PegInCorner dut;
  const PegInCornerParams& p = dut.params();
  for (const Eigen::Vector3i& start : dut.start_cells()) {
    if (start(0) != -p.free_cells || start(1) != -p.free_cells) continue;
    dut.reset(start);
    // Walk the reference towards the contact along x, y and α: 3 steps each.
    const int actions[] = {0, 2, start(2) < 0 ? 4 : 5};
    Eigen::Vector3i cell = start;
    for (int a : actions) {
      for (int n = 0; n < 3; ++n) {
        const PegState s = dut.step(a, p.settled_sampling_s);
        cell = dut.next_cell(cell, a);
        const Eigen::Vector3d target = dut.cell_reference(cell);
        EXPECT_LT((s.head<2>() - target.head<2>()).norm(), 5e-4) << start.transpose();
        EXPECT_LT(std::abs(s(kAlpha) - target(2)), 0.01) << start.transpose();
        EXPECT_LT(s.segment<3>(kXd).norm(), 0.01) << "not settled within the sampling time";
        EXPECT_LT(s.segment<3>(kFx).norm(), 1e-9) << "free space has no contact";
      }
    }
    EXPECT_EQ(dut.cell(), cell);
    // Links 1 and 2 stay clear of both walls (only the component may touch them).
    const auto pts = robot::joint_points(p.arm, dut.world().q());
    for (int link = 0; link < 2; ++link) {
      const Eigen::Vector2d a = pts[link].head<2>(), b = pts[link + 1].head<2>();
      const double wall_x = dut.corner().x(), wall_y = dut.corner().y();
      EXPECT_LT(std::max(a.x(), b.x()) + 0.5 * p.arm.link_width, wall_x - 0.01);
      EXPECT_LT(std::max(a.y(), b.y()) + 0.5 * p.arm.link_width, wall_y - 0.01);
      (void)segment_distance;
    }
  }
}

// Pressed into the corner at rest, τ = −Jᵀ K_P (y − y_r) balances the walls' wrench:
// w = K_P (y − y_r) (paper 001 §V.B eq. (2)), a known answer of the contact physics.
TEST(PegInCorner, CornerPressWrenchEqualsStiffnessTimesError) {
  for (const Eigen::Vector3i& press :
       {Eigen::Vector3i(2, 2, 0), Eigen::Vector3i(3, 1, 0), Eigen::Vector3i(1, 0, 0),
        Eigen::Vector3i(0, 3, 0), Eigen::Vector3i(2, 2, 1)}) {
    PegInCorner dut;
    const PegInCornerParams& p = dut.params();
    dut.reset(Eigen::Vector3i(-3, -3, press(2)));
    PegState s;
    for (int i = -3; i < press(0); ++i) s = dut.step(0, p.settled_sampling_s);
    for (int j = -3; j < press(1); ++j) s = dut.step(2, p.settled_sampling_s);
    ASSERT_EQ(dut.cell(), press);
    s = dut.hold(0.5);
    const Eigen::Vector3d expected = p.gains.k_p * (s.head<3>() - dut.controller().y_ref());
    const Eigen::Vector3d measured = s.segment<3>(kFx);
    EXPECT_LT(s.segment<3>(kXd).norm(), 2e-3) << press.transpose();
    for (int k = 0; k < 2; ++k) {
      EXPECT_NEAR(measured(k), expected(k), 0.02 * std::abs(expected(k)) + 0.2)
          << press.transpose() << " axis " << k;
      // …and at the target α the push is K_P times the cells past the contact.
      if (press(2) == 0) {
        EXPECT_NEAR(measured(k), -p.gains.k_p(k, k) * press(k) * p.step_xy_m, 1.5)
            << press.transpose() << " axis " << k;
      }
    }
    EXPECT_NEAR(measured(2), expected(2), 0.02 * std::abs(expected(2)) + 0.02)
        << press.transpose();
  }
}

TEST(PegInCorner, GoalIsReachedOnlyAtTheGoalCell) {
  PegInCorner dut;
  const PegInCornerParams& p = dut.params();
  dut.reset(Eigen::Vector3i(-3, -3, 0));
  PegState s;
  for (int n = 0; n < 5; ++n) {
    s = dut.step(0, p.settled_sampling_s);
    EXPECT_FALSE(dut.at_goal(s)) << "x pressed, y free";
  }
  for (int n = 0; n < 4; ++n) s = dut.step(2, p.settled_sampling_s);
  EXPECT_FALSE(dut.at_goal(s)) << "one cell short in y";
  s = dut.step(2, p.settled_sampling_s);
  EXPECT_EQ(dut.cell(), Eigen::Vector3i(2, 2, 0));
  EXPECT_TRUE(dut.at_goal(s)) << s.transpose();
  s = dut.step(4, p.settled_sampling_s);
  EXPECT_FALSE(dut.at_goal(s)) << "turned 5° off the target direction";
}

TEST(PegInCorner, BadInputThrows) {
  PegInCorner dut;
  EXPECT_THROW(dut.step(6, 0.1), InputError);
  EXPECT_THROW(dut.step(0, 0.0), InputError);
  EXPECT_THROW(dut.reset(Eigen::Vector3i(1, 1, 0)), InputError);  // in contact
  EXPECT_THROW(dut.cell_reference(Eigen::Vector3i(9, 0, 0)), InputError);
  PegInCornerParams p;
  p.corner_offset = Eigen::Vector2d(1.0, 1.0);
  EXPECT_THROW(PegInCorner{p}, ModelError);
  p = PegInCornerParams{};
  p.target_force_n = 100.0;
  EXPECT_THROW(p.validate(), ModelError);
}

// --- state representations ---------------------------------------------------------

TEST(StateEncoder, BinsAndSizesByHand) {
  PegInCorner env;
  VariableBins b{0.0, 0.5, 4};
  EXPECT_EQ(b.bin(-1.0), 0);
  EXPECT_EQ(b.bin(0.49), 0);
  EXPECT_EQ(b.bin(0.5), 1);
  EXPECT_EQ(b.bin(1.9), 3);
  EXPECT_EQ(b.bin(100.0), 3);
  EXPECT_EQ(b.bin(NAN), 0);
  const VariableBins force{5.0, -10.0, 5};  // pressing force counted from the wall
  EXPECT_EQ(force.bin(0.0), 0);
  EXPECT_EQ(force.bin(-20.0), 2);
  EXPECT_EQ(force.bin(-400.0), 4);
  // x, y: 5 free cells + contact + 2; α: 7; velocities, n_z: 3; forces: 5.
  EXPECT_EQ(StateEncoder::reduced(env).num_states(), 8 * 8 * 7 * 5 * 5);
  EXPECT_EQ(StateEncoder::full(env).num_states(), 8 * 8 * 7 * 27 * 5 * 5 * 3);
  EXPECT_EQ(StateEncoder::categorized(env).num_states(), 9 * 7 * 5 * 5);
  EXPECT_THROW(StateEncoder::from_variables(env, {}, 0.1, "none"), InputError);
  EXPECT_THROW(StateEncoder::from_variables(env, {0, 0}, 0.1, "twice"), InputError);
  EXPECT_THROW(StateEncoder::from_variables(env, {9}, 0.1, "unknown"), InputError);
}

TEST(StateEncoder, EncodingIsABijectionOnTheBinGrid) {
  PegInCorner env;
  const StateEncoder dut = StateEncoder::reduced(env);
  const auto bins = peg_state_bins(env);
  std::set<int> seen;
  std::mt19937_64 rng(7);
  for (int n = 0; n < 3000; ++n) {
    PegState s = PegState::Zero();
    Eigen::Matrix<int, kNumStateVariables, 1> idx = Eigen::Matrix<int, 9, 1>::Zero();
    for (int v : dut.variables()) {
      idx(v) = std::uniform_int_distribution<int>(0, bins[v].count - 1)(rng);
      s(v) = bins[v].lo + (idx(v) + 0.5) * bins[v].width;  // the bin's centre
    }
    const int code = dut.encode(s);
    ASSERT_GE(code, 0);
    ASSERT_LT(code, dut.num_states());
    int expected = 0;
    for (int v : dut.variables()) expected = expected * bins[v].count + idx(v);
    EXPECT_EQ(code, expected);
    seen.insert(code);
  }
  EXPECT_GT(seen.size(), 2000u);
}

TEST(ContactCategorizer, KnownContactStatesMapToTheirSubspaces) {
  PegInCorner env;
  const ContactCategorizer dut(env);
  const Eigen::Vector3d c = env.contact_pose();
  auto state = [&](double dx, double dy, double fx, double fy) {
    PegState s = PegState::Zero();
    s.head<3>() = c + Eigen::Vector3d(dx, dy, 0.0);
    s(kFx) = fx;
    s(kFy) = fy;
    return s;
  };
  EXPECT_EQ(dut.subspace(state(-0.02, -0.02, 0, 0)), 1);   // free
  EXPECT_EQ(dut.subspace(state(-0.02, 0.0, 0, 0)), 2);     // touching Y (upper wall)
  EXPECT_EQ(dut.subspace(state(0.0, -0.02, 0, 0)), 3);     // touching X
  EXPECT_EQ(dut.subspace(state(0.0, 0.0, 0, 0)), 4);       // touching both
  EXPECT_EQ(dut.subspace(state(-0.02, 0.0, 0, -20)), 5);   // pressing Y
  EXPECT_EQ(dut.subspace(state(0.0, -0.02, -20, 0)), 6);   // pressing X
  EXPECT_EQ(dut.subspace(state(0.0, 0.0, 0, -20)), 7);     // pressing Y, touching X
  EXPECT_EQ(dut.subspace(state(0.0, 0.0, -20, 0)), 8);     // pressing X, touching Y
  EXPECT_EQ(dut.subspace(state(0.0, 0.0, -20, -20)), 9);   // pressing both: the goal's
  EXPECT_EQ(dut.subspace(state(-0.0015, -0.0015, -4, -4)), 4) << "below the force threshold";
  // Every (cx, cy) pair has its own subspace.
  std::set<int> all;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      all.insert(subspace_of(static_cast<ContactClass>(a), static_cast<ContactClass>(b)));
  EXPECT_EQ(all.size(), 9u);
}

TEST(ContactCategorizer, SimulatedContactsFollowTheWalkIntoTheCorner) {
  // Walking +x from free space then +y: SS1 → SS3 → SS6 → SS8 → SS9.
  PegInCorner env;
  const ContactCategorizer dut(env);
  const double ts = env.params().settled_sampling_s;
  env.reset(Eigen::Vector3i(-2, -2, 0));
  std::vector<int> seen{dut.subspace(env.observe())};
  for (int n = 0; n < 4; ++n) seen.push_back(dut.subspace(env.step(0, ts)));
  for (int n = 0; n < 4; ++n) seen.push_back(dut.subspace(env.step(2, ts)));
  const std::vector<int> expected{1, 1, 3, 6, 6, 6, 8, 9, 9};
  EXPECT_EQ(seen, expected);
}

// --- learning ---------------------------------------------------------------------

TEST(CognitiveLearning, CategorizedLearningConvergesAndItsPolicyReachesTheGoal) {
  // A smaller grid than the CLI's (3 free cells, α within ±5°) keeps the test short.
  PegInCornerParams small;
  small.free_cells = 3;
  small.alpha_cells = 1;
  PegInCorner env(small);
  const StateEncoder enc = StateEncoder::categorized(env);
  CognitiveLearningParams p;
  p.seed = 3;
  p.max_seconds = 120.0;
  const CognitiveLearningResult r = learn_peg_in_corner(env, enc, p);
  EXPECT_TRUE(r.converged) << r.stop_reason << " after " << r.episodes << " episodes";
  EXPECT_GT(r.steps, r.episodes);
  // The subspaces are entered in the order of Fig. 10: the goal's SS9 from SS7/SS8.
  EXPECT_GT(r.subspace_transitions(7, 8) + r.subspace_transitions(6, 8), 0);
  for (const auto& start : env.start_cells()) {
    const Rollout roll = greedy_rollout(env, enc, r.q, start, 60, false);
    EXPECT_TRUE(roll.reached_goal) << start.transpose();
    EXPECT_EQ(roll.subspaces.front(), 1);
    EXPECT_EQ(roll.subspaces.back(), 9);
  }
}

TEST(CognitiveLearning, SameSeedSameRun) {
  PegInCorner a, b;
  CognitiveLearningParams p;
  p.max_episodes = 4;
  p.max_steps_per_episode = 25;
  p.seed = 11;
  const auto ra = learn_peg_in_corner(a, StateEncoder::reduced(a), p);
  const auto rb = learn_peg_in_corner(b, StateEncoder::reduced(b), p);
  EXPECT_EQ(ra.steps, rb.steps);
  EXPECT_EQ(ra.q, rb.q);
  EXPECT_EQ(ra.stop_reason, "episode budget");
}

TEST(CognitiveLearning, BudgetStopsAndSaysSo) {
  PegInCorner env;
  CognitiveLearningParams p;
  p.max_seconds = 0.5;
  const auto r = learn_peg_in_corner(env, StateEncoder::full(env), p);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.stop_reason, "time budget");
  EXPECT_LT(r.seconds, 3.0);
}

TEST(CognitiveLearning, ExperienceHasTheRequestedShape) {
  PegInCorner env;
  const Experience e = collect_experience(env, 3, 5, 0.05, 10.0, 1);
  EXPECT_EQ(e.state.rows(), 15);
  EXPECT_EQ(e.next_state.cols(), kNumStateVariables);
  // Consecutive rows chain: the next state of one step is the state of the next.
  EXPECT_EQ(e.state.row(1), e.next_state.row(0));
  EXPECT_THROW(collect_experience(env, 0, 5, 0.05, 10.0, 1), InputError);
}

}  // namespace
}  // namespace hrc::space
