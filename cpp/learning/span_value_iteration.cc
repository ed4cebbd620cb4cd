#include "learning/span_value_iteration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <type_traits>
#include <utility>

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

/// One action's transition rows in CSR form (scipy's arrays, or our compaction of a
/// mostly-zero dense matrix).
struct CsrRows {
  const int* outer;
  const int* inner;
  const double* value;
};

/// What one pass over P yields: rows checked, Puterman's h(j) = min over (s, a) of
/// P(j | s, a) (Theorem 6.6.6), and P as CSR rows where that is the cheaper form to sweep.
struct PreparedTransitions {
  Eigen::VectorXd column_min;
  std::vector<CsrRows> csr;  // empty: sweep the dense rows
  // Storage of a dense P compacted to CSR.
  std::vector<std::vector<int>> outer, inner;
  std::vector<std::vector<double>> value;
};

/// A dense P is swept as CSR when at most this share of its entries are non-zero: a
/// stored non-zero (8 + 4 bytes, gathered) costs about what 4 dense entries (streamed) do.
constexpr double kCsrMaxDensity = 0.25;

/// h(j) of CSR rows: the columns j with h(j) > 0 so far, and h there. Once none remain,
/// h ≡ 0 and later rows need not be looked at (the usual case: a row without j is enough).
class SparseColumnMinimum {
 public:
  explicit SparseColumnMinimum(int64_t n) : h_(Eigen::VectorXd::Zero(n)) {}
  bool done() const { return started_ && candidates_.empty(); }
  /// A sparse row: its columns `inner[0..n)` with values; absent columns are zeros.
  void sparse_row(const int* inner, const double* value, int n, Eigen::VectorXd& scratch) {
    if (!started_) {
      for (int k = 0; k < n; ++k) {
        if (value[k] > 0.0) candidates_.push_back(inner[k]);
        h_(inner[k]) = value[k];
      }
      started_ = true;
    }
    // scratch holds this row densely at the candidate columns (0 elsewhere).
    for (int k = 0; k < n; ++k) scratch(inner[k]) = value[k];
    keep_if([&](int64_t j) { return scratch(j); });
    for (int k = 0; k < n; ++k) scratch(inner[k]) = 0.0;
  }
  Eigen::VectorXd take() {
    Eigen::VectorXd h = Eigen::VectorXd::Zero(h_.size());
    for (const int64_t j : candidates_) h(j) = h_(j);
    return h;
  }

 private:
  template <typename Get>
  void keep_if(Get get) {
    size_t kept = 0;
    for (const int64_t j : candidates_) {
      h_(j) = std::min(h_(j), get(j));
      if (h_(j) > 0.0) candidates_[kept++] = j;
    }
    candidates_.resize(kept);
  }
  Eigen::VectorXd h_;
  std::vector<int64_t> candidates_;
  bool started_ = false;
};

struct RowScan {
  double sum, min;
};

/// Sum and minimum of a dense row in one pass and, if `inner` is given, its non-zeros
/// appended to inner/value. Fixed blocks of 8 (Eigen packets of the baseline instruction
/// set); a block is searched for its non-zeros only if its largest |entry| is > 0.
/// (numpy's BLAS picks AVX kernels at run time; this build must run on any x86-64.)
RowScan scan_row(const double* row, int64_t n, std::vector<int>* inner,
                 std::vector<double>* value) {
  using Block = Eigen::Array<double, 8, 1>;
  Block sum = Block::Zero(), min = Block::Constant(std::numeric_limits<double>::infinity());
  const auto keep = [&](int64_t j) {
    if (row[j] != 0.0) inner->push_back(static_cast<int>(j)), value->push_back(row[j]);
  };
  int64_t j = 0;
  for (; j + Block::SizeAtCompileTime <= n; j += Block::SizeAtCompileTime) {
    const Eigen::Map<const Block> x(row + j);
    sum += x;
    min = min.min(x);
    if (inner == nullptr) continue;
    if (x.abs().maxCoeff() > 0.0) {  // a NaN is caught by the row's sum
      for (int t = 0; t < Block::SizeAtCompileTime; ++t) keep(j + t);
    }
  }
  RowScan out{sum.sum(), min.minCoeff()};
  for (; j < n; ++j) {
    out.sum += row[j];
    out.min = std::min(out.min, row[j]);
    if (inner != nullptr) keep(j);
  }
  return out;
}

PreparedTransitions prepare(const std::vector<DenseTransition>& p) {
  const int64_t n = p[0].rows();
  PreparedTransitions out;
  // h(j) as a running minimum of the rows, until it is 0 everywhere (checked every
  // kZeroCheck rows: in a mostly-zero P within the first few).
  constexpr int64_t kZeroCheck = 16;
  Eigen::RowVectorXd h = p[0].row(0);
  bool h_zero = false;
  bool compact = true;  // still collecting the non-zeros
  size_t stored = 0;
  for (size_t a = 0; a < p.size(); ++a) {
    std::vector<int> outer{0}, inner;
    std::vector<double> value;
    if (compact) outer.reserve(n + 1);
    for (int64_t s = 0; s < n; ++s) {
      const RowScan scan = scan_row(p[a].data() + s * n, n, compact ? &inner : nullptr, &value);
      const double sum = scan.sum;
      const bool negative = scan.min < 0.0;
      if (compact) {
        outer.push_back(static_cast<int>(inner.size()));
        // Denser than kCsrMaxDensity over the rows so far (one row of slack): sweep dense.
        const auto rows_seen = static_cast<double>(a * n + s + 1);
        if (static_cast<double>(stored + inner.size()) >
            kCsrMaxDensity * rows_seen * static_cast<double>(n) + static_cast<double>(n)) {
          compact = false;
          out.outer.clear(), out.inner.clear(), out.value.clear();
          std::vector<int>().swap(inner);
          std::vector<double>().swap(value);
        }
      }
      if (!std::isfinite(sum) || std::abs(sum - 1.0) > kRowTolerance || negative)
        bad_row(static_cast<int>(a), s, sum);
      if (!h_zero) {
        h = h.cwiseMin(p[a].row(s));
        h_zero = (s + 1) % kZeroCheck == 0 && h.maxCoeff() <= 0.0;
      }
    }
    if (compact) {
      stored += inner.size();
      out.outer.push_back(std::move(outer));
      out.inner.push_back(std::move(inner));
      out.value.push_back(std::move(value));
    }
  }
  out.column_min = h_zero ? Eigen::VectorXd::Zero(n) : Eigen::VectorXd(h.transpose());
  if (compact) {
    for (size_t a = 0; a < p.size(); ++a) {
      out.csr.push_back({out.outer[a].data(), out.inner[a].data(), out.value[a].data()});
    }
  }
  return out;
}

PreparedTransitions prepare(const std::vector<SparseTransition>& p) {
  const int64_t n = p[0].rows();
  PreparedTransitions out;
  SparseColumnMinimum h(n);
  Eigen::VectorXd scratch = Eigen::VectorXd::Zero(n);
  for (size_t a = 0; a < p.size(); ++a) {
    const int* outer = p[a].outerIndexPtr();
    const int* inner = p[a].innerIndexPtr();
    const double* values = p[a].valuePtr();
    for (int64_t s = 0; s < n; ++s) {
      double sum = 0.0;
      bool negative = false;
      for (int k = outer[s]; k < outer[s + 1]; ++k) {
        sum += values[k];
        negative |= values[k] < 0.0;
      }
      if (!std::isfinite(sum) || std::abs(sum - 1.0) > kRowTolerance || negative)
        bad_row(static_cast<int>(a), s, sum);
      if (!h.done()) h.sparse_row(inner + outer[s], values + outer[s], outer[s + 1] - outer[s],
                                  scratch);
    }
    out.csr.push_back({outer, inner, values});
  }
  out.column_min = h.take();
  return out;
}

double span(const Eigen::VectorXd& v) { return v.maxCoeff() - v.minCoeff(); }

/// Σ_s′ P(s′ | s, a) v(s′) over one CSR row, two sums for instruction-level parallelism.
double row_dot(const CsrRows& m, int64_t s, const double* v) {
  double even = 0.0, odd = 0.0;
  int k = m.outer[s];
  const int end = m.outer[s + 1];
  for (; k + 1 < end; k += 2) {
    even += m.value[k] * v[m.inner[k]];
    odd += m.value[k + 1] * v[m.inner[k + 1]];
  }
  if (k < end) even += m.value[k] * v[m.inner[k]];
  return even + odd;
}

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
  }
  const PreparedTransitions prepared = prepare(p);
  const int64_t ns = p[0].rows();
  const double gamma = params.gamma;
  const double thresh = gamma < 1.0 ? params.epsilon * (1.0 - gamma) / gamma : params.epsilon;

  ValueIterationResult result;
  result.q.resize(ns, na);
  result.policy.assign(ns, 0);
  Eigen::VectorXd v(ns), v_prev(ns);
  // One Bellman sweep from v_prev into v, q and policy, all actions of a state together;
  // returns span(v − v_prev).
  const auto sweep = [&](const auto& expected_next_value) {
    double low = std::numeric_limits<double>::infinity(), high = -low;
    for (int64_t s = 0; s < ns; ++s) {
      int best = 0;
      double best_q = 0.0;
      for (int a = 0; a < na; ++a) {
        const double qa = reward(s, a) + gamma * expected_next_value(a, s);
        result.q(s, a) = qa;
        if (a == 0 || qa > best_q) best_q = qa, best = a;  // lowest index on ties
      }
      result.policy[s] = best;
      v(s) = best_q;
      const double change = best_q - v_prev(s);
      low = std::min(low, change);
      high = std::max(high, change);
    }
    return high - low;
  };
  const auto bellman = [&]() {
    const double* x = v_prev.data();
    if (!prepared.csr.empty()) {
      return sweep([&](int a, int64_t s) { return row_dot(prepared.csr[a], s, x); });
    }
    if constexpr (std::is_same_v<Matrix, DenseTransition>) {
      return sweep([&](int a, int64_t s) { return p[a].row(s).dot(v_prev.transpose()); });
    }
    return 0.0;  // a CSR input is always swept as CSR
  };

  int cap = params.max_iterations;
  // Sweep 1 from V₀ = 0 is Q = R (P·0 = 0 exactly): mdptoolbox's first sweep, without P.
  v.setZero();
  std::swap(v, v_prev);
  double variation = sweep([](int, int64_t) { return 0.0; });
  if (gamma < 1.0) {
    // mdptoolbox ValueIteration._boundIter (Puterman Proposition 6.6.5).
    const double k = 1.0 - prepared.column_min.sum();
    const double first_span = span(reward.rowwise().maxCoeff());
    const double bound = std::ceil(std::log(thresh / first_span) / std::log(gamma * k));
    if (std::isfinite(bound) && bound >= 1.0 && bound < cap) cap = static_cast<int>(bound);
  }
  // paper 000 §V.A: Bellman optimality sweeps; mdptoolbox's span stopping rule.
  int it = 1;
  while (variation >= thresh && it < cap) {
    ++it;
    std::swap(v, v_prev);
    variation = bellman();
  }
  result.value = std::move(v);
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
