#include "estimation/hmm.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "common/error.h"

namespace hrc::estimation {
namespace {

constexpr double kNegInf = -std::numeric_limits<double>::infinity();
constexpr double kRowSumTolerance = 1e-6;
constexpr double kPi = 3.14159265358979323846;
// Below this scaled evidence the online filter switches to log space for the step, so
// that subnormal products never cost precision.
constexpr double kMinScaledEvidence = 1e-250;

double log_mask_zero(double p) { return p == 0.0 ? kNegInf : std::log(p); }

// log Σ exp(v_i); -inf if every v_i is -inf (the convention of hmmlearn's kernel).
template <typename Vec>
double logsumexp(const Vec& v) {
  const double m = v.maxCoeff();
  if (std::isinf(m)) return m;
  double acc = 0.0;
  for (Eigen::Index i = 0; i < v.size(); ++i) acc += std::exp(v[i] - m);
  return std::log(acc) + m;
}

void check_distribution_row(const Eigen::Ref<const Eigen::RowVectorXd>& row,
                            const std::string& name) {
  for (Eigen::Index j = 0; j < row.size(); ++j) {
    if (!std::isfinite(row[j]) || row[j] < 0.0) {
      std::ostringstream msg;
      msg << name << " entry " << j << " is " << row[j]
          << "; probabilities must be finite and non-negative";
      throw ModelError(msg.str());
    }
  }
  const double sum = row.sum();
  if (std::abs(sum - 1.0) > kRowSumTolerance) {
    std::ostringstream msg;
    msg.precision(17);
    msg << name << " sums to " << sum << ", not 1 (tolerance " << kRowSumTolerance
        << "); normalise it";
    throw ModelError(msg.str());
  }
}

void check_emission_row(const Eigen::Ref<const Eigen::VectorXd>& row, Eigen::Index n) {
  if (row.size() != n) {
    throw InputError("HmmFilter::update: log_b_row has " + std::to_string(row.size()) +
                     " entries, the model has " + std::to_string(n) +
                     " states; pass one log-likelihood per state");
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    if (std::isnan(row[i]) || row[i] == std::numeric_limits<double>::infinity()) {
      throw InputError("HmmFilter::update: log_b_row[" + std::to_string(i) + "] is " +
                       std::to_string(row[i]) +
                       "; log-likelihoods must be finite or -inf");
    }
  }
}

}  // namespace

Hmm::Hmm(const Eigen::Ref<const Eigen::VectorXd>& startprob,
         const Eigen::Ref<const Eigen::MatrixXd>& transmat)
    : startprob_(startprob), transmat_(transmat) {
  const Eigen::Index n = startprob_.size();
  if (n < 1) throw ModelError("Hmm: startprob is empty; an HMM needs at least one state");
  if (transmat_.rows() != n || transmat_.cols() != n) {
    throw ModelError("Hmm: transmat is " + std::to_string(transmat_.rows()) + "x" +
                     std::to_string(transmat_.cols()) + " but startprob has " +
                     std::to_string(n) + " states; transmat must be N x N");
  }
  check_distribution_row(startprob_.transpose(), "Hmm: startprob");
  for (Eigen::Index i = 0; i < n; ++i) {
    check_distribution_row(transmat_.row(i), "Hmm: transmat row " + std::to_string(i));
  }
  log_startprob_ = startprob_.unaryExpr(&log_mask_zero);
  log_transmat_ = transmat_.unaryExpr(&log_mask_zero);
}

void Hmm::check_log_b(const Eigen::Ref<const Eigen::MatrixXd>& log_b,
                      const char* what) const {
  if (log_b.cols() != num_states()) {
    throw InputError(std::string("Hmm::") + what + ": log_b has " +
                     std::to_string(log_b.cols()) + " columns, the model has " +
                     std::to_string(num_states()) + " states; pass a (T, N) matrix");
  }
  if (log_b.rows() < 1) {
    throw InputError(std::string("Hmm::") + what +
                     ": log_b has no rows; pass at least one observation");
  }
  for (Eigen::Index i = 0; i < log_b.cols(); ++i) {
    for (Eigen::Index t = 0; t < log_b.rows(); ++t) {
      const double v = log_b(t, i);
      if (std::isnan(v) || v == std::numeric_limits<double>::infinity()) {
        throw InputError(std::string("Hmm::") + what + ": log_b(" + std::to_string(t) +
                         ", " + std::to_string(i) + ") is " + std::to_string(v) +
                         "; log-likelihoods must be finite or -inf");
      }
    }
  }
}

// Forward lattice in log space (hmmlearn `forward_log`).
Hmm::RowMatrix Hmm::forward_log(const Eigen::Ref<const Eigen::MatrixXd>& log_b) const {
  const Eigen::Index T = log_b.rows();
  const Eigen::Index n = num_states();
  RowMatrix fwd(T, n);
  Eigen::VectorXd buf(n);
  for (Eigen::Index i = 0; i < n; ++i) fwd(0, i) = log_startprob_[i] + log_b(0, i);
  for (Eigen::Index t = 1; t < T; ++t) {
    for (Eigen::Index i = 0; i < n; ++i) {
      for (Eigen::Index j = 0; j < n; ++j) buf[j] = fwd(t - 1, j) + log_transmat_(j, i);
      fwd(t, i) = logsumexp(buf) + log_b(t, i);
    }
  }
  return fwd;
}

double Hmm::log_likelihood(const Eigen::Ref<const Eigen::MatrixXd>& log_b) const {
  check_log_b(log_b, "log_likelihood");
  const RowMatrix fwd = forward_log(log_b);
  return logsumexp(fwd.row(fwd.rows() - 1));
}

std::pair<double, Eigen::VectorXi> Hmm::viterbi(
    const Eigen::Ref<const Eigen::MatrixXd>& log_b) const {
  check_log_b(log_b, "viterbi");
  const Eigen::Index T = log_b.rows();
  const Eigen::Index n = num_states();
  Eigen::Matrix<int32_t, Eigen::Dynamic, Eigen::Dynamic> from(n, T);
  Eigen::VectorXd prev(n), cur(n);
  for (Eigen::Index i = 0; i < n; ++i) prev[i] = log_startprob_[i] + log_b(0, i);
  for (Eigen::Index t = 1; t < T; ++t) {
    for (Eigen::Index i = 0; i < n; ++i) {
      const double* a = log_transmat_.col(i).data();
      double best = prev[0] + a[0];
      int32_t arg = 0;
      for (Eigen::Index j = 1; j < n; ++j) {
        const double v = prev[j] + a[j];
        if (v >= best) {  // ties: the highest predecessor, as hmmlearn backtracks
          best = v;
          arg = static_cast<int32_t>(j);
        }
      }
      cur[i] = best + log_b(t, i);
      from(i, t) = arg;
    }
    prev.swap(cur);
  }
  Eigen::Index last = 0;
  for (Eigen::Index i = 1; i < n; ++i) {
    if (prev[i] > prev[last]) last = i;
  }
  Eigen::VectorXi path(T);
  path[T - 1] = static_cast<int>(last);
  for (Eigen::Index t = T - 1; t > 0; --t) path[t - 1] = from(path[t], t);
  return {prev[last], path};
}

Eigen::MatrixXd Hmm::posteriors(const Eigen::Ref<const Eigen::MatrixXd>& log_b) const {
  check_log_b(log_b, "posteriors");
  const Eigen::Index T = log_b.rows();
  const Eigen::Index n = num_states();
  const RowMatrix fwd = forward_log(log_b);
  RowMatrix bwd(T, n);
  Eigen::VectorXd buf(n);
  bwd.row(T - 1).setZero();
  for (Eigen::Index t = T - 2; t >= 0; --t) {
    for (Eigen::Index i = 0; i < n; ++i) {
      for (Eigen::Index j = 0; j < n; ++j) {
        buf[j] = log_transmat_(i, j) + log_b(t + 1, j) + bwd(t + 1, j);
      }
      bwd(t, i) = logsumexp(buf);
    }
  }
  Eigen::MatrixXd post(T, n);
  for (Eigen::Index t = 0; t < T; ++t) {
    for (Eigen::Index i = 0; i < n; ++i) buf[i] = fwd(t, i) + bwd(t, i);
    const double lse = logsumexp(buf);
    if (std::isinf(lse)) {
      throw InputError("Hmm::posteriors: the observations are impossible under the model "
                       "(every state path has probability 0 at t = " +
                       std::to_string(t) + "); check the emission model or the data");
    }
    for (Eigen::Index i = 0; i < n; ++i) post(t, i) = std::exp(buf[i] - lse);
  }
  return post;
}

Eigen::MatrixXd Hmm::filter(const Eigen::Ref<const Eigen::MatrixXd>& log_b) const {
  check_log_b(log_b, "filter");
  const Eigen::Index T = log_b.rows();
  const Eigen::Index n = num_states();
  const RowMatrix fwd = forward_log(log_b);
  Eigen::MatrixXd out(T, n);
  for (Eigen::Index t = 0; t < T; ++t) {
    const double lse = logsumexp(fwd.row(t));
    if (std::isinf(lse)) {
      throw InputError("Hmm::filter: the observations are impossible under the model "
                       "from t = " +
                       std::to_string(t) + "; check the emission model or the data");
    }
    for (Eigen::Index i = 0; i < n; ++i) out(t, i) = std::exp(fwd(t, i) - lse);
  }
  return out;
}

std::string Hmm::to_string() const {
  std::ostringstream s;
  s.precision(6);
  s << "Hmm(num_states=" << num_states() << ", startprob=[";
  for (Eigen::Index i = 0; i < startprob_.size(); ++i) {
    s << (i ? ", " : "") << startprob_[i];
  }
  s << "], transmat=[";
  for (Eigen::Index i = 0; i < transmat_.rows(); ++i) {
    s << (i ? ", [" : "[");
    for (Eigen::Index j = 0; j < transmat_.cols(); ++j) {
      s << (j ? ", " : "") << transmat_(i, j);
    }
    s << "]";
  }
  s << "])";
  return s.str();
}

HmmFilter::HmmFilter(const Hmm& model)
    : model_(model),
      alpha_(model.startprob()),
      scratch_(model.num_states()) {}

const Eigen::VectorXd& HmmFilter::update(const Eigen::Ref<const Eigen::VectorXd>& log_b_row) {
  const Eigen::Index n = model_.num_states();
  check_emission_row(log_b_row, n);
  const Eigen::MatrixXd& a = model_.transmat();
  // scratch_ = predicted distribution of the state at this step.
  if (count_ == 0) {
    scratch_ = model_.startprob();
  } else {
    for (Eigen::Index i = 0; i < n; ++i) scratch_[i] = a.col(i).dot(alpha_);
  }
  const double m = log_b_row.maxCoeff();
  double evidence = 0.0;
  if (m != -std::numeric_limits<double>::infinity()) {
    for (Eigen::Index i = 0; i < n; ++i) {
      scratch_[i] *= std::exp(log_b_row[i] - m);
      evidence += scratch_[i];
    }
  }
  double log_evidence;
  if (evidence >= kMinScaledEvidence) {
    scratch_ /= evidence;
    log_evidence = std::log(evidence) + m;
  } else {
    // Log-space step: the scaled products are too small to keep full precision.
    if (count_ == 0) {
      scratch_ = model_.log_startprob();
    } else {
      for (Eigen::Index i = 0; i < n; ++i) {
        double acc = 0.0;
        for (Eigen::Index j = 0; j < n; ++j) acc += alpha_[j] * a(j, i);
        scratch_[i] = log_mask_zero(acc);
      }
    }
    scratch_ += log_b_row;
    log_evidence = logsumexp(scratch_);
    if (std::isinf(log_evidence)) {
      throw InputError("HmmFilter::update: observation " + std::to_string(count_) +
                       " is impossible under every reachable state; check the emission "
                       "model or the data (the filter is unchanged)");
    }
    for (Eigen::Index i = 0; i < n; ++i) scratch_[i] = std::exp(scratch_[i] - log_evidence);
  }
  alpha_.swap(scratch_);
  log_likelihood_ += log_evidence;
  ++count_;
  return alpha_;
}

Eigen::VectorXd HmmFilter::predict() const {
  if (count_ == 0) return model_.startprob();
  return model_.transmat().transpose() * alpha_;
}

void HmmFilter::reset() {
  alpha_ = model_.startprob();
  log_likelihood_ = 0.0;
  count_ = 0;
}

namespace {

void check_gaussian_params(const Eigen::Ref<const Eigen::MatrixXd>& means,
                           const Eigen::Ref<const Eigen::MatrixXd>& vars) {
  if (means.rows() < 1 || means.cols() < 1) {
    throw ModelError("gaussian emission: means is empty; pass an (N, D) matrix");
  }
  if (vars.rows() != means.rows() || vars.cols() != means.cols()) {
    throw ModelError("gaussian emission: vars is " + std::to_string(vars.rows()) + "x" +
                     std::to_string(vars.cols()) + " but means is " +
                     std::to_string(means.rows()) + "x" + std::to_string(means.cols()) +
                     "; pass diagonal variances of the same (N, D) shape");
  }
  for (Eigen::Index i = 0; i < means.rows(); ++i) {
    for (Eigen::Index d = 0; d < means.cols(); ++d) {
      if (!std::isfinite(means(i, d))) {
        throw ModelError("gaussian emission: means(" + std::to_string(i) + ", " +
                         std::to_string(d) + ") is not finite");
      }
      if (!std::isfinite(vars(i, d)) || !(vars(i, d) > 0.0)) {
        throw ModelError("gaussian emission: vars(" + std::to_string(i) + ", " +
                         std::to_string(d) + ") is " + std::to_string(vars(i, d)) +
                         "; variances must be finite and > 0");
      }
    }
  }
}

Eigen::VectorXd gaussian_log_norm(const Eigen::Ref<const Eigen::MatrixXd>& vars) {
  const double d = static_cast<double>(vars.cols());
  Eigen::VectorXd out(vars.rows());
  for (Eigen::Index i = 0; i < vars.rows(); ++i) {
    double log_det = 0.0;
    for (Eigen::Index k = 0; k < vars.cols(); ++k) log_det += std::log(vars(i, k));
    out[i] = d * std::log(2.0 * kPi) + log_det;
  }
  return out;
}

void check_categorical_params(const Eigen::Ref<const Eigen::MatrixXd>& emissionprob) {
  if (emissionprob.rows() < 1 || emissionprob.cols() < 1) {
    throw ModelError("categorical emission: emissionprob is empty; pass an (N, M) matrix");
  }
  for (Eigen::Index i = 0; i < emissionprob.rows(); ++i) {
    check_distribution_row(emissionprob.row(i),
                           "categorical emission: emissionprob row " + std::to_string(i));
  }
}

void check_symbol(int symbol, Eigen::Index m, Eigen::Index t) {
  if (symbol < 0 || symbol >= m) {
    throw InputError("categorical emission: symbol X[" + std::to_string(t) + "] = " +
                     std::to_string(symbol) + " is outside [0, " + std::to_string(m) +
                     "); symbols index the columns of emissionprob");
  }
}

}  // namespace

Eigen::MatrixXd gaussian_log_emission(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                      const Eigen::Ref<const Eigen::MatrixXd>& means,
                                      const Eigen::Ref<const Eigen::MatrixXd>& vars) {
  check_gaussian_params(means, vars);
  if (X.cols() != means.cols()) {
    throw InputError("gaussian_log_emission: X has " + std::to_string(X.cols()) +
                     " features, the model has " + std::to_string(means.cols()) +
                     "; pass a (T, D) matrix");
  }
  if (!X.allFinite()) {
    for (Eigen::Index t = 0; t < X.rows(); ++t) {
      for (Eigen::Index d = 0; d < X.cols(); ++d) {
        if (!std::isfinite(X(t, d))) {
          throw InputError("gaussian_log_emission: X(" + std::to_string(t) + ", " +
                           std::to_string(d) + ") is " + std::to_string(X(t, d)) +
                           "; drop or interpolate missing observations first");
        }
      }
    }
  }
  const Eigen::Index T = X.rows();
  const Eigen::Index n = means.rows();
  const Eigen::Index D = means.cols();
  const Eigen::VectorXd log_norm = gaussian_log_norm(vars);
  Eigen::MatrixXd out(T, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index t = 0; t < T; ++t) {
      double q = 0.0;
      for (Eigen::Index d = 0; d < D; ++d) {
        const double z = X(t, d) - means(i, d);
        q += z * z / vars(i, d);
      }
      out(t, i) = -0.5 * (log_norm[i] + q);
    }
  }
  return out;
}

Eigen::MatrixXd categorical_log_emission(const Eigen::Ref<const Eigen::VectorXi>& X,
                                         const Eigen::Ref<const Eigen::MatrixXd>& emissionprob) {
  check_categorical_params(emissionprob);
  const Eigen::Index m = emissionprob.cols();
  for (Eigen::Index t = 0; t < X.size(); ++t) check_symbol(X[t], m, t);
  const Eigen::MatrixXd log_e = emissionprob.unaryExpr(&log_mask_zero);
  Eigen::MatrixXd out(X.size(), emissionprob.rows());
  for (Eigen::Index t = 0; t < X.size(); ++t) out.row(t) = log_e.col(X[t]).transpose();
  return out;
}

GaussianHmmFilter::GaussianHmmFilter(const Hmm& model,
                                     const Eigen::Ref<const Eigen::MatrixXd>& means,
                                     const Eigen::Ref<const Eigen::MatrixXd>& vars)
    : filter_(model), means_(means), vars_(vars) {
  check_gaussian_params(means_, vars_);
  if (means_.rows() != model.num_states()) {
    throw ModelError("GaussianHmmFilter: means has " + std::to_string(means_.rows()) +
                     " rows, the HMM has " + std::to_string(model.num_states()) +
                     " states; pass one mean per state");
  }
  log_norm_ = gaussian_log_norm(vars_);
  row_.resize(model.num_states());
}

const Eigen::VectorXd& GaussianHmmFilter::update(const Eigen::Ref<const Eigen::VectorXd>& x) {
  const Eigen::Index D = means_.cols();
  if (x.size() != D) {
    throw InputError("GaussianHmmFilter::update: x has " + std::to_string(x.size()) +
                     " features, the model has " + std::to_string(D));
  }
  for (Eigen::Index d = 0; d < D; ++d) {
    if (!std::isfinite(x[d])) {
      throw InputError("GaussianHmmFilter::update: x[" + std::to_string(d) + "] is " +
                       std::to_string(x[d]) + "; observations must be finite");
    }
  }
  for (Eigen::Index i = 0; i < means_.rows(); ++i) {
    double q = 0.0;
    for (Eigen::Index d = 0; d < D; ++d) {
      const double z = x[d] - means_(i, d);
      q += z * z / vars_(i, d);
    }
    row_[i] = -0.5 * (log_norm_[i] + q);
  }
  return filter_.update(row_);
}

CategoricalHmmFilter::CategoricalHmmFilter(
    const Hmm& model, const Eigen::Ref<const Eigen::MatrixXd>& emissionprob)
    : filter_(model) {
  check_categorical_params(emissionprob);
  if (emissionprob.rows() != model.num_states()) {
    throw ModelError("CategoricalHmmFilter: emissionprob has " +
                     std::to_string(emissionprob.rows()) + " rows, the HMM has " +
                     std::to_string(model.num_states()) + " states");
  }
  log_emission_ = emissionprob.unaryExpr(&log_mask_zero);
}

const Eigen::VectorXd& CategoricalHmmFilter::update(int symbol) {
  check_symbol(symbol, log_emission_.cols(), filter_.count());
  return filter_.update(log_emission_.col(symbol));
}

}  // namespace hrc::estimation
