#include "cell/selector_component.h"

#include <algorithm>
#include <hrc/robot_cmd_t.hpp>
#include <hrc/selection_decision_t.hpp>
#include <iostream>

namespace hrc::cell {

SelectorComponent::SelectorComponent(const model::CellModel& model,
                                     std::unique_ptr<selection::Selector> selector,
                                     const StockCapacities& stock, int64_t period_us,
                                     std::string name)
    : bus::Component(std::move(name)),
      selector_(std::move(selector)),
      stock_(stock),
      period_us_(period_us) {
  if (!selector_) throw InputError("SelectorComponent needs a selector");
  if (period_us_ <= 0) throw InputError("the selector's decision period must be positive [us]");
  for (const auto& s : model.skts) input_.skt_station.push_back(s.station);
  input_.skt_access_count.assign(model.skts.size(), 0);
}

void SelectorComponent::on_start(bus::Bus& bus, int64_t utime) {
  bus_ = &bus;
  next_decision_ = utime;
  bus.subscribe_msg<hrc::task_estimate_t>(
      bus::kChannelTaskEstimate,
      [this](const std::string&, const hrc::task_estimate_t& e) { estimate_ = e; });
  bus.subscribe_msg<hrc::cell_state_t>(
      bus::kChannelCell, [this](const std::string&, const hrc::cell_state_t& c) { cell_ = c; });
  bus.subscribe_msg<hrc::robot_state_t>(
      bus::kChannelRobotState,
      [this](const std::string&, const hrc::robot_state_t& s) { robot_inbox_.push_back(s); });
  bus.subscribe_msg<hrc::feedback_t>(
      bus::kChannelFeedback,
      [this](const std::string&, const hrc::feedback_t& f) { feedback_inbox_.push_back(f); });
}

std::vector<bool> SelectorComponent::robot_can_run() const {
  if (!cell_) return {};
  const auto& p = stock_;
  return {cell_->blocks_ws1 + p.refill_size <= p.block_capacity,
          cell_->containers_ws1 + p.container_supply <= p.container_capacity,
          cell_->products_ws3 > 0, cell_->products_ws4 > 0};
}

void SelectorComponent::fill_input(int64_t utime) {
  input_.utime = utime;
  input_.current_skt = estimate_ ? estimate_->current_skt : -1;
  input_.estimated_next_skt = estimate_ ? estimate_->estimated_next_skt : -1;
  input_.previous_skt = estimate_ ? estimate_->previous_skt : -1;
  input_.work_time_class = estimate_ ? estimate_->work_time_class : -1;
  input_.human_error = estimate_ && estimate_->human_error;
  // paper 000 §IV: the need counts come from completed accesses only, so an aborted
  // (human-error) visit does not make the robot think more work is needed.
  if (estimate_ && estimate_->completed_accesses.size() == input_.skt_access_count.size()) {
    input_.skt_access_count = estimate_->completed_accesses;
  }
  input_.robot_can_run = robot_can_run();
}

void SelectorComponent::on_stop(int64_t utime) {
  fill_input(utime);
  selector_->finish(input_);
}

void SelectorComponent::on_tick(int64_t utime) {
  while (!robot_inbox_.empty()) {
    if (auto end = gate_.update(robot_inbox_.front())) {
      if (!end->completed) ++failed_;
      selector_->on_task_done(end->task, robot_inbox_.front().utime, end->completed);
    }
    robot_inbox_.pop_front();
  }
  fill_input(utime);
  // paper 000 §V.B: the worker's task number; a learning selector learns from it.
  while (!feedback_inbox_.empty()) {
    const auto f = feedback_inbox_.front();
    feedback_inbox_.pop_front();
    if (f.correct_task < 0 || f.correct_task > kNumTasks) {
      ++feedback_unmatched_;
      continue;
    }
    ++feedback_;
    ++feedback_per_task_[static_cast<size_t>(f.correct_task)];
    try {
      selector_->on_feedback(
          {f.utime, f.decision_id, static_cast<Task>(f.correct_task), f.revision != 0});
    } catch (const InputError& e) {
      if (feedback_unmatched_++ == 0) std::cerr << "hrc selector: feedback refused: " << e.what() << "\n";
    }
  }
  selector_->observe(input_);
  std::optional<Task> lost;
  const bool idle = gate_.idle(utime, &lost);
  if (lost) {
    ++lost_;
    selector_->on_task_done(*lost, utime, false);
  }
  if (!idle || utime < next_decision_) return;
  // Without the cell's state the robot cannot tell which tasks it can run at all.
  if (!cell_ || cell_->finished) return;

  const selection::Decision d = selector_->decide(input_);
  max_decision_id_ = std::max(max_decision_id_, d.decision_id);

  hrc::selection_decision_t m = make_decision_msg(d.utime, d.decision_id,
                                                  static_cast<int8_t>(d.mode), d.task);
  m.current_skt = d.current_skt;
  m.estimated_next_skt = d.estimated_next_skt;
  m.human_error = d.human_error;
  m.asking = d.asking;
  for (int i = 0; i < kNumTasks; ++i) {
    m.executable[static_cast<size_t>(i)] = d.executable[static_cast<size_t>(i)];
    m.priority[static_cast<size_t>(i)] = d.priority[static_cast<size_t>(i)];
  }
  m.reason = d.reason;
  bus_->publish_msg(bus::kChannelDecision, m);
  ++decisions_;
  if (d.task != Task::kWait) {
    hrc::robot_cmd_t cmd{};
    cmd.utime = utime;
    cmd.decision_id = d.decision_id;
    cmd.task = static_cast<int32_t>(d.task);
    cmd.run_id = run_id();
    bus_->publish_msg(bus::kChannelRobotCmd, cmd);
    selector_->on_task_started(d.task, utime);
    gate_.commanded(d.task, utime);
  }
  next_decision_ = utime + period_us_;
}

}  // namespace hrc::cell
