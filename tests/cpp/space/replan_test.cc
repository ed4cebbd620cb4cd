#include "space/replan.h"

#include <gtest/gtest.h>

#include <cmath>

#include "common/error.h"

namespace hrc::space {
namespace {

int state_of(const ReplanScene& s, int ix, int iy, int it) {
  return (ix * s.shape[1] + iy) * s.shape[2] + it;
}

TEST(ReplanScene, PaperLattices) {
  EXPECT_EQ(make_scene(1, 0).num_states(), 729);
  EXPECT_EQ(make_scene(2, 0).num_states(), 3375);
  EXPECT_EQ(make_scene(3, 0).num_states(), 3375);
  const ReplanScene s = make_scene(2, 0);
  EXPECT_NEAR(s.spacing(0), 0.05, 1e-12);
  EXPECT_NEAR(s.spacing(2), 10.0 * M_PI / 180.0, 1e-12);
  EXPECT_THROW(make_scene(4, 0), InputError);
}

TEST(ReplanScene, MeasurementErrorHasTheRequestedMeanMagnitude) {
  double sum = 0.0;
  const int n = 400;
  for (int seed = 0; seed < n; ++seed) {
    const ReplanScene s = make_scene(1, seed);
    sum += (s.measured_node - s.true_node).head<2>().norm();
  }
  EXPECT_NEAR(sum / n, 0.002, 0.0002);  // paper 001 §III: 2 mm mean
}

// Without measurement error case 1's centre cell is the node pose itself: the component's
// tip meets the notch bottom, so it is the goal; one column over (0.02 m) the 0.02 m bar
// with 12 mm clearance penetrates a side wall by 8 mm; one row deeper it is pushed 0.02 m
// into the bottom. Both are blocked. The row before the notch is free.
TEST(ReplanTable, CaseOneGoalAndNotchWallsByHand) {
  const ReplanScene s = make_scene(1, 0, 0.0);
  const ReplanTable t = build_table(s);
  EXPECT_TRUE(t.goal[state_of(s, 4, 4, 4)]);
  EXPECT_TRUE(t.blocked[state_of(s, 5, 4, 4)]);
  EXPECT_TRUE(t.blocked[state_of(s, 3, 4, 4)]);
  EXPECT_TRUE(t.blocked[state_of(s, 4, 5, 4)]);
  EXPECT_FALSE(t.blocked[state_of(s, 4, 3, 4)]);
  EXPECT_FALSE(t.goal[state_of(s, 4, 3, 4)]);
  EXPECT_FALSE(t.blocked[state_of(s, 0, 0, 0)]);
  // Only the centre column and row fit; a few degrees of θ fit within the clearance.
  int goals = 0;
  for (int k = 0; k < s.num_states(); ++k) {
    if (!t.goal[k]) continue;
    ++goals;
    EXPECT_EQ(k / 81, 4);
    EXPECT_EQ((k / 9) % 9, 4);
  }
  EXPECT_GE(goals, 1);
}

// Case 2: the hand at (−0.05, 1.00) pointing +y puts link 3 across the diagonal element
// (centre (−0.06, 1.02), 12 mm half width at −35°: the link's axis x = −0.05 crosses the
// element's axis at y = 1.013, between the wrist (y = 0.90) and the tool).
TEST(ReplanTable, CaseTwoDiagonalElementBlocks) {
  const ReplanScene s = make_scene(2, 0);
  const ReplanTable t = build_table(s);
  EXPECT_FALSE(t.unreachable[state_of(s, 6, 7, 7)]);
  EXPECT_TRUE(t.blocked[state_of(s, 6, 7, 7)]);
  // The node at (0.15, 1.20, 90°) is cell (10, 11, 7).
  EXPECT_TRUE(t.goal[state_of(s, 10, 11, 7)]);
  // Corners beyond the arm's reach are unreachable.
  EXPECT_TRUE(t.unreachable[state_of(s, 0, 14, 0)]);
}

void expect_learned(int case_number) {
  const ReplanScene s = make_scene(case_number, 1);
  const ReplanResult r = run_replan(s, learning::QLearningParams{},
                                    learning::EpisodeRunnerParams{}, 1);
  ASSERT_TRUE(r.run.converged) << r.run.to_string();
  EXPECT_TRUE(r.run.goal_from_all_starts());
  ASSERT_GE(r.path.size(), 2u);
  EXPECT_TRUE(r.table.goal[r.path.back()]);
  for (const int state : r.path) EXPECT_FALSE(r.table.blocked[state]);
  // No shorter than the breadth-first distance; every step moves (no bumping).
  learning::LatticeEnvironment env(s.shape, r.table.blocked, r.table.goal, 10.0,
                                   r.table.blocked_moves);
  const int shortest = env.distances_to_goal()[r.path.front()];
  EXPECT_GE(static_cast<int>(r.path.size()) - 1, shortest);
  for (size_t k = 1; k < r.path.size(); ++k) EXPECT_NE(r.path[k], r.path[k - 1]);
}

TEST(Replan, CaseOneLearnsTheInsertion) { expect_learned(1); }
TEST(Replan, CaseTwoLearnsAroundTheDiagonal) { expect_learned(2); }
TEST(Replan, CaseThreeLearnsAroundObstacles) { expect_learned(3); }

TEST(Replan, SameSeedSameRun) {
  const ReplanScene s = make_scene(1, 4);
  const ReplanResult a = run_replan(s, {}, {}, 4), b = run_replan(s, {}, {}, 4);
  EXPECT_EQ(a.run.steps, b.run.steps);
  EXPECT_EQ(a.run.episodes, b.run.episodes);
  EXPECT_EQ(a.path, b.path);
}

void expect_executed(int case_number) {
  const ReplanScene s = make_scene(case_number, 2);
  const ReplanResult r = run_replan(s, {}, {}, 2);
  const Execution ex = execute_path(s, r.table, r.path);
  EXPECT_LT(ex.final_pose_error, 0.003);
  EXPECT_TRUE(ex.in_notch);
  ASSERT_FALSE(ex.samples.empty());
  EXPECT_EQ(ex.samples.back().waypoint, static_cast<int>(r.path.size()) - 1);
}

// The arm, driven by eq. (2) along the learned path in Bullet, ends with the component in
// the notch: nothing in the way stopped it.
TEST(Replan, ArmExecutesTheLearnedInsertion) { expect_executed(1); }
TEST(Replan, ArmExecutesTheLearnedMotionAroundObstacles) { expect_executed(3); }

TEST(Replan, PaperTable) {
  EXPECT_EQ(paper_table1(1).steps, 33666);
  EXPECT_EQ(paper_table1(2).episodes, 854);
  EXPECT_DOUBLE_EQ(paper_table1(3).seconds, 25.0);
}

}  // namespace
}  // namespace hrc::space
