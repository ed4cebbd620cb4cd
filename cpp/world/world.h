#pragma once
/// @file The simulated shop floor (paper 000 §VI.A): the worker and the cell inventory
/// they act on, and the skilled operator who can see both (§VI.B step (1)).
///
/// The simulated worker changes the cell directly (sim::SimulatedWorker::step takes the
/// Cell), so one WorkerComponent owns both and publishes HRC_SKELETON, HRC_CELL and the
/// worker's HRC_FEEDBACK. It reacts to the robot: a robot task that HRC_ROBOT_STATE
/// reports finished is applied to the cell; a decision on HRC_DECISION the operator would
/// not accept may be noticed and corrected with a task number (§V.B).

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include <hrc/robot_state_t.hpp>
#include <hrc/selection_decision_t.hpp>

#include "bus/component.h"
#include "cell/robot_link.h"
#include "sim/inventory.h"
#include "sim/oracle.h"
#include "sim/worker.h"

namespace hrc::world {

/// Parameters of the simulated worker and cell.
struct WorkerParams {
  sim::WorkerProfile profile;   ///< how the worker behaves
  uint64_t seed = 1;            ///< the worker's random streams
  int task_index = 0;           ///< task number in the study (0-based; >= demo_tasks: after demos)
  sim::InventoryParams inventory;  ///< stock and time limit
  double skeleton_rate_hz = 30.0;  ///< camera frame rate [Hz] (paper 000 §III.A: ~30 Hz)
  double cell_period_s = 1.0;   ///< HRC_CELL is published on change and at least this often [s]

  /// Throws ModelError naming the bad field.
  void validate() const;
};

/// Tracks the robot's task from HRC_ROBOT_STATE: a task is finished when the state's task
/// goes from T != 0 back to 0; a state with task −T reports that T failed (not finished).
class RobotTaskWatcher {
 public:
  /// Feeds one robot state; returns the task that just finished, if any.
  std::optional<Task> update(const hrc::robot_state_t& state);
  /// The task the robot reports running, kWait when idle.
  Task running() const { return running_; }
  /// Whether any robot state arrived yet.
  bool seen() const { return seen_; }

 private:
  Task running_ = Task::kWait;
  bool seen_ = false;
};

/// Simulated worker + cell: HRC_SKELETON at skeleton_rate_hz, HRC_CELL, HRC_FEEDBACK.
class WorkerComponent final : public bus::Component {
 public:
  explicit WorkerComponent(const WorkerParams& params, std::string name = "worker");
  void on_start(bus::Bus& bus, int64_t utime) override;
  void on_tick(int64_t utime) override;
  /// A worker restarted mid-run begins the task again at @p utime, with a fresh cell.
  void on_join(int64_t utime) override { begin(utime); }

  /// The cell inventory.
  const sim::Inventory& inventory() const { return inventory_; }
  /// The worker (ground truth, true work log).
  const sim::SimulatedWorker& worker() const { return worker_; }
  /// The cell snapshot at the last tick.
  sim::CellState cell_state() const { return inventory_.state(now_); }
  /// Feedback numbers the worker entered (revisions included).
  int64_t feedback_count() const { return feedback_sent_; }
  /// paper 000 Table I: robot actions the worker should have corrected, corrections
  /// given (first numbers, not revisions), and revisions (late corrections of a number).
  int64_t feedback_should() const { return should_; }
  int64_t feedback_given() const { return given_; }
  int64_t revisions() const { return revisions_; }
  /// Robot actions judged: decisions that started a task, and waits judged.
  int64_t actions_judged() const { return actions_; }
  /// Asks of the robot the worker answered.
  int64_t answers() const { return answers_; }
  /// Robot tasks applied to the cell, and those the cell refused (not possible).
  int64_t robot_tasks_applied() const { return applied_; }
  int64_t robot_tasks_refused() const { return refused_; }
  /// Decisions the worker saw, and of those the ones an operator would not accept.
  int64_t decisions_judged() const { return judged_; }
  int64_t decisions_wrong() const { return wrong_; }

 private:
  void begin(int64_t utime);
  struct PendingFeedback {
    int64_t due = 0;  ///< when it is typed [us]
    int64_t decision_id = 0;
    int32_t robot_task = 0;
    int32_t correct_task = 0;
    bool revision = false;
  };
  void publish_cell(int64_t utime);
  void judge(const hrc::selection_decision_t& d, Task robot_task, const sim::WorkerTruth& truth);
  void correct(int64_t decision_utime, int64_t decision_id, Task robot_task, Task right);

  WorkerParams params_;
  bus::Bus* bus_ = nullptr;
  sim::Inventory inventory_;
  sim::SimulatedWorker worker_;
  sim::Oracle oracle_;
  int64_t frame_period_us_;
  int64_t now_ = 0;
  int64_t next_frame_ = 0;
  int64_t frame_counter_ = 0;
  int64_t last_cell_publish_ = 0;
  std::string last_cell_bytes_;
  RobotTaskWatcher robot_;
  std::deque<hrc::robot_state_t> robot_inbox_;
  std::deque<hrc::selection_decision_t> decision_inbox_;
  std::vector<PendingFeedback> pending_;
  // The robot's current run of wait decisions: each task needed meanwhile judged once.
  bool waiting_ = false;
  Task wait_need_ = Task::kWait;
  bool wait_judged_ = false;
  int64_t wait_start_ = 0;
  int64_t wait_last_id_ = 0;
  int64_t feedback_sent_ = 0;
  int64_t should_ = 0;
  int64_t given_ = 0;
  int64_t revisions_ = 0;
  int64_t actions_ = 0;
  int64_t answers_ = 0;
  int64_t applied_ = 0;
  int64_t refused_ = 0;
  int64_t judged_ = 0;
  int64_t wrong_ = 0;
};

/// The skilled operator (paper 000 §VI.B step (1)): runs the robot with sim::Oracle from
/// the worker's true state. It needs the world, so it runs beside the WorkerComponent.
/// Publishes HRC_DECISION (mode OPERATOR) and HRC_ROBOT_CMD.
class OperatorComponent final : public bus::Component {
 public:
  /// @p world must outlive this component. @p period_us [us]: at most one decision per
  /// period while the robot is idle.
  explicit OperatorComponent(const WorkerComponent& world, int64_t period_us = 500000,
                             std::string name = "operator");
  void on_start(bus::Bus& bus, int64_t utime) override;
  void on_tick(int64_t utime) override;
  void on_join(int64_t utime) override { next_decision_ = utime; }
  /// Decisions made.
  int64_t decisions() const { return next_id_ - 1; }

 private:
  const WorkerComponent& world_;
  bus::Bus* bus_ = nullptr;
  int64_t period_us_;
  int64_t next_decision_ = 0;
  int64_t next_id_ = 1;
  cell::CommandGate gate_;
  std::deque<hrc::robot_state_t> inbox_;
};

}  // namespace hrc::world
