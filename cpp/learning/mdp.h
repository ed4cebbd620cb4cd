#pragma once
/// @file Finite Markov decision processes, their estimation from experience, value
/// iteration and policy evaluation (paper 000 §V.A, eqs. (1)–(2)).

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace hrc::learning {

/// One observed step: in `state`, `action` was taken, `reward` received, and the process
/// moved to `next_state`.
struct Transition {
  int state = 0;
  int action = 0;
  double reward = 0.0;
  int next_state = 0;

  std::string to_string() const;
};

/// A finite MDP: P(s′ | s, a) and R(s, a, s′), each stored as one states × states matrix
/// per action. An action a is *available* in s when its row P(· | s, a) sums to one; a
/// row of zeros means "not available" (never observed). A state with no available
/// action is terminal: its value is 0.
class Mdp {
 public:
  /// An MDP with every action unavailable everywhere (all-zero P and R).
  /// Throws InputError unless both sizes are positive.
  Mdp(int num_states, int num_actions);

  /// An MDP from P[a](s, s′) and R[a](s, s′): one matrix per action, each
  /// num_states × num_states. Throws ModelError if sizes disagree, any entry is
  /// non-finite or negative (P), or a row of P sums to neither 0 nor 1 (±1e-9).
  Mdp(std::vector<Eigen::MatrixXd> transition, std::vector<Eigen::MatrixXd> reward);

  /// The maximum-likelihood MDP from observed transitions (paper 000 §V: the robot
  /// builds its MDP from what it experienced): P(s′|s,a) = n(s,a,s′) / n(s,a) and
  /// R(s,a,s′) = mean reward of those n(s,a,s′) transitions. Unobserved (s, a) pairs are
  /// unavailable. Throws InputError for an index out of range or a non-finite reward.
  static Mdp from_experience(const std::vector<Transition>& transitions, int num_states,
                             int num_actions);

  int num_states() const { return num_states_; }
  int num_actions() const { return num_actions_; }

  /// Sets P(s′|s,a) = probability and R(s,a,s′) = reward. Rows are not renormalised;
  /// call validate() after building.
  void set_transition(int state, int action, int next_state, double probability,
                      double reward);

  double probability(int state, int action, int next_state) const;
  double reward(int state, int action, int next_state) const;
  /// Number of observed transitions s,a → s′ (0 unless built by from_experience).
  int64_t count(int state, int action, int next_state) const;
  /// Number of observed transitions from (s, a) (0 unless built by from_experience).
  int64_t count(int state, int action) const;

  /// True if P(· | s, a) sums to one.
  bool available(int state, int action) const;
  /// True if no action is available in s.
  bool terminal(int state) const;
  /// Expected immediate reward Σ_s′ P(s′|s,a) R(s,a,s′).
  double expected_reward(int state, int action) const;

  /// P[a] as states × states.
  const Eigen::MatrixXd& transition_matrix(int action) const;
  /// R[a] as states × states.
  const Eigen::MatrixXd& reward_matrix(int action) const;

  /// Throws ModelError for negative or non-finite probabilities, non-finite rewards, or
  /// a row that sums to neither 0 nor 1.
  void validate() const;

  void check_state(int state) const;
  void check_action(int action) const;

 private:
  int num_states_;
  int num_actions_;
  std::vector<Eigen::MatrixXd> p_;
  std::vector<Eigen::MatrixXd> r_;
  std::vector<Eigen::Matrix<int64_t, Eigen::Dynamic, Eigen::Dynamic>> n_;
};

/// Result of value iteration.
struct ValueIterationResult {
  Eigen::VectorXd value;   ///< V*(s) (0 for terminal states)
  Eigen::MatrixXd q;       ///< Q*(s, a), NaN where a is unavailable in s
  std::vector<int> policy; ///< greedy action per state (lowest index on ties), -1 if terminal
  int iterations = 0;      ///< sweeps done
  double residual = 0.0;   ///< max |V_k − V_{k−1}| of the last sweep
};

/// Value iteration on the Bellman optimality form of paper 000 eqs. (1)–(2):
/// Q(s,a) = Σ_s′ P(s′|s,a) [R(s,a,s′) + γ V(s′)], V(s) = max_a Q(s,a), swept until the
/// largest change is below `tolerance`. γ = 1 is allowed when every policy reaches a
/// terminal state. Throws ModelError for γ outside [0, 1], a non-positive tolerance, or
/// no convergence within `max_iterations` (say so, with the residual reached).
ValueIterationResult value_iteration(const Mdp& mdp, double gamma, double tolerance = 1e-10,
                                     int max_iterations = 100000);

/// Q(s,a) = Σ_s′ P(s′|s,a) [R(s,a,s′) + γ V(s′)] (paper 000 eq. (2)); NaN where a is
/// unavailable. Throws InputError if V has the wrong size.
Eigen::MatrixXd q_from_value(const Mdp& mdp, const Eigen::Ref<const Eigen::VectorXd>& value,
                             double gamma);

/// Iterative policy evaluation of a stochastic policy π(a|s) (states × actions, rows of
/// non-terminal states summing to 1, zero on unavailable actions): V(s) = Σ_a π(a|s)
/// Q(s,a) (paper 000 eq. (1)) with Q from eq. (2), until the change is below
/// `tolerance`. Rows of terminal states are ignored. Throws ModelError for a malformed
/// policy, γ outside [0, 1], or no convergence.
Eigen::VectorXd policy_evaluation(const Mdp& mdp,
                                  const Eigen::Ref<const Eigen::MatrixXd>& policy,
                                  double gamma, double tolerance = 1e-10,
                                  int max_iterations = 100000);

/// Policy evaluation of a deterministic policy (one action per state; −1 or any value
/// for terminal states).
Eigen::VectorXd policy_evaluation(const Mdp& mdp, const std::vector<int>& policy,
                                  double gamma, double tolerance = 1e-10,
                                  int max_iterations = 100000);

}  // namespace hrc::learning
