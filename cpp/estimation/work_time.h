#pragma once
/// @file Work-time models of paper 000 §III.C: the work-time classes of each SKT (the
/// first boundary is the human-error threshold) and the Gaussian HMM of log work time.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "estimation/hmm.h"

namespace hrc::estimation {

/// Gaussian HMM of the log work time [log s] of successive accesses of one SKT (hmmlearn
/// GaussianHMM, covariance_type "diag", one feature). Hidden states are work regimes
/// (e.g. 7- or 13-block assemblies, paper 000 §VI.A).
struct WorkTimeHmm {
  Hmm hmm;                ///< start and transition probabilities over N regimes.
  Eigen::VectorXd means;  ///< (N) mean log work time per regime [log s].
  Eigen::VectorXd vars;   ///< (N) variance of log work time per regime [(log s)²], > 0.

  /// @throws ModelError if the shapes disagree or a variance is not finite and > 0.
  void validate() const;

  /// Expected work time under a regime distribution p (N):
  /// Σ_j p_j exp(μ_j + σ²_j / 2) [s] (the log-normal mean).
  /// @throws InputError if p has the wrong size or is not a distribution.
  double expected_work_time(const Eigen::VectorXd& state_dist) const;

  /// Parameters as text (bound as `__repr__`).
  std::string to_string() const;
};

/// Work-time classes per SKT (paper 000 §III.C): ascending boundaries [s]; the first is
/// the human-error threshold. The class of a work time d is the number of boundaries
/// <= d, so class 0 is a work time under the threshold (a human error).
class WorkTimeClasses {
 public:
  /// @param edges edges[k] = ascending, positive, finite boundaries of SKT k [s]; each
  /// SKT has at least one (its threshold). @throws ModelError naming the SKT and edge.
  explicit WorkTimeClasses(std::vector<std::vector<double>> edges);

  /// Class of work time `duration_s` [s] at SKT `skt`: number of edges <= duration.
  /// @throws InputError on a bad SKT index or a NaN / negative duration.
  int classify(int skt, double duration_s) const;

  /// Human-error threshold of SKT `skt` [s] (its first edge).
  double threshold(int skt) const;

  /// 1 + the largest number of edges of any SKT.
  int num_classes() const { return num_classes_; }

  /// Number of SKTs K.
  int num_skts() const { return static_cast<int>(edges_.size()); }

  /// The boundaries [s], as given.
  const std::vector<std::vector<double>>& edges() const { return edges_; }

  /// Boundaries as text (bound as `__repr__`).
  std::string to_string() const;

 private:
  void check_skt(int skt, const char* what) const;
  std::vector<std::vector<double>> edges_;
  int num_classes_ = 0;
};

}  // namespace hrc::estimation
