// The episode loop's seeded results, pinned bit for bit: a faster loop must learn the same
// Q-table by the same actions. Two checks: against a plain restatement of the algorithm
// (paper 001 §IV.A, written here as loops without shortcuts), and against digests of full
// runs on a case-1-sized lattice recorded before the loop was tuned.

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "learning/q_episodes.h"
#include "learning/xoshiro.h"

namespace hrc::learning {
namespace {

// 9 x 9 x 9 (729 states, as re-planning case 1): a wall across x = 4 open only in the
// column y = 7, z = 2, a blocked pillar at (6, 2, ·), the goal at (8, 1, 5).
LatticeEnvironment case1_sized() {
  const std::array<int, 3> shape{9, 9, 9};
  std::vector<bool> blocked(729, false), goal(729, false);
  const auto at = [](int x, int y, int z) { return (x * 9 + y) * 9 + z; };
  for (int y = 0; y < 9; ++y)
    for (int z = 0; z < 9; ++z) blocked[at(4, y, z)] = !(y == 7 && z == 2);
  for (int z = 0; z < 9; ++z) blocked[at(6, 2, z)] = true;
  goal[at(8, 1, 5)] = true;
  return LatticeEnvironment(shape, blocked, goal, 10.0);
}

// FNV-1a over bytes: a digest of exact bit patterns.
uint64_t fnv1a(const void* data, size_t bytes, uint64_t h = 0xcbf29ce484222325ULL) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * 0x100000001b3ULL;
  return h;
}

uint64_t digest(const QTable& q) {
  return fnv1a(q.values().data(), sizeof(double) * q.values().size());
}

uint64_t digest(const std::vector<int64_t>& v) {
  return fnv1a(v.data(), sizeof(int64_t) * v.size());
}

// Q-learning as the paper states it, with the library's documented random stream: starts
// by env.reset on mt19937_64(run seed); per step one xoshiro256++ draw, explore iff its
// high 32 bits < ⌊ε · 2³²⌋, the candidate ⌊low32 · count / 2³²⌋-th (in index order) among
// all actions (explore) or the tied-best ones; Q ← Q + α (r + γ max Q(s′) − Q).
std::vector<double> reference_q(LatticeEnvironment& env, const QLearningParams& p,
                                uint64_t learner_seed, uint64_t run_seed, int episodes,
                                std::vector<int64_t>* episode_steps) {
  const int n = env.num_states();
  std::vector<double> q(static_cast<size_t>(n) * 6, 0.0);
  Xoshiro256pp draws(learner_seed);
  std::mt19937_64 starts(run_seed);
  for (int e = 0; e < episodes; ++e) {
    const double eps = std::max(p.epsilon_min, p.epsilon_initial * std::pow(p.epsilon_decay, e));
    const auto explore_below = static_cast<uint64_t>(std::ldexp(eps, 32));
    int s = env.reset(starts);
    int64_t steps = 0;
    for (bool done = false; !done; ++steps) {
      const double* row = &q[static_cast<size_t>(s) * 6];
      const uint64_t draw = draws();
      const bool explore = (draw >> 32) < explore_below;
      double best = row[0];
      for (int a = 1; a < 6; ++a) best = std::max(best, row[a]);
      std::vector<int> candidates;
      for (int a = 0; a < 6; ++a) {
        if (explore || row[a] == best) candidates.push_back(a);
      }
      const uint64_t pick = ((draw & 0xffffffffULL) * candidates.size()) >> 32;
      const int a = candidates[pick];
      const int next = env.neighbour(s, a);
      done = env.goal(next);
      double next_best = q[static_cast<size_t>(next) * 6];
      for (int b = 1; b < 6; ++b) next_best = std::max(next_best, q[next * 6 + b]);
      const double target = done ? 10.0 : p.gamma * next_best;
      double& v = q[static_cast<size_t>(s) * 6 + a];
      v = v + p.alpha * (target + 0.0 - v);
      s = next;
    }
    episode_steps->push_back(steps);
  }
  return q;
}

TEST(QEpisodesPinned, MatchesThePlainAlgorithmBitForBit) {
  LatticeEnvironment env = case1_sized();
  for (const uint64_t seed : {1u, 2u, 3u}) {
    QLearning learner(729, 6, QLearningParams{}, seed);
    EpisodeRunnerParams params;
    params.max_episodes = 600;
    params.stop_on_convergence = false;
    const LearningRun run = run_q_learning(env, learner, params, seed + 100);
    std::vector<int64_t> ref_steps;
    const std::vector<double> ref =
        reference_q(env, QLearningParams{}, seed, seed + 100, 600, &ref_steps);
    EXPECT_EQ(run.episode_steps, ref_steps) << "seed " << seed;
    ASSERT_EQ(learner.q_table().values().size(), static_cast<Eigen::Index>(ref.size()));
    EXPECT_EQ(std::memcmp(learner.q_table().values().data(), ref.data(),
                          sizeof(double) * ref.size()),
              0)
        << "seed " << seed;
  }
}

// Digests recorded from the loop before it was tuned (same seeds, same lattice).
TEST(QEpisodesPinned, FullRunsKeepTheirRecordedDigests) {
  LatticeEnvironment env = case1_sized();
  {  // the paper's schedule to convergence
    QLearning learner(729, 6, QLearningParams{}, 7);
    const LearningRun run = run_q_learning(env, learner, EpisodeRunnerParams{}, 7);
    EXPECT_TRUE(run.converged);
    EXPECT_EQ(run.episodes, 2808);
    EXPECT_EQ(run.steps, 317866);
    EXPECT_EQ(digest(run.episode_steps), 6027140468702056814u);
    EXPECT_EQ(digest(learner.q_table()), 9418854611196021476u);
  }
  {  // 10000 episodes without stopping (the benchmark's run)
    QLearning learner(729, 6, QLearningParams{}, 1);
    EpisodeRunnerParams params;
    params.max_episodes = 10000;
    params.stop_on_convergence = false;
    const LearningRun run = run_q_learning(env, learner, params, 1);
    EXPECT_EQ(run.steps, 441860);
    EXPECT_EQ(digest(run.episode_steps), 12677686399257293411u);
    EXPECT_EQ(digest(learner.q_table()), 11492043126457465589u);
  }
}

}  // namespace
}  // namespace hrc::learning
