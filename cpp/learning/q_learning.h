#pragma once
/// @file Tabular Q-learning with external rewards and an ε-greedy policy, shared by
/// paper 000 §V.B (learning from the worker's feedback) and paper 001 §IV.A (re-planning).

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace hrc::learning {

/// A table of action values Q(s, a): num_states rows × num_actions columns.
class QTable {
 public:
  /// A table of the given size with every entry set to `initial_value`.
  /// Throws InputError unless both sizes are positive and the value is finite.
  QTable(int num_states, int num_actions, double initial_value = 0.0);

  /// A table holding a copy of `values` (states × actions). Throws InputError for an
  /// empty matrix or any non-finite entry.
  explicit QTable(const Eigen::Ref<const Eigen::MatrixXd>& values);

  int num_states() const { return static_cast<int>(q_.rows()); }
  int num_actions() const { return static_cast<int>(q_.cols()); }

  /// Q(s, a). Throws InputError for an index out of range.
  double value(int state, int action) const;
  /// Sets Q(s, a). Throws InputError for an index out of range or a non-finite value.
  void set_value(int state, int action, double value);

  /// max_a Q(s, a).
  double max_value(int state) const;
  /// argmax_a Q(s, a); ties go to the lowest action index (deterministic).
  int greedy_action(int state) const;
  /// The greedy action among the actions with `allowed[a]` true (size num_actions);
  /// ties to the lowest index. Throws InputError if the mask has the wrong size or
  /// allows nothing.
  int greedy_action(int state, const std::vector<bool>& allowed) const;
  /// The greedy action of every state (deterministic ties as above).
  std::vector<int> greedy_policy() const;

  /// All values, states × actions.
  const Eigen::MatrixXd& values() const { return q_; }

  /// Throw InputError for an index out of range (inline: they guard every step).
  void check_state(int state) const {
    if (state < 0 || state >= num_states()) bad_state(state);
  }
  void check_action(int action) const {
    if (action < 0 || action >= num_actions()) bad_action(action);
  }

 private:
  [[noreturn]] void bad_state(int state) const;
  [[noreturn]] void bad_action(int action) const;
  friend class QLearning;  // its update writes Q(s, a) after checking s and a once
  Eigen::MatrixXd q_;
};

/// Parameters of Q-learning. Defaults are paper 001 §IV.A (α = 0.1, γ = 0.6, ε = 0.1
/// initially and reduced gradually until the policy is deterministic).
struct QLearningParams {
  double alpha = 0.1;            ///< learning rate, 0 < α ≤ 1 [-]
  double gamma = 0.6;            ///< discount rate, 0 ≤ γ ≤ 1 [-]
  double epsilon_initial = 0.1;  ///< ε of the first episode, 0 ≤ ε ≤ 1 [-]
  double epsilon_decay = 0.99;   ///< ε is multiplied by this per episode, 0 < d ≤ 1 [-]
  double epsilon_min = 0.0;      ///< ε never falls below this, 0 ≤ min ≤ initial [-]

  /// Throws ModelError naming the first parameter out of range and its valid range.
  void validate() const;
  /// ε after `episodes` completed episodes: max(min, initial · decay^episodes).
  double epsilon_at(int64_t episodes) const;
  std::string to_string() const;
};

/// Tabular Q-learning: Q ← Q + α (R + γ max_a' Q(s′, a′) − Q), paper 000 eq. (3), the
/// same update as paper 001 §IV.A written as (1 − α) Q + α [r + γ max Q]. Rewards come
/// from outside (the worker's feedback, or the environment); exploration is ε-greedy
/// with a seeded std::mt19937_64.
class QLearning {
 public:
  /// Throws InputError for non-positive sizes, ModelError for invalid parameters.
  QLearning(int num_states, int num_actions, const QLearningParams& params,
            uint64_t seed, double initial_q = 0.0);

  /// One update of Q(s, a) after taking `action` in `state`, receiving `reward` and
  /// arriving in `next_state`. On a terminal transition the target is the reward alone
  /// (no bootstrap; next_state is still range-checked). Returns the TD error
  /// R + γ max Q(s′) − Q(s, a) before the update. Throws InputError for indices out of
  /// range or a non-finite reward.
  inline double update(int state, int action, double reward, int next_state,
                       bool terminal = false);

  /// ε-greedy choice (paper 001 §IV.A): with probability ε a uniformly random action,
  /// otherwise a greedy action with ties broken uniformly at random (seeded).
  int select_action(int state) {
    q_.check_state(state);
    return choose(state, nullptr);
  }
  /// The same restricted to the actions with `allowed[a]` true (size num_actions).
  int select_action(int state, const std::vector<bool>& allowed);

  /// The greedy action (paper 000 §V.B "the policy is to use the greedy policy"),
  /// ties to the lowest index.
  int greedy_action(int state) const { return q_.greedy_action(state); }

  /// Marks the end of an episode: ε decays once (QLearningParams::epsilon_at).
  void end_episode() { set_episodes(episodes_ + 1); }
  /// Episodes completed so far.
  int64_t episodes() const { return episodes_; }
  /// Sets the number of completed episodes (e.g. after loading a saved table).
  void set_episodes(int64_t episodes);
  /// The current exploration rate [-].
  double epsilon() const { return epsilon_; }
  /// Updates done so far.
  int64_t num_updates() const { return updates_; }
  /// Sets the update count (e.g. after loading a saved table).
  void set_num_updates(int64_t updates);

  const QLearningParams& params() const { return params_; }
  const QTable& q_table() const { return q_; }
  /// Replaces the table (e.g. one loaded from a file); the size must match.
  void set_q_table(const QTable& table);

 private:
  inline int choose(int state, const std::vector<bool>* allowed);
  // Out of line, so that update() stays small enough to inline.
  [[noreturn]] static void non_finite_reward();
  [[noreturn]] static void non_finite_q(int state, int action);

  QLearningParams params_;
  QTable q_;
  std::mt19937_64 rng_;
  int64_t episodes_ = 0;
  double epsilon_ = 0.0;            // params_.epsilon_at(episodes_), kept with episodes_
  int64_t updates_ = 0;
};

// Inline: the episode loop calls these every step.

inline double QLearning::update(int state, int action, double reward, int next_state,
                                bool terminal) {
  q_.check_state(state);
  q_.check_action(action);
  q_.check_state(next_state);
  if (!std::isfinite(reward)) {
    non_finite_reward();
  }
  // paper 000 eq. (3); paper 001 §IV.A
  Eigen::MatrixXd& table = q_.q_;  // indices checked above
  const double bootstrap = terminal ? 0.0 : params_.gamma * table.row(next_state).maxCoeff();
  double& q = table(state, action);
  const double td_error = reward + bootstrap - q;
  const double updated = q + params_.alpha * td_error;
  if (!std::isfinite(updated)) {
    non_finite_q(state, action);
  }
  q = updated;
  ++updates_;
  return td_error;
}

inline int QLearning::choose(int state, const std::vector<bool>* allowed) {
  const int n = q_.num_actions();
  const Eigen::MatrixXd& table = q_.values();
  const auto ok = [allowed](int a) { return allowed == nullptr || (*allowed)[a]; };
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // paper 001 §IV.A: a random action with probability ε, otherwise the best one. The
  // candidates are the allowed actions, or those of them with the greatest Q(s, ·); one is
  // drawn uniformly (no draw if there is only one), counted rather than listed.
  const bool explore = unit(rng_) < epsilon_;
  double best = -std::numeric_limits<double>::infinity();
  int count = 0;
  for (int a = 0; a < n; ++a) {
    if (!ok(a)) continue;
    if (explore) {
      ++count;
      continue;
    }
    const double v = table(state, a);
    if (v > best) best = v, count = 0;
    if (v == best) ++count;
  }
  int pick = 0;
  if (count > 1) {
    pick = static_cast<int>(std::uniform_int_distribution<size_t>(0, count - 1)(rng_));
  }
  for (int a = 0; a < n; ++a) {
    if (ok(a) && (explore || table(state, a) == best) && pick-- == 0) return a;
  }
  return -1;  // not reached: select_action checked that an action is allowed
}

}  // namespace hrc::learning
