#include "world/world.h"

#include <algorithm>
#include <cmath>
#include <hrc/cell_state_t.hpp>
#include <hrc/feedback_t.hpp>
#include <hrc/robot_cmd_t.hpp>
#include <hrc/skeleton_t.hpp>

namespace hrc::world {

void WorkerParams::validate() const {
  profile.validate();
  inventory.validate();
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
    running_ = Task::kWait;  // task -state.task failed (cell::RobotComponent): not applied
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
    : bus::Component(std::move(name)),
      params_((params.validate(), params)),
      inventory_(params.inventory, 0),
      worker_(params.profile, params.seed),
      frame_period_us_(static_cast<int64_t>(std::llround(1e6 / params.skeleton_rate_hz))) {}

void WorkerComponent::begin(int64_t utime) {
  inventory_ = sim::Inventory(params_.inventory, utime);
  worker_.begin_task(params_.task_index, inventory_, utime);
  now_ = utime;
  next_frame_ = utime;
  last_cell_publish_ = utime - static_cast<int64_t>(params_.cell_period_s * 1e6);
}

void WorkerComponent::on_start(bus::Bus& bus, int64_t utime) {
  bus_ = &bus;
  begin(utime);
  bus.subscribe_msg<hrc::robot_state_t>(
      bus::kChannelRobotState,
      [this](const std::string&, const hrc::robot_state_t& s) { robot_inbox_.push_back(s); });
  bus.subscribe_msg<hrc::selection_decision_t>(
      bus::kChannelDecision, [this](const std::string&, const hrc::selection_decision_t& d) {
        decision_inbox_.push_back(d);
      });
}

void WorkerComponent::correct(int64_t decision_utime, int64_t decision_id, Task robot_task,
                              Task right) {
  ++should_;
  const auto noticed = worker_.notice(decision_utime, robot_task, right);
  if (!noticed) return;
  const auto [typed, revision] = worker_.type_number(*noticed);
  ++given_;
  pending_.push_back({typed.utime, decision_id, static_cast<int32_t>(robot_task),
                      static_cast<int32_t>(typed.task), false});
  if (revision && revision->task != typed.task) {
    ++revisions_;
    pending_.push_back({revision->utime, decision_id, static_cast<int32_t>(robot_task),
                        static_cast<int32_t>(revision->task), true});
  }
}

void WorkerComponent::judge(const hrc::selection_decision_t& d, Task robot_task,
                            const sim::WorkerTruth& truth) {
  if (d.asking) {  // the robot asks which task: answered, not corrected
    waiting_ = false;
    if (auto a = worker_.answer(d.utime, oracle_.decide(inventory_, truth))) {
      ++answers_;
      pending_.push_back({a->utime, d.decision_id, d.task, static_cast<int32_t>(a->task), false});
    }
    return;
  }
  if (robot_task == Task::kWait) {
    if (!waiting_) {
      waiting_ = true;
      wait_need_ = Task::kWait;
    }
    wait_last_id_ = d.decision_id;
    return;
  }
  waiting_ = false;
  ++actions_;
  if (!oracle_.acceptable(robot_task, inventory_, truth)) {
    correct(d.utime, d.decision_id, robot_task, oracle_.decide(inventory_, truth));
  }
}

void WorkerComponent::publish_cell(int64_t utime) {
  const sim::CellState s = inventory_.state(utime);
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
  bus_->publish_msg(bus::kChannelCell, m);
  last_cell_bytes_ = key;
  last_cell_publish_ = utime;
}

void WorkerComponent::on_tick(int64_t utime) {
  // The robot's finished tasks change the cell first (they happened before this tick).
  while (!robot_inbox_.empty()) {
    if (auto done = robot_.update(robot_inbox_.front())) {
      if (inventory_.apply(*done)) {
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
      if (!worker_.done()) worker_.step(1e-6 * static_cast<double>(next_frame_ - now_), inventory_);
      now_ = next_frame_;
    }
    const sim::SkeletonFrame f = worker_.skeleton(next_frame_);
    hrc::skeleton_t m{};
    m.utime = f.utime;
    m.frame = frame_counter_++;
    m.person_id = 0;
    m.num_joints = kNumSkeletonJoints;
    m.position.resize(kNumSkeletonJoints);
    m.confidence.resize(kNumSkeletonJoints);
    for (int j = 0; j < kNumSkeletonJoints; ++j) {
      m.position[j] = {f.position(j, 0), f.position(j, 1), f.position(j, 2)};
      m.confidence[j] = f.confidence(j);
    }
    bus_->publish_msg(bus::kChannelSkeleton, m);
    next_frame_ += frame_period_us_;
  }
  if (utime > now_) {
    if (!worker_.done()) worker_.step(1e-6 * static_cast<double>(utime - now_), inventory_);
    now_ = utime;
  }
  // paper 000 §V.B, §VI.A: a wrong robot action may be noticed and corrected, once.
  const sim::WorkerTruth truth = worker_.truth();
  while (!decision_inbox_.empty()) {
    const hrc::selection_decision_t d = decision_inbox_.front();
    decision_inbox_.pop_front();
    if (d.mode == hrc::selection_decision_t::OPERATOR) continue;
    if (d.task < 0 || d.task > kNumTasks) continue;
    ++judged_;
    const Task robot_task = static_cast<Task>(d.task);
    if (!oracle_.acceptable(robot_task, inventory_, truth)) ++wrong_;
    judge(d, robot_task, truth);
  }
  // A wait is an action too: while the robot waits, each task the worker needs is judged
  // once, when it has been needed for the worker's patience (short while it holds them up).
  if (waiting_) {
    const Task needed = oracle_.acceptable(Task::kWait, inventory_, truth)
                            ? Task::kWait
                            : oracle_.decide(inventory_, truth);
    if (needed != wait_need_) {
      wait_need_ = needed;
      wait_start_ = utime;
      wait_judged_ = false;
    }
    const double patience = truth.phase == sim::Phase::kWaiting ? params_.profile.wait_patience_s
                                                                 : params_.profile.idle_patience_s;
    if (needed != Task::kWait && !wait_judged_ &&
        utime - wait_start_ >= static_cast<int64_t>(patience * 1e6)) {
      wait_judged_ = true;
      ++actions_;
      correct(utime, wait_last_id_, Task::kWait, needed);
    }
  }
  std::stable_sort(pending_.begin(), pending_.end(),
                   [](const PendingFeedback& a, const PendingFeedback& b) { return a.due < b.due; });
  while (!pending_.empty() && pending_.front().due <= utime) {
    const PendingFeedback p = pending_.front();
    pending_.erase(pending_.begin());
    hrc::feedback_t fb{};
    fb.utime = p.due;
    fb.decision_id = p.decision_id;
    fb.robot_task = p.robot_task;
    fb.correct_task = p.correct_task;
    fb.revision = p.revision;
    bus_->publish_msg(bus::kChannelFeedback, fb);
    ++feedback_sent_;
  }
  publish_cell(utime);
}

OperatorComponent::OperatorComponent(const WorkerComponent& world, int64_t period_us,
                                     std::string name)
    : bus::Component(std::move(name)), world_(world), period_us_(period_us) {
  if (period_us_ <= 0) throw InputError("the operator's decision period must be positive [us]");
}

void OperatorComponent::on_start(bus::Bus& bus, int64_t utime) {
  bus_ = &bus;
  next_decision_ = utime;
  bus.subscribe_msg<hrc::robot_state_t>(
      bus::kChannelRobotState,
      [this](const std::string&, const hrc::robot_state_t& s) { inbox_.push_back(s); });
}

void OperatorComponent::on_tick(int64_t utime) {
  while (!inbox_.empty()) {
    gate_.update(inbox_.front());
    inbox_.pop_front();
  }
  if (utime < next_decision_ || !gate_.idle(utime)) return;
  if (world_.inventory().state(utime).finished) return;
  // paper 000 §VI.B step (1): the operator sees the worker's true state.
  const sim::WorkerTruth truth = world_.worker().truth();
  const sim::Oracle oracle;
  const std::vector<Task> allowed = oracle.allowed(world_.inventory(), truth);
  const Task task = oracle.decide(world_.inventory(), truth);
  auto m = cell::make_decision_msg(utime, next_id_++, hrc::selection_decision_t::OPERATOR, task);
  for (Task t : allowed) {
    m.executable[static_cast<int>(t) - 1] = true;
    m.priority[static_cast<int>(t) - 1] = 1.0;
  }
  m.reason = task == Task::kWait ? "operator: nothing useful and safe to do"
                                 : std::string("operator: ") + task_name(task);
  bus_->publish_msg(bus::kChannelDecision, m);
  if (task != Task::kWait) {
    hrc::robot_cmd_t cmd{};
    cmd.utime = utime;
    cmd.decision_id = m.decision_id;
    cmd.task = static_cast<int32_t>(task);
    bus_->publish_msg(bus::kChannelRobotCmd, cmd);
    gate_.commanded(task, utime);
  }
  next_decision_ = utime + period_us_;
}

}  // namespace hrc::world
