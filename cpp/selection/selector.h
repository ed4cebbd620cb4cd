#pragma once
/// @file The interface every task selector implements, so the rule-based (§IV), training
/// (§V.B) and after-learning (§V.C) selectors of paper 000 plug in side by side.

#include <cstdint>

#include "common/cell.h"
#include "selection/decision.h"

namespace hrc::selection {

/// A task selector: decides what the robot does next, hears about execution and about
/// the worker's feedback.
class Selector {
 public:
  virtual ~Selector() = default;
  Selector() = default;
  Selector(const Selector&) = delete;
  Selector& operator=(const Selector&) = delete;

  /// The robot is idle: choose its next task. Throws InputError for invalid input.
  virtual Decision decide(const SelectionInput& input) = 0;
  /// The robot started running `task` at `utime` [us].
  virtual void on_task_started(Task task, int64_t utime) = 0;
  /// The robot finished `task` at `utime` [us]; `completed` false if it was aborted.
  virtual void on_task_done(Task task, int64_t utime, bool completed) = 0;
  /// The worker entered a correction. Selectors that do not learn ignore it; those that
  /// do throw InputError for a decision they never made or an invalid task number.
  virtual void on_feedback(const Feedback& feedback) { (void)feedback; }
  /// The situation now (every tick, decided or not): learning selectors close the steps
  /// whose feedback window has passed.
  virtual void observe(const SelectionInput& input) { (void)input; }
  /// The task is over: learning selectors close every open step.
  virtual void finish(const SelectionInput& input) { (void)input; }
  /// The mode stamped on this selector's decisions.
  virtual Mode mode() const = 0;
};

}  // namespace hrc::selection
