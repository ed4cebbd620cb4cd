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
  Eigen::MatrixXd first_products;  // dense P only: P(· | s, a) · V₁ at (s, a), or empty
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

// The dense kernels below read every entry of P once per pass and are bound by memory
// and by the baseline SSE2 this build targets (it must run on any x86-64). GCC compiles
// each twice: for AVX2 + FMA (x86-64-v3) and for the baseline, and picks one at load time
// from what the CPU supports (function multiversioning).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define HRC_DENSE_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define HRC_DENSE_CLONES
#endif

/// Four doubles as one GCC/Clang generic vector: one AVX2 register in the x86-64-v3
/// clone, two SSE2 registers in the baseline one, plain lanes on other targets.
using Lanes4 = double __attribute__((vector_size(32)));
/// The same read from any 8-byte aligned address (numpy's rows need not be 32-aligned).
using UnalignedLanes4 = double __attribute__((vector_size(32), aligned(8)));
#define HRC_LOAD4(p) (*reinterpret_cast<const UnalignedLanes4*>(p))

/// Independent partial sums per pass: lane t takes entries j ≡ t (mod 8), two Lanes4.
constexpr int kLanes = 8;

/// The 8 lanes added pairwise (t + 4, then t + 2, then t + 1).
inline double reduce(const Lanes4& lo, const Lanes4& hi) {
  const Lanes4 x = lo + hi;
  return (x[0] + x[2]) + (x[1] + x[3]);
}

/// Σ_j row[j] v[j] in kLanes partial sums; scan_row's `dot` does exactly this arithmetic,
/// so its products equal these.
HRC_DENSE_CLONES double dense_dot(const double* row, const double* v, int64_t n) {
  Lanes4 lo = {}, hi = {};
  int64_t j = 0;
  for (; j + kLanes <= n; j += kLanes) {
    lo += HRC_LOAD4(row + j) * HRC_LOAD4(v + j);
    hi += HRC_LOAD4(row + j + 4) * HRC_LOAD4(v + j + 4);
  }
  for (int t = 0; j < n; ++j, ++t) (t < 4 ? lo[t] : hi[t - 4]) += row[j] * v[j];
  return reduce(lo, hi);
}

struct RowScan {
  double sum, min, dot;
};

/// One pass over a dense row: its sum and minimum (the row check) and its product with
/// `v` (as dense_dot computes it); then, if `h` is given, h[j] = min(h[j], row[j]) over
/// the row just read (in L1).
HRC_DENSE_CLONES RowScan scan_row(const double* row, const double* v, int64_t n, double* h) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  Lanes4 sum_lo = {}, sum_hi = {}, dot_lo = {}, dot_hi = {};
  Lanes4 min_lo = {kInf, kInf, kInf, kInf}, min_hi = min_lo;
  int64_t j = 0;
  for (; j + kLanes <= n; j += kLanes) {
    const Lanes4 x = HRC_LOAD4(row + j), y = HRC_LOAD4(row + j + 4);
    sum_lo += x, sum_hi += y;
    min_lo = x < min_lo ? x : min_lo, min_hi = y < min_hi ? y : min_hi;
    dot_lo += x * HRC_LOAD4(v + j), dot_hi += y * HRC_LOAD4(v + j + 4);
  }
  for (int t = 0; j < n; ++j, ++t) {
    (t < 4 ? sum_lo[t] : sum_hi[t - 4]) += row[j];
    (t < 4 ? dot_lo[t] : dot_hi[t - 4]) += row[j] * v[j];
    double& low = t < 4 ? min_lo[t] : min_hi[t - 4];
    low = std::min(low, row[j]);
  }
  min_lo = min_hi < min_lo ? min_hi : min_lo;
  const double low = std::min(std::min(min_lo[0], min_lo[2]), std::min(min_lo[1], min_lo[3]));
  if (h != nullptr) {
    for (int64_t k = 0; k < n; ++k) h[k] = row[k] < h[k] ? row[k] : h[k];
  }
  return {reduce(sum_lo, sum_hi), low, reduce(dot_lo, dot_hi)};
}

/// Appends a dense row's non-zeros to inner/value, skipping blocks of zeros.
void append_nonzeros(const double* row, int64_t n, std::vector<int>* inner,
                     std::vector<double>* value) {
  using Block = Eigen::Array<double, 8, 1>;
  const auto keep = [&](int64_t j) {
    if (row[j] != 0.0) inner->push_back(static_cast<int>(j)), value->push_back(row[j]);
  };
  int64_t j = 0;
  for (; j + Block::SizeAtCompileTime <= n; j += Block::SizeAtCompileTime) {
    if (Eigen::Map<const Block>(row + j).abs().maxCoeff() > 0.0) {  // NaN: caught by the sum
      for (int t = 0; t < Block::SizeAtCompileTime; ++t) keep(j + t);
    }
  }
  for (; j < n; ++j) keep(j);
}

/// `v1` is V after sweep 1 (max_a R(s, a)): the pass also takes sweep 2's products
/// P(· | s, a) · v1, kept in `first_products` (S × A) when P stays dense, so that sweep 2
/// reads no P either.
PreparedTransitions prepare(const std::vector<DenseTransition>& p, const Eigen::VectorXd& v1) {
  const int64_t n = p[0].rows();
  PreparedTransitions out;
  // h(j) as a running minimum of the rows, until it is 0 everywhere (checked every
  // kZeroCheck rows: in a mostly-zero P within the first few).
  constexpr int64_t kZeroCheck = 16;
  Eigen::VectorXd h = p[0].row(0).transpose();
  bool h_zero = false;
  bool compact = true;  // still collecting the non-zeros
  size_t stored = 0;
  out.first_products.resize(n, static_cast<Eigen::Index>(p.size()));
  for (size_t a = 0; a < p.size(); ++a) {
    std::vector<int> outer{0}, inner;
    std::vector<double> value;
    if (compact) outer.reserve(n + 1);
    for (int64_t s = 0; s < n; ++s) {
      const double* row = p[a].data() + s * n;
      const RowScan scan = scan_row(row, v1.data(), n, h_zero ? nullptr : h.data());
      out.first_products(s, static_cast<Eigen::Index>(a)) = scan.dot;
      if (compact) {
        append_nonzeros(row, n, &inner, &value);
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
      if (!std::isfinite(scan.sum) || std::abs(scan.sum - 1.0) > kRowTolerance ||
          scan.min < 0.0)
        bad_row(static_cast<int>(a), s, scan.sum);
      if (!h_zero) h_zero = (s + 1) % kZeroCheck == 0 && h.maxCoeff() <= 0.0;
    }
    if (compact) {
      stored += inner.size();
      out.outer.push_back(std::move(outer));
      out.inner.push_back(std::move(inner));
      out.value.push_back(std::move(value));
    }
  }
  out.column_min = h_zero ? Eigen::VectorXd::Zero(n) : h;
  if (compact) {
    out.first_products.resize(0, 0);  // swept as CSR: its own products
    for (size_t a = 0; a < p.size(); ++a) {
      out.csr.push_back({out.outer[a].data(), out.inner[a].data(), out.value[a].data()});
    }
  }
  return out;
}

PreparedTransitions prepare(const std::vector<SparseTransition>& p, const Eigen::VectorXd&) {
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
  // Sweep 1 from V₀ = 0 gives V₁ = max_a R(s, a) exactly (P·0 = 0).
  const Eigen::VectorXd v1 = reward.rowwise().maxCoeff();
  const PreparedTransitions prepared = prepare(p, v1);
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
      return sweep([&](int a, int64_t s) { return dense_dot(p[a].data() + s * ns, x, ns); });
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
    if (it == 2 && prepared.first_products.size() > 0) {  // v_prev is V₁: products known
      variation = sweep([&](int a, int64_t s) { return prepared.first_products(s, a); });
    } else {
      variation = bellman();
    }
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
