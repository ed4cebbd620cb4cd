#include "runtime/world.h"

#include <cmath>
#include <hrc/cell_state_t.hpp>
#include <hrc/feedback_t.hpp>
#include <hrc/robot_cmd_t.hpp>
#include <hrc/skeleton_t.hpp>

namespace hrc::runtime {

void WorkerParams::validate() const {
  profile.validate();
  cell.validate();
  if (!(skeleton_rate_hz > 0.0 && skeleton_rate_hz <= 1000.0)) {
    throw ModelError("worker skeleton_rate_hz must be in (0, 1000] Hz, got " +
                     std::to_string(skeleton_rate_hz));
  }
  if (!(cell_period_s > 0.0 && std::isfinite(cell_period_s))) {
    throw ModelError("worker cell_period_s must be a positive number of seconds");
  }
  if (task_index < 0) throw ModelError("worker task_index must be >= 0");
}

std::optional<Task> RobotTaskWatcher::update(const hrc::robot_state_t& state) {
  seen_ = true;
  if (state.task < 0 && state.task >= -kNumTasks) {
    running_ = Task::kWait;  // task -state.task failed (RobotComponent): not applied
    return std::nullopt;
  }
  if (state.task < 0 || state.task > kNumTasks) return std::nullopt;  // not ours: ignore
  const Task now = static_cast<Task>(state.task);
  std::optional<Task> finished;
  if (running_ != Task::kWait && now != running_) finished = running_;
  running_ = now;
  return finished;
}

WorkerComponent::WorkerComponent(const WorkerParams& params, std::string name)
    : Component(std::move(name)),
      params_((params.validate(), params)),
      cell_(params.cell, 0),
      worker_(params.profile, params.seed),
      frame_period_us_(static_cast<int64_t>(std::llround(1e6 / params.skeleton_rate_hz))) {}

void WorkerComponent::on_start(Bus& bus, int64_t utime) {
  bus_ = &bus;
  cell_ = sim::Cell(params_.cell, utime);
  worker_.begin_task(params_.task_index, cell_, utime);
  now_ = utime;
  next_frame_ = utime;
  last_cell_publish_ = utime - static_cast<int64_t>(params_.cell_period_s * 1e6);
  bus.subscribe_msg<hrc::robot_state_t>(
      kChannelRobotState,
      [this](const std::string&, const hrc::robot_state_t& s) { robot_inbox_.push_back(s); });
  bus.subscribe_msg<hrc::selection_decision_t>(
      kChannelDecision, [this](const std::string&, const hrc::selection_decision_t& d) {
        decision_inbox_.push_back(d);
      });
}

void WorkerComponent::publish_cell(int64_t utime) {
  const sim::CellState s = cell_.state(utime);
  hrc::cell_state_t m{};
  m.blocks_ws1 = s.blocks_ws1;
  m.containers_ws1 = s.containers_ws1;
  m.products_ws3 = s.products_ws3;
  m.products_ws4 = s.products_ws4;
  m.stored = s.stored;
  m.assemblies_made = s.assemblies_made;
  m.assemblies_total = s.assemblies_total;
  m.achievement_rate = s.achievement_rate;
  m.finished = s.finished;
  // Publish on change of anything but time, and at least every cell_period_s.
  std::string key(static_cast<size_t>(m.getEncodedSize()), '\0');
  m.encode(key.data(), 0, static_cast<int>(key.size()));
  const bool changed = key != last_cell_bytes_;
  if (!changed && utime - last_cell_publish_ < static_cast<int64_t>(params_.cell_period_s * 1e6)) {
    return;
  }
  m.utime = utime;
  bus_->publish_msg(kChannelCell, m);
  last_cell_bytes_ = key;
  last_cell_publish_ = utime;
}

void WorkerComponent::on_tick(int64_t utime) {
  // The robot's finished tasks change the cell first (they happened before this tick).
  while (!robot_inbox_.empty()) {
    if (auto done = robot_.update(robot_inbox_.front())) {
      if (cell_.apply(*done)) {
        ++applied_;
      } else {
        ++refused_;
      }
    }
    robot_inbox_.pop_front();
  }
  // The worker moves in camera frames; each frame is published when captured.
  while (next_frame_ <= utime) {
    if (next_frame_ > now_) {
      if (!worker_.done()) worker_.step(1e-6 * static_cast<double>(next_frame_ - now_), cell_);
      now_ = next_frame_;
    }
    const sim::SkeletonFrame f = worker_.skeleton(next_frame_);
    hrc::skeleton_t m{};
    m.utime = f.utime;
    m.frame = frame_counter_++;
    m.person_id = 0;
    m.num_joints = sim::kNumSkeletonJoints;
    m.position.resize(sim::kNumSkeletonJoints);
    m.confidence.resize(sim::kNumSkeletonJoints);
    for (int j = 0; j < sim::kNumSkeletonJoints; ++j) {
      m.position[j] = {f.position(j, 0), f.position(j, 1), f.position(j, 2)};
      m.confidence[j] = f.confidence(j);
    }
    bus_->publish_msg(kChannelSkeleton, m);
    next_frame_ += frame_period_us_;
  }
  if (utime > now_) {
    if (!worker_.done()) worker_.step(1e-6 * static_cast<double>(utime - now_), cell_);
    now_ = utime;
  }
  // paper 000 §V.B, §VI.A: a wrong robot decision may be noticed and corrected.
  const sim::WorkerTruth truth = worker_.truth();
  while (!decision_inbox_.empty()) {
    const hrc::selection_decision_t d = decision_inbox_.front();
    decision_inbox_.pop_front();
    if (d.mode == hrc::selection_decision_t::OPERATOR) continue;
    if (d.task < 0 || d.task > kNumTasks) continue;
    ++judged_;
    const Task robot_task = static_cast<Task>(d.task);
    if (oracle_.acceptable(robot_task, cell_, truth)) continue;
    ++wrong_;
    const Task right = oracle_.decide(cell_, truth);
    if (auto fb = worker_.notice(d.utime, robot_task, right)) {
      pending_feedback_.emplace_back(fb->utime, d);
      pending_task_.push_back(static_cast<int32_t>(fb->task));
    }
  }
  for (size_t i = 0; i < pending_feedback_.size();) {
    if (pending_feedback_[i].first > utime) {
      ++i;
      continue;
    }
    hrc::feedback_t fb{};
    fb.utime = pending_feedback_[i].first;
    fb.decision_id = pending_feedback_[i].second.decision_id;
    fb.robot_task = pending_feedback_[i].second.task;
    fb.correct_task = pending_task_[i];
    bus_->publish_msg(kChannelFeedback, fb);
    ++feedback_sent_;
    pending_feedback_.erase(pending_feedback_.begin() + static_cast<std::ptrdiff_t>(i));
    pending_task_.erase(pending_task_.begin() + static_cast<std::ptrdiff_t>(i));
  }
  publish_cell(utime);
}

void CommandGate::commanded(Task task, int64_t utime) {
  commanded_ = task;
  commanded_utime_ = utime;
  started_ = false;
}

std::optional<Task> CommandGate::update(const hrc::robot_state_t& state) {
  if (!commanded_) return std::nullopt;
  if (state.task == static_cast<int32_t>(*commanded_)) {
    started_ = true;
    return std::nullopt;
  }
  if (started_) {
    const Task done = *commanded_;
    commanded_.reset();
    started_ = false;
    return done;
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

OperatorComponent::OperatorComponent(const WorkerComponent& world, int64_t period_us,
                                     std::string name)
    : Component(std::move(name)), world_(world), period_us_(period_us) {
  if (period_us_ <= 0) throw InputError("the operator's decision period must be positive [us]");
}

void OperatorComponent::on_start(Bus& bus, int64_t utime) {
  bus_ = &bus;
  next_decision_ = utime;
  bus.subscribe_msg<hrc::robot_state_t>(
      kChannelRobotState,
      [this](const std::string&, const hrc::robot_state_t& s) { inbox_.push_back(s); });
}

void OperatorComponent::on_tick(int64_t utime) {
  while (!inbox_.empty()) {
    gate_.update(inbox_.front());
    inbox_.pop_front();
  }
  if (utime < next_decision_ || !gate_.idle(utime)) return;
  if (world_.cell().state(utime).finished) return;
  // paper 000 §VI.B step (1): the operator sees the worker's true state.
  const sim::WorkerTruth truth = world_.worker().truth();
  const sim::Oracle oracle;
  const std::vector<Task> allowed = oracle.allowed(world_.cell(), truth);
  const Task task = oracle.decide(world_.cell(), truth);
  auto m = make_decision_msg(utime, next_id_++, hrc::selection_decision_t::OPERATOR, task);
  for (Task t : allowed) {
    m.executable[static_cast<int>(t) - 1] = true;
    m.priority[static_cast<int>(t) - 1] = 1.0;
  }
  m.reason = task == Task::kWait ? "operator: nothing useful and safe to do"
                                 : std::string("operator: ") + task_name(task);
  bus_->publish_msg(kChannelDecision, m);
  if (task != Task::kWait) {
    hrc::robot_cmd_t cmd{};
    cmd.utime = utime;
    cmd.decision_id = m.decision_id;
    cmd.task = static_cast<int32_t>(task);
    bus_->publish_msg(kChannelRobotCmd, cmd);
    gate_.commanded(task, utime);
  }
  next_decision_ = utime + period_us_;
}

}  // namespace hrc::runtime
