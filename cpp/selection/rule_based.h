#pragma once
/// @file The rule-based task selector of paper 000 §IV (after its ref. [11]).
///
/// paper 000 §IV: "The robot's task selection is based on the safety of the worker as
/// the first priority. Tasks to be executed at the SKT where the worker is working and
/// the SKT obtained from the task process estimation results are considered as tasks that
/// may conflict with the worker and are excluded from the executable tasks. Then, based on
/// the number of times each task is executed and the number of times each SKT is accessed
/// by workers, the tasks are prioritized and the task with the highest priority is
/// selected [11]. If the SKT that the worker is accessing and the SKT estimated to work
/// next are the same, the robot waits as a human error. It also waits when there is no
/// executable task."
///
/// The exact rule implemented, in order:
///  1. Human error. If the estimator flagged one, or current SKT = estimated-next SKT
///     (both known), wait (`human_error` true).
///  2. Safety exclusion. A task is not executable if its station (task_station) is the
///     station of the current SKT or of the estimated-next SKT, if the robot cannot run
///     it now (robot_can_run), or — only with min_clearance_m > 0 and distances given —
///     if the wrist is closer than min_clearance_m to its station (an extra margin, not
///     in the paper; off by default).
///  3. Need. need(t) = Σ accesses of the SKTs at station(t) − executions of t
///     (executions include a task running now). Each worker visit to WS1 uses blocks and
///     a container; each visit to WS3/WS4 leaves a product there; need counts what the
///     robot still owes for those visits. priority(t) = need(t).
///  4. Choice. The executable task with the largest need > 0; ties go to the task that
///     comes first in `tie_order` (default 1, 2, 3, 4). No executable task, or no
///     executable task with need > 0: wait.
/// Deterministic: the same inputs and history give the same decision.

#include <array>
#include <optional>
#include <string>

#include "selection/selector.h"

namespace hrc::selection {

/// Parameters of the rule-based selector.
struct RuleBasedParams {
  /// Tasks excluded when the wrist is closer than this to their station [m]; 0 = off
  /// (paper 000 §IV uses only the SKT exclusions).
  double min_clearance_m = 0.0;
  /// Tie break: the task listed first wins. A permutation of 1..4.
  std::array<int, kNumTasks> tie_order{1, 2, 3, 4};

  /// Throws ModelError for a negative or non-finite clearance or a tie order that is not
  /// a permutation of 1..4.
  void validate() const;
  std::string to_string() const;
};

/// paper 000 §IV. Keeps the decision counter and how often each task was executed.
class RuleBasedSelector final : public Selector {
 public:
  explicit RuleBasedSelector(const RuleBasedParams& params = {});

  /// Applies the rule in the file comment. Throws InputError for invalid input or a
  /// utime earlier than the previous decision's.
  Decision decide(const SelectionInput& input) override;
  /// Marks `task` as running; it counts as executed from now on. Throws InputError for
  /// kWait or while another task is running (call on_task_done first).
  void on_task_started(Task task, int64_t utime) override;
  /// Ends the running task. A completed task stays counted; an aborted one is uncounted.
  /// A completed task that was never started is counted. Throws InputError for kWait or
  /// a task other than the running one.
  void on_task_done(Task task, int64_t utime, bool completed = true) override;
  Mode mode() const override { return Mode::kRuleBased; }

  /// Executions of each task 1..4 (index t − 1), a running task included [-].
  std::array<int64_t, kNumTasks> executed_counts() const;
  /// The task running now, if any.
  std::optional<Task> running() const { return running_; }
  /// Decisions made so far.
  int64_t num_decisions() const { return last_decision_id_; }
  const RuleBasedParams& params() const { return params_; }

  /// The rule applied to `input` with the given executed counts, without side effects;
  /// decision_id and mode are left 0 / kRuleBased. For selectors that build on §IV
  /// (training mode uses the rule-based choice, §V.B).
  static Decision apply_rule(const SelectionInput& input,
                             const std::array<int64_t, kNumTasks>& executed,
                             const RuleBasedParams& params);

 private:
  RuleBasedParams params_;
  std::array<int64_t, kNumTasks> done_{};
  std::optional<Task> running_;
  int64_t last_decision_id_ = 0;
  int64_t last_utime_ = INT64_MIN;
};

}  // namespace hrc::selection
