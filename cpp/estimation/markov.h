#pragma once
/// @file The conditional Markov model of the worker's task process (paper 000 §III.C):
/// P(next SKT | current SKT, previous SKT, work-time class of the current access).

#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

namespace hrc::estimation {

/// Transition counts over K SKTs and C work-time classes, shape (K + 1, K, C, K):
/// [previous SKT (index K = none), current SKT, work-time class, next SKT], flat
/// row-major. The chain never stays in an SKT (consecutive repeats are one access), so
/// counts with next == current are always 0 and next_distribution() puts 0 there.
/// A previous SKT is passed as -1 (or K) for "none".
class ConditionalMarkov {
 public:
  /// Empty counts. @param num_skts K >= 2; @param num_classes C >= 1;
  /// @param smoothing additive (Laplace) pseudo-count per candidate next SKT, >= 0.
  /// @throws ModelError on invalid sizes or smoothing.
  ConditionalMarkov(int num_skts, int num_classes, double smoothing = 1.0);

  /// From stored counts (the cell-model bundle's `markov.counts`), flat row-major of
  /// shape (K + 1, K, C, K). @throws ModelError on a wrong size, a negative or non-finite
  /// count, or a self-transition count.
  ConditionalMarkov(int num_skts, int num_classes, std::vector<double> counts,
                    double smoothing = 1.0);

  /// Adds one observed transition cur -> next made after an access of class `cls` at
  /// `cur` that followed `prev` (-1 or K = none). @throws InputError on an index out of
  /// range, or next == cur / prev == cur (repeats are one access).
  void add(int prev, int cur, int cls, int next);

  /// Replaces the counts by those of the work logs (paper 000 §III.C). Each sequence is
  /// one log of (SKT, work-time class) accesses in time order. An access of class 0 is a
  /// human error: the process does not transition, so it is removed and the next access
  /// continues from the state before it. Consecutive accesses of the same SKT (also
  /// those left adjacent by a removal) merge into one, keeping the largest class.
  /// @throws InputError naming the sequence and access on a bad index; the counts are
  /// then unchanged.
  void fit(const std::vector<std::vector<std::pair<int, int>>>& sequences);

  /// P(next SKT | cur, prev, cls) (K), 0 at `cur`. With n the counts of the most specific
  /// seen context — (prev, cur, cls), else (cur, cls) summed over prev, else (cur)
  /// summed over prev and class — p(j) = (n_j + s) / (Σ n + s (K - 1)) for j != cur;
  /// uniform over the SKTs != cur when even (cur) is unseen.
  /// @throws InputError on an index out of range.
  Eigen::VectorXd next_distribution(int cur, int prev, int cls) const;

  /// Counts, flat row-major (K + 1, K, C, K).
  const std::vector<double>& counts() const { return counts_; }
  /// Count of one transition (prev -1 or K = none).
  double count(int prev, int cur, int cls, int next) const;

  /// Number of SKTs K.
  int num_skts() const { return num_skts_; }
  /// Number of work-time classes C.
  int num_classes() const { return num_classes_; }
  /// Additive smoothing pseudo-count.
  double smoothing() const { return smoothing_; }

  /// Sizes and total count as text (bound as `__repr__`).
  std::string to_string() const;

 private:
  size_t index(int prev_slot, int cur, int cls, int next) const;
  int prev_slot(int prev, const char* what) const;
  void check_cur(int cur, const char* what) const;
  void check_cls(int cls, const char* what) const;
  void check_sizes() const;

  int num_skts_;
  int num_classes_;
  double smoothing_;
  std::vector<double> counts_;
};

}  // namespace hrc::estimation
