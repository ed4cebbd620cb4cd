#pragma once
/// @file The online task-process estimator (paper 000 §III.C, §IV): which SKT the worker
/// will work at next, how long the current work will take, and whether the last access
/// was a human error.

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

#include "estimation/hmm.h"
#include "estimation/markov.h"
#include "estimation/work_time.h"

namespace hrc::estimation {

/// One task-process estimate; fields are those of lcmtypes/hrc/task_estimate_t.lcm.
struct TaskEstimate {
  int64_t utime = 0;        ///< time of the estimate [us].
  int current_skt = -1;     ///< SKT the worker is in, -1 if none.
  int previous_skt = -1;    ///< SKT of the previous completed access, -1 if none.
  int work_time_class = -1; ///< predicted class of the current access, or the class of
                            ///< the last one between SKTs; 0 = under threshold; -1 none.
  double elapsed_s = 0.0;   ///< time in the current SKT so far [s]; 0 between SKTs.
  double expected_work_time_s = 0.0;  ///< HMM expected work time [s] at current_skt (at
                                      ///< estimated_next_skt between SKTs); NaN if that
                                      ///< SKT has no HMM or no SKT is known.
  bool human_error = false;   ///< the last access ended under its threshold.
  int estimated_next_skt = -1;  ///< argmax of next_skt_prob, -1 if unknown.
  Eigen::VectorXd next_skt_prob;  ///< (K) P(next SKT | current, previous, class) [-].
  /// (K) completed accesses of each SKT so far: exits at or over the SKT's threshold,
  /// consecutive repeats of one SKT counted once; human errors never count [-].
  std::vector<int64_t> completed_accesses;
};

/// Online estimator driven by the access tracker's enter/exit events.
///
/// Semantics (paper 000 §III.C, §IV):
/// - In SKT k (after on_enter), the work-time class is predicted as the larger of the
///   class of the HMM's expected work time at k and the class of the time elapsed so far
///   (at least 1 when k has no HMM: the access is assumed to be completed), and the
///   next-SKT distribution is ConditionalMarkov::next_distribution(k, prev, class), prev
///   being the SKT of the last completed access before k.
/// - On exit from k with a work time under k's threshold (class 0): human_error = true and
///   the process does not transition: the estimated next SKT is k itself (the worker will
///   redo it; next_skt_prob is one-hot at k) and prev is unchanged.
/// - Back in k after that error (the redo), the worker is where the estimate says they
///   work next: while the redo's elapsed time is still under k's threshold, the estimated
///   next SKT stays k and human_error stays set, so current = estimated next (§IV: "the
///   robot waits as a human error"). Past the threshold the redo is real work.
/// - Otherwise the process moves on: prev = k, and k's work-time HMM filter is updated
///   with log(duration); k's completed-access count grows unless k == prev (a repeat).
/// - Between SKTs the estimate is the distribution from the last completed access
///   (next_distribution(k, prev before k, class of that access)); current_skt = -1.
/// - Re-entering the SKT of the last completed access continues that access (consecutive
///   repeats are one access, as in ConditionalMarkov::fit): its context prev is kept.
/// - Before any completed access and outside every SKT, next_skt_prob is uniform and
///   estimated_next_skt is -1.
/// Times must not go backwards; exits must match the SKT entered.
class TaskProcessEstimator {
 public:
  /// @param markov transition model over K SKTs and C classes;
  /// @param classes work-time classes of the same K SKTs, num_classes() == C;
  /// @param work_time_hmms K entries, std::nullopt where an SKT has no HMM.
  /// @throws ModelError if the sizes disagree or an HMM is invalid.
  TaskProcessEstimator(ConditionalMarkov markov, WorkTimeClasses classes,
                       std::vector<std::optional<WorkTimeHmm>> work_time_hmms);

  /// The worker's wrist entered SKT `skt` at `utime` [us].
  /// @throws InputError on a bad SKT, time going backwards, or a missing exit.
  TaskEstimate on_enter(int64_t utime, int skt);

  /// The worker left SKT `skt` at `utime` [us] after working `duration_s` [s] in it.
  /// @throws InputError on a bad SKT or duration, time going backwards, or an exit from
  /// an SKT that was not entered.
  TaskEstimate on_exit(int64_t utime, int skt, double duration_s);

  /// The estimate at `utime` [us] (>= the last event's time) without changing state.
  TaskEstimate estimate(int64_t utime) const;

  /// Forgets the work so far (start of a new task); models and fitted parameters stay.
  void reset();

  /// Number of SKTs K.
  int num_skts() const { return markov_.num_skts(); }
  /// The transition model.
  const ConditionalMarkov& markov() const { return markov_; }
  /// The work-time classes.
  const WorkTimeClasses& classes() const { return classes_; }
  /// Expected work time [s] of the next access of `skt` from its HMM filter; NaN if the
  /// SKT has no HMM.
  double expected_work_time(int skt) const;

 private:
  void check_event(int64_t utime, int skt, const char* what) const;
  Eigen::VectorXd one_hot(int skt) const;
  static int argmax(const Eigen::VectorXd& p);

  ConditionalMarkov markov_;
  WorkTimeClasses classes_;
  std::vector<std::optional<WorkTimeHmm>> hmms_;
  std::vector<std::optional<GaussianHmmFilter>> filters_;

  int64_t last_utime_ = 0;
  bool any_event_ = false;
  int current_ = -1;           // SKT entered, -1 between SKTs
  int64_t enter_utime_ = 0;    // [us]
  int context_prev_ = -1;      // prev used while in current_
  int prev_ = -1;              // last completed access
  int prev_before_ = -1;       // completed access before prev_
  int last_class_ = -1;        // class of the access at prev_
  bool human_error_ = false;
  int error_skt_ = -1;         // SKT of the last access if it was a human error
  bool redo_ = false;          // in error_skt_ again after the error
  std::vector<int64_t> completed_;  // completed accesses per SKT
};

}  // namespace hrc::estimation
