#pragma once
/// @file The Q-learning episode loop of paper 001 §IV.A over an Environment, with a
/// convergence test.
///
/// Convergence: at the end of every episode the greedy policy argmax_a Q(s, a) (lowest
/// index on ties) is compared with the previous episode's. Learning has converged at the
/// end of the first episode after which (1) ε has been reduced to `deterministic_epsilon`
/// or below ("reduced gradually to be the policy deterministic", paper 001 §IV.B), (2)
/// the greedy policy has not changed for `stable_episodes` consecutive episodes, and (3)
/// followed from every start state it reaches the goal (within num_states steps). With
/// Q starting at 0 and non-negative rewards Q only grows, so the greedy policy changes
/// only where exploration finds better actions: (1)–(2) mark the end of exploration and
/// (3) that the policy it left does the task.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "learning/environment.h"
#include "learning/q_learning.h"

namespace hrc::learning {

/// Budgets and the convergence test of run_q_learning.
struct EpisodeRunnerParams {
  int64_t max_episodes = 100000;          ///< stop (not converged) after this many episodes
  int64_t max_steps_per_episode = 1000000;///< an episode is cut (and counted) after this
  int stable_episodes = 20;               ///< M: episodes the greedy policy must not change
  double deterministic_epsilon = 1e-3;    ///< ε at or below which the policy counts as
                                          ///< deterministic (paper 001 §IV.B) [-]
  bool stop_on_convergence = true;        ///< false: run max_episodes regardless

  /// Throws ModelError naming the parameter out of range.
  void validate() const;
  std::string to_string() const;
};

/// What a learning run did (paper 001 Table 1's columns, and more).
struct LearningRun {
  int64_t steps = 0;       ///< trial-and-error steps (Q updates) over all episodes
  int64_t episodes = 0;    ///< episodes run (start to goal, or cut)
  int64_t cut_episodes = 0;///< episodes cut at max_steps_per_episode
  double seconds = 0.0;    ///< wall-clock time of the loop [s]
  bool converged = false;  ///< the convergence test above passed
  int goal_from_starts = 0;///< start states from which the final greedy policy reaches the goal
  int num_starts = 0;      ///< start states of the environment
  bool goal_from_all_starts() const { return goal_from_starts == num_starts; }
  std::vector<int64_t> episode_steps;  ///< steps of each episode
  std::string to_string() const;
};

/// Called every `progress_every` episodes with the run so far (not its episode_steps).
using ProgressCallback = std::function<void(const LearningRun&)>;

/// Runs episodes of ε-greedy Q-learning (paper 001 §IV.A eq. (1)) on `env` with
/// `learner` until convergence or a budget: reset with a std::mt19937_64 seeded by
/// `seed`, choose ε-greedily (learner.select_action), step, update (terminal at the
/// goal), and decay ε once per episode (learner.end_episode()).
LearningRun run_q_learning(Environment& env, QLearning& learner,
                           const EpisodeRunnerParams& params, uint64_t seed,
                           const ProgressCallback& progress = {}, int progress_every = 100);

/// Number of start states from which following argmax_a Q reaches the goal within
/// num_states steps. For a deterministic environment each state is followed once
/// (paths that meet share their fate); the environment's state is left changed.
int greedy_reaching_starts(Environment& env, const QTable& q);

/// The greedy path from `start`: states visited, the start first, until the goal or
/// `max_steps` steps.
std::vector<int> greedy_path(Environment& env, const QTable& q, int start, int max_steps);

}  // namespace hrc::learning
