#include "cell/robot_link.h"

namespace hrc::cell {

void CommandGate::commanded(Task task, int64_t utime) {
  commanded_ = task;
  commanded_utime_ = utime;
  started_ = false;
}

std::optional<TaskEnd> CommandGate::update(const hrc::robot_state_t& state) {
  if (!commanded_) return std::nullopt;
  const auto t = static_cast<int32_t>(*commanded_);
  if (state.task == t) {
    started_ = true;
    return std::nullopt;
  }
  // A failure is reported as −T, even for a task that failed before it could start.
  const bool failed = state.task == -t;
  if (started_ || failed) {
    const TaskEnd end{*commanded_, !failed};
    commanded_.reset();
    started_ = false;
    return end;
  }
  return std::nullopt;
}

bool CommandGate::idle(int64_t utime, std::optional<Task>* lost) {
  if (lost) lost->reset();
  if (!commanded_) return true;
  if (!started_ && utime - commanded_utime_ > timeout_us_) {
    if (lost) *lost = commanded_;
    commanded_.reset();
    return true;
  }
  return false;
}

hrc::selection_decision_t make_decision_msg(int64_t utime, int64_t id, int8_t mode, Task task) {
  hrc::selection_decision_t m{};
  m.utime = utime;
  m.decision_id = id;
  m.mode = mode;
  m.task = static_cast<int32_t>(task);
  m.current_skt = -1;
  m.estimated_next_skt = -1;
  m.num_tasks = kNumTasks;
  m.executable.assign(kNumTasks, false);
  m.priority.assign(kNumTasks, 0.0);
  return m;
}

}  // namespace hrc::cell
