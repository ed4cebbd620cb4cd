#include "learning/span_value_iteration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "common/error.h"

namespace hrc::learning {

namespace {

constexpr double kRowTolerance = 1e-9;

void check_shapes(int num_actions, int64_t rows, int64_t cols, int action,
                  const RewardRef& reward) {
  if (rows != cols) {
    throw ModelError("P[" + std::to_string(action) + "] is " + std::to_string(rows) + " x " +
                     std::to_string(cols) + "; each transition matrix must be states x states");
  }
  if (reward.rows() != rows || reward.cols() != num_actions) {
    throw ModelError("R is " + std::to_string(reward.rows()) + " x " +
                     std::to_string(reward.cols()) + "; it must be states x actions (" +
                     std::to_string(rows) + " x " + std::to_string(num_actions) +
                     "), as mdptoolbox takes it");
  }
  if (action == 0 && !reward.allFinite()) throw ModelError("R has non-finite entries");
}

void bad_row(int action, int64_t state, double sum) {
  throw ModelError("row " + std::to_string(state) + " of P[" + std::to_string(action) +
                   "] sums to " + std::to_string(sum) +
                   " (or holds a negative or non-finite entry); every row of P must be a "
                   "probability distribution");
}

void validate_matrix(const DenseTransition& p, int action) {
  for (int64_t s = 0; s < p.rows(); ++s) {
    const auto row = p.row(s);
    const double sum = row.sum();
    if (!std::isfinite(sum) || std::abs(sum - 1.0) > kRowTolerance || row.minCoeff() < 0.0)
      bad_row(action, s, sum);
  }
}

void validate_matrix(const SparseTransition& p, int action) {
  const int* outer = p.outerIndexPtr();
  const double* values = p.valuePtr();
  for (int64_t s = 0; s < p.rows(); ++s) {
    double sum = 0.0;
    bool negative = false;
    for (int k = outer[s]; k < outer[s + 1]; ++k) {
      sum += values[k];
      negative |= values[k] < 0.0;
    }
    if (!std::isfinite(sum) || std::abs(sum - 1.0) > kRowTolerance || negative)
      bad_row(action, s, sum);
  }
}

/// h(j) = min over (s, a) of P(j | s, a): Puterman's Theorem 6.6.6 term, row by row
/// (contiguous in a row-major matrix).
Eigen::VectorXd column_minimum(const std::vector<DenseTransition>& p) {
  Eigen::RowVectorXd h = p[0].row(0);
  for (const auto& m : p) {
    for (int64_t s = 0; s < m.rows(); ++s) h = h.cwiseMin(m.row(s));
  }
  return h.transpose();
}

Eigen::VectorXd column_minimum(const std::vector<SparseTransition>& p) {
  const int64_t n = p[0].rows();
  Eigen::VectorXd h = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  for (const auto& m : p) {
    Eigen::VectorXi count = Eigen::VectorXi::Zero(n);
    for (int64_t s = 0; s < n; ++s) {
      for (SparseTransition::InnerIterator it(m, s); it; ++it) {
        ++count(it.col());
        h(it.col()) = std::min(h(it.col()), it.value());
      }
    }
    for (int64_t j = 0; j < n; ++j) {
      if (count(j) < n) h(j) = 0.0;  // an absent entry is a zero
    }
  }
  return h;
}

double span(const Eigen::VectorXd& v) { return v.maxCoeff() - v.minCoeff(); }

template <typename Matrix>
ValueIterationResult solve(const std::vector<Matrix>& p, const RewardRef& reward,
                           const SpanValueIterationParams& params) {
  params.validate();
  const int na = static_cast<int>(p.size());
  if (na == 0) throw ModelError("value_iteration needs at least one action (P is empty)");
  for (int a = 0; a < na; ++a) {
    check_shapes(na, p[a].rows(), p[a].cols(), a, reward);
    if (p[a].rows() != p[0].rows()) {
      throw ModelError("P[" + std::to_string(a) + "] has " + std::to_string(p[a].rows()) +
                       " states but P[0] has " + std::to_string(p[0].rows()));
    }
    validate_matrix(p[a], a);
  }
  const int64_t ns = p[0].rows();
  const double gamma = params.gamma;
  const double thresh = gamma < 1.0 ? params.epsilon * (1.0 - gamma) / gamma : params.epsilon;

  ValueIterationResult result;
  result.q.resize(ns, na);
  result.policy.assign(ns, 0);
  Eigen::VectorXd v = Eigen::VectorXd::Zero(ns), v_prev(ns), pv(ns);
  auto sweep = [&]() {
    for (int a = 0; a < na; ++a) {
      pv.noalias() = p[a] * v_prev;
      result.q.col(a) = reward.col(a) + gamma * pv;
    }
    for (int64_t s = 0; s < ns; ++s) {
      int best = 0;
      for (int a = 1; a < na; ++a) {
        if (result.q(s, a) > result.q(s, best)) best = a;
      }
      result.policy[s] = best;
      v(s) = result.q(s, best);
    }
  };

  int cap = params.max_iterations;
  if (gamma < 1.0) {
    // mdptoolbox ValueIteration._boundIter (Puterman Proposition 6.6.5).
    const double k = 1.0 - column_minimum(p).sum();
    const double first_span = span(reward.rowwise().maxCoeff());
    const double bound = std::ceil(std::log(thresh / first_span) / std::log(gamma * k));
    if (std::isfinite(bound) && bound >= 1.0 && bound < cap) cap = static_cast<int>(bound);
  }
  // paper 000 §V.A: Bellman optimality sweeps; mdptoolbox's span stopping rule.
  double variation = std::numeric_limits<double>::infinity();
  int it = 0;
  while (true) {
    ++it;
    v_prev = v;
    sweep();
    variation = span(v - v_prev);
    if (variation < thresh || it >= cap) break;
  }
  result.value = v;
  result.iterations = it;
  result.residual = variation;
  return result;
}

}  // namespace

void SpanValueIterationParams::validate() const {
  if (!(gamma > 0.0 && gamma <= 1.0)) {
    throw ModelError("gamma " + std::to_string(gamma) + " must be in (0, 1]");
  }
  if (!(epsilon > 0.0) || !std::isfinite(epsilon)) {
    throw ModelError("epsilon " + std::to_string(epsilon) + " must be finite and > 0");
  }
  if (max_iterations < 1) {
    throw ModelError("max_iterations " + std::to_string(max_iterations) + " must be >= 1");
  }
}

std::string SpanValueIterationParams::to_string() const {
  std::ostringstream os;
  os << "SpanValueIterationParams(gamma=" << gamma << ", epsilon=" << epsilon
     << ", max_iterations=" << max_iterations << ")";
  return os.str();
}

ValueIterationResult value_iteration(const std::vector<DenseTransition>& transition,
                                     const RewardRef& reward,
                                     const SpanValueIterationParams& params) {
  return solve(transition, reward, params);
}

ValueIterationResult value_iteration(const std::vector<SparseTransition>& transition,
                                     const RewardRef& reward,
                                     const SpanValueIterationParams& params) {
  return solve(transition, reward, params);
}

}  // namespace hrc::learning
