#pragma once
/// @file Discrete-time hidden Markov models: likelihood, Viterbi, forward-backward and
/// online filtering over per-state log emission likelihoods, plus the Gaussian (diagonal)
/// and categorical emission models of hmmlearn. Parameters are fitted in Python by
/// hmmlearn; every result here equals hmmlearn's on the same model (paper 000 §III.C: the
/// work time at an SKT is modelled by an HMM).

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <utility>

namespace hrc::estimation {

/// A discrete-time HMM over N hidden states: start distribution and transition matrix.
/// Emissions are supplied by the caller as a (T, N) matrix `log_b` of per-state log
/// emission likelihoods, log_b(t, i) = log p(x_t | state i); -inf (impossible) is allowed.
/// Zero probabilities in the parameters are handled as log 0 = -inf, as hmmlearn does.
class Hmm {
 public:
  /// @param startprob (N) P(state_0 = i) [-]; finite, non-negative, sums to 1 (±1e-6).
  /// @param transmat (N, N) row-stochastic P(state_{t+1} = j | state_t = i) [-].
  /// @throws ModelError naming the offending entry or row.
  Hmm(const Eigen::Ref<const Eigen::VectorXd>& startprob,
      const Eigen::Ref<const Eigen::MatrixXd>& transmat);

  /// Number of hidden states N.
  int num_states() const { return static_cast<int>(startprob_.size()); }
  /// (N) start distribution [-].
  const Eigen::VectorXd& startprob() const { return startprob_; }
  /// (N, N) transition matrix [-], rows sum to 1.
  const Eigen::MatrixXd& transmat() const { return transmat_; }
  /// (N) log start distribution [log -], -inf where the probability is 0.
  const Eigen::VectorXd& log_startprob() const { return log_startprob_; }
  /// (N, N) log transition matrix [log -], -inf where the probability is 0.
  const Eigen::MatrixXd& log_transmat() const { return log_transmat_; }

  /// log p(x_0..x_{T-1}) by the forward algorithm in log space (= hmmlearn `score`).
  /// @param log_b (T, N), T >= 1, no NaN or +inf. @return [log -]; -inf if impossible.
  /// @throws InputError on a wrong shape or invalid values.
  double log_likelihood(const Eigen::Ref<const Eigen::MatrixXd>& log_b) const;

  /// Most likely state path (= hmmlearn `decode(algorithm="viterbi")`). Ties are broken
  /// as hmmlearn does: the last state goes to the lowest index, each predecessor to the
  /// highest. @return (log p(path, x) [log -], (T) states).
  std::pair<double, Eigen::VectorXi> viterbi(
      const Eigen::Ref<const Eigen::MatrixXd>& log_b) const;

  /// (T, N) smoothed posteriors P(state_t | x_0..x_{T-1}) by forward-backward
  /// (= hmmlearn `predict_proba`). @throws InputError if the sequence is impossible.
  Eigen::MatrixXd posteriors(const Eigen::Ref<const Eigen::MatrixXd>& log_b) const;

  /// (T, N) filtered distributions P(state_t | x_0..x_t): the forward variables
  /// normalised per row. @throws InputError if the sequence is impossible.
  Eigen::MatrixXd filter(const Eigen::Ref<const Eigen::MatrixXd>& log_b) const;

  /// Parameters as text (bound as `__repr__`).
  std::string to_string() const;

 private:
  using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  void check_log_b(const Eigen::Ref<const Eigen::MatrixXd>& log_b, const char* what) const;
  RowMatrix forward_log(const Eigen::Ref<const Eigen::MatrixXd>& log_b) const;

  Eigen::VectorXd startprob_;
  Eigen::MatrixXd transmat_;
  Eigen::VectorXd log_startprob_;
  Eigen::MatrixXd log_transmat_;
};

/// Online forward filter: one observation at a time, O(N²) per update, no allocation
/// after construction. After t updates, `state()` is P(state_{t-1} | x_0..x_{t-1}) and
/// equals the last row of `Hmm::posteriors` / `Hmm::filter` on the same t observations.
class HmmFilter {
 public:
  /// Keeps a copy of `model`.
  explicit HmmFilter(const Hmm& model);

  /// Folds in one observation. @param log_b_row (N) log p(x_t | state i).
  /// @return the filtered distribution P(state_t | x_0..x_t) (valid until the next call).
  /// @throws InputError on a wrong size, NaN/+inf, or an observation impossible under
  /// every reachable state; the filter is then left unchanged.
  const Eigen::VectorXd& update(const Eigen::Ref<const Eigen::VectorXd>& log_b_row);

  /// (N) distribution of the next state P(state_{t+1} | x_0..x_t); the start
  /// distribution before the first update.
  Eigen::VectorXd predict() const;

  /// (N) current filtered distribution; the start distribution before the first update.
  const Eigen::VectorXd& state() const { return alpha_; }

  /// log p(x_0..x_t) of all observations so far [log -]; 0 before the first update.
  double log_likelihood() const { return log_likelihood_; }

  /// Forgets all observations.
  void reset();

  /// Number of observations folded in.
  int64_t count() const { return count_; }

  /// The model filtered.
  const Hmm& model() const { return model_; }

 private:
  Hmm model_;
  Eigen::VectorXd alpha_;
  Eigen::VectorXd scratch_;
  double log_likelihood_ = 0.0;
  int64_t count_ = 0;
};

/// (T, N) log-density of each row of X under each state's diagonal Gaussian
/// (= hmmlearn GaussianHMM, covariance_type "diag", `_compute_log_likelihood`).
/// @param X (T, D) observations; @param means (N, D); @param vars (N, D) variances > 0.
/// @throws InputError on NaN/inf in X or mismatched shapes; ModelError on bad parameters.
Eigen::MatrixXd gaussian_log_emission(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                      const Eigen::Ref<const Eigen::MatrixXd>& means,
                                      const Eigen::Ref<const Eigen::MatrixXd>& vars);

/// (T, N) log P(symbol X_t | state i) (= hmmlearn CategoricalHMM).
/// @param X (T) symbols in [0, M); @param emissionprob (N, M) row-stochastic.
/// @throws InputError on an out-of-range symbol; ModelError on bad parameters.
Eigen::MatrixXd categorical_log_emission(const Eigen::Ref<const Eigen::VectorXi>& X,
                                         const Eigen::Ref<const Eigen::MatrixXd>& emissionprob);

/// An HMM with diagonal-Gaussian emissions filtered online from raw observations.
class GaussianHmmFilter {
 public:
  /// @param means (N, D); @param vars (N, D) variances > 0. @throws ModelError.
  GaussianHmmFilter(const Hmm& model, const Eigen::Ref<const Eigen::MatrixXd>& means,
                    const Eigen::Ref<const Eigen::MatrixXd>& vars);
  /// Folds in one observation x (D). @return P(state_t | x_0..x_t).
  const Eigen::VectorXd& update(const Eigen::Ref<const Eigen::VectorXd>& x);
  /// See HmmFilter::predict.
  Eigen::VectorXd predict() const { return filter_.predict(); }
  /// See HmmFilter::state.
  const Eigen::VectorXd& state() const { return filter_.state(); }
  /// See HmmFilter::log_likelihood.
  double log_likelihood() const { return filter_.log_likelihood(); }
  /// See HmmFilter::reset.
  void reset() { filter_.reset(); }
  /// See HmmFilter::count.
  int64_t count() const { return filter_.count(); }

 private:
  HmmFilter filter_;
  Eigen::MatrixXd means_;
  Eigen::MatrixXd vars_;
  Eigen::VectorXd log_norm_;  // -0.5 (D log 2π + Σ_d log var) per state
  Eigen::VectorXd row_;
};

/// An HMM with categorical emissions filtered online from raw symbols.
class CategoricalHmmFilter {
 public:
  /// @param emissionprob (N, M) row-stochastic. @throws ModelError.
  CategoricalHmmFilter(const Hmm& model,
                       const Eigen::Ref<const Eigen::MatrixXd>& emissionprob);
  /// Folds in one symbol in [0, M). @return P(state_t | x_0..x_t).
  const Eigen::VectorXd& update(int symbol);
  /// See HmmFilter::predict.
  Eigen::VectorXd predict() const { return filter_.predict(); }
  /// See HmmFilter::state.
  const Eigen::VectorXd& state() const { return filter_.state(); }
  /// See HmmFilter::log_likelihood.
  double log_likelihood() const { return filter_.log_likelihood(); }
  /// See HmmFilter::reset.
  void reset() { filter_.reset(); }
  /// See HmmFilter::count.
  int64_t count() const { return filter_.count(); }

 private:
  HmmFilter filter_;
  Eigen::MatrixXd log_emission_;  // (N, M) log emissionprob; column = one symbol
};

}  // namespace hrc::estimation
