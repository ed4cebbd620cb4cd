#include "runtime/robot_component.h"

#include <algorithm>
#include <cmath>

namespace hrc::runtime {
namespace {

// Two objects closer than this in xy overlap on the table (the executor's free-place rule).
constexpr double kOccupiedM = 0.085;
// How far from a station's centre its objects lie [m].
constexpr double kStationRadiusM = 0.25;

}  // namespace

void RobotParams::validate() const {
  arm.validate();
  controller.validate();
  executor.validate();
  if (!(state_rate_hz > 0.0 && std::isfinite(state_rate_hz))) {
    throw ModelError("robot state_rate_hz must be a positive finite number [Hz]");
  }
  if (state_rate_hz > controller.control_rate_hz) {
    throw ModelError("robot state_rate_hz must not exceed the control rate: lower it to at most " +
                     std::to_string(controller.control_rate_hz) + " Hz");
  }
}

RobotComponent::RobotComponent(const RobotParams& params, std::string name)
    : Component(std::move(name)), params_((params.validate(), params)) {
  world_ = std::make_unique<robot::ScaraWorld>(params_.arm, std::nullopt, params_.controller.dt(),
                                               params_.layout.table_height);
  controller_ = std::make_unique<robot::TaskSpaceController>(params_.arm, params_.controller);
  controller_->set_reference(world_->y());
  executor_ = std::make_unique<robot::RobotTaskExecutor>(*world_, *controller_, params_.executor,
                                                         params_.layout);
  dt_us_ = static_cast<int64_t>(std::llround(1e6 * params_.controller.dt()));
  state_period_us_ = static_cast<int64_t>(std::llround(1e6 / params_.state_rate_hz));
}

RobotComponent::~RobotComponent() {
  executor_.reset();  // reverse creation order: it holds references to both
  controller_.reset();
  world_.reset();
}

int64_t RobotComponent::physics_steps() const { return world_->physics_step_count(); }

Task RobotComponent::task() const {
  return executor_->busy() ? executor_->progress().task : Task::kWait;
}

void RobotComponent::on_start(Bus& bus, int64_t utime) {
  bus_ = &bus;
  now_ = utime;
  next_state_ = utime;
  bus.subscribe_msg<hrc::robot_cmd_t>(
      kChannelRobotCmd,
      [this](const std::string&, const hrc::robot_cmd_t& c) { inbox_.push_back(c); });
  bus.subscribe_msg<hrc::cell_state_t>(
      kChannelCell,
      [this](const std::string&, const hrc::cell_state_t& c) { cell_inbox_.push_back(c); });
  bus.subscribe_msg<hrc::skeleton_t>(
      kChannelSkeleton, [this](const std::string&, const hrc::skeleton_t& s) {
        // paper 000 §III.A: joint 4 is the wrist the worker reaches with.
        if (s.person_id != 0 || s.num_joints <= 4 || s.position.size() <= 4) return;
        const auto& w = s.position[4];
        const Eigen::Vector3d p(w[0], w[1], w[2]);
        if (p.allFinite()) wrist_ = p;
      });
}

void RobotComponent::add_products(Station s, int n) {
  const robot::ObjectKind kind =
      s == Station::kWs3 ? robot::ObjectKind::kProduct7 : robot::ObjectKind::kProduct13;
  for (int k = 0; k < n; ++k) {
    const auto objects = world_->objects();
    bool placed = false;
    for (const Eigen::Vector2d& slot : executor_->place_slots(s, kind)) {
      const bool free = std::none_of(objects.begin(), objects.end(), [&](const robot::ObjectInfo& o) {
        return !o.held && (o.position.head<2>() - slot).norm() < kOccupiedM;
      });
      if (free) {
        world_->add_object(kind, slot);
        ++products_added_;
        placed = true;
        break;
      }
    }
    if (!placed) ++products_unplaced_;
  }
}

void RobotComponent::remove_supplies(robot::ObjectKind kind, int n) {
  // The worker takes what the robot brought to WS1, oldest (lowest id) first.
  const Eigen::Vector2d ws1 = params_.layout.position(Station::kWs1).head<2>();
  for (const robot::ObjectInfo& o : world_->objects()) {
    if (n <= 0) break;
    if (o.held || o.kind != kind || (o.position.head<2>() - ws1).norm() > kStationRadiusM) continue;
    world_->remove_object(o.id);
    --n;
  }
}

void RobotComponent::on_cell(const hrc::cell_state_t& c) {
  hrc::cell_state_t before{};
  if (last_cell_) before = *last_cell_;
  // paper 000 §VI.A: the worker carries 7-block products to WS3 and 13-block ones to WS4.
  if (c.products_ws3 > before.products_ws3) add_products(Station::kWs3, c.products_ws3 - before.products_ws3);
  if (c.products_ws4 > before.products_ws4) add_products(Station::kWs4, c.products_ws4 - before.products_ws4);
  if (last_cell_) {
    if (c.blocks_ws1 < before.blocks_ws1) remove_supplies(robot::ObjectKind::kBlocks, 1);
    if (c.containers_ws1 < before.containers_ws1) {
      remove_supplies(robot::ObjectKind::kContainer, before.containers_ws1 - c.containers_ws1);
    }
  }
  last_cell_ = c;
}

void RobotComponent::after_executor() {
  const bool busy = executor_->busy();
  if (was_busy_ && !busy) {
    const robot::TaskProgress& p = executor_->progress();
    if (p.status == robot::ExecStatus::kDone) {
      ++tasks_done_;
    } else if (p.status == robot::ExecStatus::kFailed) {
      ++tasks_failed_;
      failed_report_ = p.task;
    }
  }
  was_busy_ = busy;
}

void RobotComponent::publish_state(int64_t utime) {
  const robot::RobotState s = executor_->state();
  hrc::robot_state_t m{};
  m.utime = utime;
  m.num_joints = robot::kNumJoints;
  m.q.assign(s.q.data(), s.q.data() + 3);
  m.qd.assign(s.qd.data(), s.qd.data() + 3);
  m.tau.assign(s.tau.data(), s.tau.data() + 3);
  for (int i = 0; i < 3; ++i) {
    m.y[i] = s.y[i];
    m.y_ref[i] = s.y_ref[i];
    m.wrench[i] = s.wrench[i];  // from Bullet's contact manifolds on the end effector
  }
  m.task = s.task;
  if (s.task == 0 && failed_report_ != Task::kWait) {
    m.task = -static_cast<int32_t>(failed_report_);  // failed: the cell must not apply it
    failed_report_ = Task::kWait;
  }
  m.motion = s.motion;
  m.holding = s.holding;
  m.speed_scale = s.speed_scale;
  // No wrist seen yet: the monitor reports +inf, which the message carries as -1.
  m.separation_m = std::isfinite(s.separation_m) ? s.separation_m : -1.0;
  bus_->publish_msg(kChannelRobotState, m);
}

void RobotComponent::on_tick(int64_t utime) {
  if (utime < now_) {
    throw InputError("robot tick at " + std::to_string(utime) + " us is before the last one at " +
                     std::to_string(now_) + " us: ticks must not go back in time");
  }
  while (!cell_inbox_.empty()) {
    on_cell(cell_inbox_.front());
    cell_inbox_.pop_front();
  }
  while (!inbox_.empty()) {
    const hrc::robot_cmd_t c = inbox_.front();
    inbox_.pop_front();
    if (executor_->busy() || c.task <= 0 || c.task > kNumTasks) {
      ++ignored_;
      continue;
    }
    failed_report_ = Task::kWait;
    executor_->start(static_cast<Task>(c.task));
    was_busy_ = true;  // a task that cannot start ends at once as kFailed
    after_executor();
  }
  while (now_ + dt_us_ <= utime) {
    executor_->step(wrist_ ? &*wrist_ : nullptr);
    after_executor();
    ++control_steps_;
    now_ += dt_us_;
  }
  if (utime >= next_state_) {
    publish_state(utime);
    next_state_ += state_period_us_;
    if (next_state_ <= utime) next_state_ = utime + state_period_us_;
  }
}

}  // namespace hrc::runtime
