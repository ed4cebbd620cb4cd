#include "learning/q_episodes.h"

#include <gtest/gtest.h>

#include "common/error.h"

namespace hrc::learning {
namespace {

// A 7 x 5 x 1 room with a wall across x = 3 open only at y = 4, the goal at (6, 0, 0).
LatticeEnvironment walled_room() {
  const std::array<int, 3> shape{7, 5, 1};
  std::vector<bool> blocked(35, false), goal(35, false);
  for (int y = 0; y < 4; ++y) blocked[(3 * 5 + y)] = true;
  goal[6 * 5 + 0] = true;
  return LatticeEnvironment(shape, blocked, goal, 10.0);
}

TEST(LatticeEnvironment, MovesStopAtWallsAndEdges) {
  LatticeEnvironment dut = walled_room();
  const int s = dut.state_of({2, 0, 0});
  EXPECT_EQ(dut.neighbour(s, 1), s);                      // +x into the wall
  EXPECT_EQ(dut.neighbour(s, 2), s);                      // −y off the lattice
  EXPECT_EQ(dut.neighbour(s, 3), dut.state_of({2, 1, 0}));
  EXPECT_EQ(dut.neighbour(s, 4), s);                      // −z: nz = 1
  dut.set_state(dut.state_of({5, 0, 0}));
  const StepResult r = dut.step(1);
  EXPECT_TRUE(r.done);
  EXPECT_DOUBLE_EQ(r.reward, 10.0);
  // By hand: from (0, 0) up to y = 4 (4), across to x = 4 (4), down to y = 0 (4), x to 6 (2).
  EXPECT_EQ(dut.distances_to_goal()[dut.state_of({0, 0, 0})], 14);
  EXPECT_EQ(dut.start_states().size(), 35u - 4u - 1u);
}

TEST(LatticeEnvironment, BlockedMovesStayAndCutOffPockets) {
  // 3 x 1 x 1, goal at x = 2; the move between x = 0 and x = 1 is blocked both ways.
  std::vector<bool> moves(18, false);
  moves[0 * 6 + 1] = moves[1 * 6 + 0] = true;
  LatticeEnvironment dut({3, 1, 1}, std::vector<bool>(3, false), {false, false, true}, 10.0,
                         moves);
  EXPECT_EQ(dut.neighbour(0, 1), 0);
  EXPECT_EQ(dut.neighbour(1, 0), 1);
  EXPECT_EQ(dut.neighbour(1, 1), 2);
  EXPECT_EQ(dut.distances_to_goal(), (std::vector<int>{-1, 1, 0}));
  EXPECT_EQ(dut.start_states(), (std::vector<int>{1}));  // x = 0 cannot reach the goal
  EXPECT_THROW(LatticeEnvironment({3, 1, 1}, std::vector<bool>(3, false), {false, false, true},
                                  10.0, std::vector<bool>(5)),
               InputError);
}

TEST(LatticeEnvironment, RejectsBadMasks) {
  EXPECT_THROW(LatticeEnvironment({2, 2, 1}, std::vector<bool>(3), std::vector<bool>(4)),
               InputError);
  EXPECT_THROW(LatticeEnvironment({2, 2, 1}, std::vector<bool>(4), std::vector<bool>(4)),
               InputError);  // no goal
}

void expect_shortest_paths(LatticeEnvironment& env, const QLearningParams& qp, uint64_t seed) {
  QLearning learner(env.num_states(), env.num_actions(), qp, seed);
  EpisodeRunnerParams params;
  const LearningRun run = run_q_learning(env, learner, params, seed);
  ASSERT_TRUE(run.converged) << run.to_string();
  EXPECT_TRUE(run.goal_from_all_starts());
  EXPECT_EQ(run.episodes, static_cast<int64_t>(run.episode_steps.size()));
  const std::vector<int> dist = env.distances_to_goal();
  for (const int s : env.start_states()) {
    const std::vector<int> path = greedy_path(env, learner.q_table(), s, env.num_states());
    EXPECT_EQ(static_cast<int>(path.size()) - 1, dist[s]) << "from state " << s;
  }
}

// Paper 001 §IV.B's α = 0.1, γ = 0.6, r = 10, with ε starting at 1 (every action tried
// early) and reduced by 0.998 per episode until deterministic. With ε starting at 0.1
// the greedy policy still does the task but keeps some first-found detours; with a decay
// of 0.995 about 1 seed in 50 keeps one (the walled room, seeds 1..300).
QLearningParams exploring() { return QLearningParams{0.1, 0.6, 1.0, 0.998, 0.0}; }

// Known answer: the learned greedy policy is a shortest path from every start.
TEST(QEpisodes, LearnsShortestPathsInAWalledRoom) {
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    LatticeEnvironment env = walled_room();
    expect_shortest_paths(env, exploring(), seed);
  }
}

TEST(QEpisodes, LearnsShortestPathsInACube) {
  std::vector<bool> blocked(27, false), goal(27, false);
  goal[0] = true;
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    LatticeEnvironment env({3, 3, 3}, blocked, goal);
    expect_shortest_paths(env, exploring(), seed);
  }
}

TEST(QEpisodes, PaperScheduleReachesTheGoalFromEveryStart) {
  LatticeEnvironment env = walled_room();
  QLearning learner(35, 6, QLearningParams{}, 4);
  const LearningRun run = run_q_learning(env, learner, EpisodeRunnerParams{}, 4);
  EXPECT_TRUE(run.converged);
  EXPECT_EQ(run.goal_from_starts, 30);
  // Converged only once ε ≤ 1e-3: 0.1 · 0.99^n ≤ 1e-3 needs n ≥ 459 episodes.
  EXPECT_GE(run.episodes, 459);
}

TEST(QEpisodes, SameSeedSameRun) {
  LatticeEnvironment env = walled_room();
  QLearning a(35, 6, QLearningParams{}, 5), b(35, 6, QLearningParams{}, 5);
  const LearningRun ra = run_q_learning(env, a, EpisodeRunnerParams{}, 9);
  const LearningRun rb = run_q_learning(env, b, EpisodeRunnerParams{}, 9);
  EXPECT_EQ(ra.steps, rb.steps);
  EXPECT_EQ(ra.episode_steps, rb.episode_steps);
  EXPECT_EQ(a.q_table().values(), b.q_table().values());
}

TEST(QEpisodes, GreedyCheckCountsStartsThatReachTheGoal) {
  LatticeEnvironment env = walled_room();
  QTable q(35, 6);  // all ties go to action 0 (−x): nothing reaches the goal at x = 6
  EXPECT_EQ(greedy_reaching_starts(env, q), 0);
  // Set "+x" greedy in row y = 0 right of the wall: (4,0) → (5,0) → goal.
  q.set_value(env.state_of({4, 0, 0}), 1, 1.0);
  q.set_value(env.state_of({5, 0, 0}), 1, 1.0);
  EXPECT_EQ(greedy_reaching_starts(env, q), 2);
}

TEST(QEpisodes, BudgetStopsWithoutConvergence) {
  LatticeEnvironment env = walled_room();
  QLearning learner(35, 6, QLearningParams{}, 1);
  EpisodeRunnerParams params;
  params.max_episodes = 3;
  const LearningRun run = run_q_learning(env, learner, params, 1);
  EXPECT_EQ(run.episodes, 3);
  EXPECT_FALSE(run.converged);
}

}  // namespace
}  // namespace hrc::learning
