#include "estimation/work_time.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "common/error.h"

namespace hrc::estimation {

void WorkTimeHmm::validate() const {
  const Eigen::Index n = hmm.num_states();
  if (means.size() != n || vars.size() != n) {
    throw ModelError("WorkTimeHmm: means has " + std::to_string(means.size()) +
                     " and vars " + std::to_string(vars.size()) + " entries, the HMM has " +
                     std::to_string(n) + " states; pass one per state");
  }
  for (Eigen::Index j = 0; j < n; ++j) {
    if (!std::isfinite(means[j])) {
      throw ModelError("WorkTimeHmm: means[" + std::to_string(j) + "] is not finite");
    }
    if (!std::isfinite(vars[j]) || !(vars[j] > 0.0)) {
      throw ModelError("WorkTimeHmm: vars[" + std::to_string(j) + "] is " +
                       std::to_string(vars[j]) + "; variances must be finite and > 0");
    }
  }
}

// paper 000 §III.C: the HMM's work-time estimate; log work time is Gaussian per regime,
// so the work time is log-normal with mean exp(μ + σ²/2).
double WorkTimeHmm::expected_work_time(const Eigen::VectorXd& state_dist) const {
  const Eigen::Index n = hmm.num_states();
  if (state_dist.size() != n) {
    throw InputError("WorkTimeHmm::expected_work_time: state_dist has " +
                     std::to_string(state_dist.size()) + " entries, the HMM has " +
                     std::to_string(n) + " states");
  }
  double sum = 0.0, out = 0.0;
  for (Eigen::Index j = 0; j < n; ++j) {
    const double p = state_dist[j];
    if (!std::isfinite(p) || p < 0.0) {
      throw InputError("WorkTimeHmm::expected_work_time: state_dist[" + std::to_string(j) +
                       "] is " + std::to_string(p) +
                       "; pass a probability distribution over the regimes");
    }
    sum += p;
    out += p * std::exp(means[j] + 0.5 * vars[j]);
  }
  if (std::abs(sum - 1.0) > 1e-6) {
    throw InputError("WorkTimeHmm::expected_work_time: state_dist sums to " +
                     std::to_string(sum) + ", not 1; normalise it");
  }
  return out;
}

std::string WorkTimeHmm::to_string() const {
  std::ostringstream s;
  s.precision(6);
  s << "WorkTimeHmm(" << hmm.to_string() << ", means=[";
  for (Eigen::Index j = 0; j < means.size(); ++j) s << (j ? ", " : "") << means[j];
  s << "], vars=[";
  for (Eigen::Index j = 0; j < vars.size(); ++j) s << (j ? ", " : "") << vars[j];
  s << "])";
  return s.str();
}

WorkTimeClasses::WorkTimeClasses(std::vector<std::vector<double>> edges)
    : edges_(std::move(edges)) {
  if (edges_.empty()) {
    throw ModelError("WorkTimeClasses: no SKTs; pass one list of boundaries per SKT");
  }
  size_t max_edges = 0;
  for (size_t k = 0; k < edges_.size(); ++k) {
    const auto& e = edges_[k];
    if (e.empty()) {
      throw ModelError("WorkTimeClasses: SKT " + std::to_string(k) +
                       " has no boundaries; each SKT needs at least its human-error "
                       "threshold [s]");
    }
    for (size_t i = 0; i < e.size(); ++i) {
      if (!std::isfinite(e[i]) || !(e[i] > 0.0)) {
        throw ModelError("WorkTimeClasses: SKT " + std::to_string(k) + " boundary " +
                         std::to_string(i) + " is " + std::to_string(e[i]) +
                         "; boundaries must be finite and > 0 [s]");
      }
      if (i > 0 && !(e[i] > e[i - 1])) {
        throw ModelError("WorkTimeClasses: SKT " + std::to_string(k) + " boundaries " +
                         std::to_string(i - 1) + " and " + std::to_string(i) + " (" +
                         std::to_string(e[i - 1]) + ", " + std::to_string(e[i]) +
                         ") are not strictly ascending; sort them");
      }
    }
    max_edges = std::max(max_edges, e.size());
  }
  num_classes_ = static_cast<int>(max_edges) + 1;
}

void WorkTimeClasses::check_skt(int skt, const char* what) const {
  if (skt < 0 || skt >= num_skts()) {
    throw InputError(std::string("WorkTimeClasses::") + what + ": SKT " +
                     std::to_string(skt) + " is outside [0, " + std::to_string(num_skts()) +
                     ")");
  }
}

// paper 000 §III.C: a work time under the threshold is a human error (class 0).
int WorkTimeClasses::classify(int skt, double duration_s) const {
  check_skt(skt, "classify");
  if (std::isnan(duration_s) || duration_s < 0.0) {
    throw InputError("WorkTimeClasses::classify: duration " + std::to_string(duration_s) +
                     " s is not a work time; pass a non-negative number of seconds");
  }
  const auto& e = edges_[static_cast<size_t>(skt)];
  return static_cast<int>(std::upper_bound(e.begin(), e.end(), duration_s) - e.begin());
}

double WorkTimeClasses::threshold(int skt) const {
  check_skt(skt, "threshold");
  return edges_[static_cast<size_t>(skt)].front();
}

std::string WorkTimeClasses::to_string() const {
  std::ostringstream s;
  s.precision(6);
  s << "WorkTimeClasses(num_skts=" << num_skts() << ", num_classes=" << num_classes_
    << ", edges=[";
  for (size_t k = 0; k < edges_.size(); ++k) {
    s << (k ? ", [" : "[");
    for (size_t i = 0; i < edges_[k].size(); ++i) s << (i ? ", " : "") << edges_[k][i];
    s << "]";
  }
  s << "])";
  return s.str();
}

}  // namespace hrc::estimation
