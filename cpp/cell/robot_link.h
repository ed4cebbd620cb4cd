#pragma once
/// @file The robot's task protocol on HRC_ROBOT_CMD / HRC_ROBOT_STATE, as every side that
/// commands or watches the robot reads it (production code: nothing of the simulated
/// world). robot_state_t.task is T while task T runs, 0 when idle, and −T once when T
/// failed part-way (not done).

#include <cstdint>
#include <optional>

#include <hrc/robot_state_t.hpp>
#include <hrc/selection_decision_t.hpp>

#include "common/cell.h"

namespace hrc::cell {

/// A robot task that ended: which, and whether it was done (false: failed or lost).
struct TaskEnd {
  Task task = Task::kWait;
  bool completed = false;
};

/// Decides when the robot may be given a new task: after a command, wait until the
/// robot reports it running and then idle again, done or failed (or until
/// @p start_timeout_us [us] passes without it starting: the command is taken as lost).
class CommandGate {
 public:
  explicit CommandGate(int64_t start_timeout_us = 2000000) : timeout_us_(start_timeout_us) {}
  /// A command for @p task was sent at @p utime [us].
  void commanded(Task task, int64_t utime);
  /// Feeds a robot state. Returns the commanded task once it has ended: completed when
  /// the robot went idle, not completed when it reported the task as failed (−T).
  std::optional<TaskEnd> update(const hrc::robot_state_t& state);
  /// True when no command is outstanding at @p utime [us]; a command that never
  /// started is dropped here and reported through @p lost.
  bool idle(int64_t utime, std::optional<Task>* lost = nullptr);

 private:
  int64_t timeout_us_;
  std::optional<Task> commanded_;
  int64_t commanded_utime_ = 0;
  bool started_ = false;
};

/// Fills the fixed part of a selection_decision_t (num_tasks, arrays).
hrc::selection_decision_t make_decision_msg(int64_t utime, int64_t id, int8_t mode, Task task);

}  // namespace hrc::cell
