#pragma once
/// @file The robot's task selection as a component (paper 000 §IV, §V): the task
/// estimate, the work log and the cell state in; HRC_DECISION and HRC_ROBOT_CMD out;
/// the worker's HRC_FEEDBACK counted and passed to the selector.

#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <hrc/cell_state_t.hpp>
#include <hrc/feedback_t.hpp>
#include <hrc/robot_state_t.hpp>
#include <hrc/task_estimate_t.hpp>

#include "bus/component.h"
#include "cell/robot_link.h"
#include "model/bundle.h"
#include "selection/selector.h"

namespace hrc::cell {

/// HRC_TASK_ESTIMATE + HRC_CELL + HRC_ROBOT_STATE → HRC_DECISION +
/// HRC_ROBOT_CMD. While the robot is idle it decides at most once per @p period_us [us].
class SelectorComponent final : public bus::Component {
 public:
  /// @p selector: the policy (rule-based, training, after-learning). @p stock: WS1's
  /// capacities, for which robot tasks can run at all.
  SelectorComponent(const model::CellModel& model, std::unique_ptr<selection::Selector> selector,
                    const StockCapacities& stock = {}, int64_t period_us = 500000,
                    std::string name = "selector");
  void on_start(bus::Bus& bus, int64_t utime) override;
  void on_tick(int64_t utime) override;
  void on_join(int64_t utime) override { next_decision_ = utime; }
  /// Ends the task for the selector (a learning selector closes its open steps).
  void on_stop(int64_t utime) override;

  /// Decisions published.
  int64_t decisions() const { return decisions_; }
  /// Feedback messages received (paper 000 §V.B), in total and per corrected task 0..4.
  int64_t feedback_count() const { return feedback_; }
  const std::vector<int64_t>& feedback_per_task() const { return feedback_per_task_; }
  /// Feedback the selector refused: a decision it never made, or no task number.
  int64_t feedback_unmatched() const { return feedback_unmatched_; }
  /// Robot commands that never started (robot missing or refused).
  int64_t commands_lost() const { return lost_; }
  /// Robot tasks the robot reported failed (−T): the selector saw them as not done.
  int64_t tasks_failed() const { return failed_; }
  /// The selector.
  const selection::Selector& selector() const { return *selector_; }
  /// The selection input of the last decision.
  const selection::SelectionInput& last_input() const { return input_; }

 private:
  std::vector<bool> robot_can_run() const;

  void fill_input(int64_t utime);

  std::unique_ptr<selection::Selector> selector_;
  StockCapacities stock_;
  int64_t period_us_;
  bus::Bus* bus_ = nullptr;
  selection::SelectionInput input_;
  std::optional<hrc::task_estimate_t> estimate_;
  std::optional<hrc::cell_state_t> cell_;
  std::deque<hrc::robot_state_t> robot_inbox_;
  std::deque<hrc::feedback_t> feedback_inbox_;
  CommandGate gate_;
  int64_t next_decision_ = 0;
  int64_t decisions_ = 0;
  int64_t max_decision_id_ = 0;
  int64_t feedback_ = 0;
  int64_t feedback_unmatched_ = 0;
  std::vector<int64_t> feedback_per_task_ = std::vector<int64_t>(kNumTasks + 1, 0);
  int64_t lost_ = 0;
  int64_t failed_ = 0;
};

}  // namespace hrc::cell
