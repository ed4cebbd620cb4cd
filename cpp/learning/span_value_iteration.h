#pragma once
/// @file Value iteration on mdptoolbox's layout (P: one S × S matrix per action, dense
/// or CSR; R: S × A expected rewards) with its span-seminorm stopping rule, so that a
/// large MDP needs only the sweeps an ε-optimal policy needs (Puterman 1994, §6.6).

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <string>
#include <vector>

#include "learning/mdp.h"

namespace hrc::learning {

/// Row-major S × S transition matrix of one action, viewed without a copy.
using DenseTransition =
    Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;
/// CSR S × S transition matrix of one action (scipy's layout), viewed without a copy.
using SparseTransition = Eigen::Map<const Eigen::SparseMatrix<double, Eigen::RowMajor, int>>;
/// S × A expected immediate rewards R(s, a), any storage order.
using RewardRef = Eigen::Ref<const Eigen::MatrixXd, 0, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>>;

/// Parameters of span value iteration; the defaults are mdptoolbox ValueIteration's.
struct SpanValueIterationParams {
  double gamma = 0.9;        ///< discount, 0 < γ ≤ 1 [-]
  double epsilon = 0.01;     ///< the policy is ε-optimal on stopping, > 0 [-]
  int max_iterations = 1000; ///< cap on sweeps (γ < 1 also caps at Puterman's bound)

  /// Throws ModelError naming the parameter out of range.
  void validate() const;
  std::string to_string() const;
};

/// Synchronous value iteration from V₀ = 0, Q_k(s,a) = R(s,a) + γ Σ_s′ P(s′|s,a)
/// V_{k−1}(s′), V_k = max_a Q_k, stopping as mdptoolbox ValueIteration does: when
/// span(V_k − V_{k−1}) = max − min < ε (1 − γ)/γ (ε for γ = 1), or after the number of
/// sweeps of Puterman's bound (Theorem 6.6.6, γ < 1) or `max_iterations`, whichever comes
/// first. The policy is the greedy action of the last sweep (lowest index on ties); q is
/// that sweep's Q and residual its span. Throws ModelError for sizes that disagree,
/// negative or non-finite probabilities, rows not summing to 1 (±1e-9) or non-finite
/// rewards. P is read once to check it (and for Puterman's bound); sweep 1 is Q = R;
/// later sweeps visit each state's actions together. A dense P with at most a quarter
/// of its entries non-zero is swept as CSR built in that one pass (the same sums; only
/// the zeros' terms are left out).
ValueIterationResult value_iteration(const std::vector<DenseTransition>& transition,
                                     const RewardRef& reward,
                                     const SpanValueIterationParams& params);
/// The same for CSR transition matrices.
ValueIterationResult value_iteration(const std::vector<SparseTransition>& transition,
                                     const RewardRef& reward,
                                     const SpanValueIterationParams& params);

}  // namespace hrc::learning
