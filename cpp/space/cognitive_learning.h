#pragma once
/// @file Q-learning of the peg-into-corner task (paper 001 §V.B–D) on a state
/// representation, as one episode loop in C++, with a budget and a convergence check;
/// random-action experience for the state-variable finder; greedy rollouts to log.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "learning/q_learning.h"
#include "robot/robot_state.h"
#include "space/cognitive_env.h"
#include "space/cognitive_state.h"

namespace hrc::space {

/// Parameters of a learning run.
struct CognitiveLearningParams {
  /// α = 0.1, γ = 0.6, ε = 0.1 reduced gradually (paper 001 §IV.B, same conditions).
  learning::QLearningParams q;
  double reward = 10.0;              ///< r at the goal (paper 001 §IV.B: r = 10) [-]
  int max_steps_per_episode = 2000;  ///< an episode that has not reached the goal ends [-]
  int check_every = 10;              ///< episodes between convergence checks [-]
  /// The greedy policy must reach the goal from every start within this many steps [-].
  int check_max_steps = 60;
  int64_t max_episodes = 100000;     ///< budget [-]
  double max_seconds = 300.0;        ///< budget of wall-clock time [s]
  uint64_t seed = 1;

  /// Throws ModelError naming the first invalid field.
  void validate() const;
  std::string to_string() const;
};

/// What a learning run did.
struct CognitiveLearningResult {
  std::string representation;  ///< encoder name
  int num_states = 0;          ///< size of the representation's state space
  int visited_states = 0;      ///< states seen at least once
  bool converged = false;      ///< the greedy policy reached the goal from every start
  int64_t episodes = 0;        ///< episodes run (including the converged one)
  int64_t steps = 0;           ///< trial-and-error steps (actions) in those episodes
  double seconds = 0.0;        ///< wall-clock time of the run [s]
  double cpu_seconds = 0.0;    ///< processor time of the run (this thread's process) [s]
  double simulated_s = 0.0;    ///< simulated time of the learning episodes [s]
  int64_t check_steps = 0;     ///< steps spent in convergence checks (not in `steps`)
  Eigen::MatrixXd q;           ///< the learned Q table (states × actions)
  /// n(SSi → SSj) over the learning steps: actions that moved between contact subspaces
  /// (9 × 9, paper 001 Fig. 10).
  Eigen::Matrix<int64_t, 9, 9> subspace_transitions = Eigen::Matrix<int64_t, 9, 9>::Zero();
  std::string stop_reason;     ///< "converged", "episode budget" or "time budget"
};

/// Runs Q-learning episodes from the environment's start cells (drawn with the seed)
/// until the greedy policy reaches the goal from every start cell or the budget ends.
CognitiveLearningResult learn_peg_in_corner(PegInCorner& env, const StateEncoder& encoder,
                                            const CognitiveLearningParams& params);

/// One greedy rollout of a Q table from `start`.
struct Rollout {
  bool reached_goal = false;
  std::vector<int> actions;
  std::vector<PegState> states;              ///< after reset and after each action
  std::vector<int> subspaces;                ///< SS1…SS9 of each state
  std::vector<robot::RobotState> trace;      ///< every control period (if recorded)
};

/// Follows the greedy policy of `q` (states × 6) from `start` for at most `max_steps`.
/// Throws InputError if q's shape does not match the encoder.
Rollout greedy_rollout(PegInCorner& env, const StateEncoder& encoder,
                       const Eigen::Ref<const Eigen::MatrixXd>& q, const Eigen::Vector3i& start,
                       int max_steps, bool record_trace);

/// Experience with uniformly random actions from uniformly random cells (i, j, k) of the
/// grid with i, j ≥ −start_margin (reset_settled), `steps_per_episode` steps each,
/// sampled every `sampling_s` [s]: for the state-variable finder. A negative margin
/// means the whole grid.
struct Experience {
  Eigen::MatrixXd state;       ///< N × 9, state (1) before each action
  Eigen::VectorXi action;      ///< N
  Eigen::VectorXd reward;      ///< N: reward at the next state (goal)
  Eigen::MatrixXd next_state;  ///< N × 9
};
Experience collect_experience(PegInCorner& env, int episodes, int steps_per_episode,
                              double sampling_s, double reward, uint64_t seed,
                              int start_margin = -1);

}  // namespace hrc::space
