#include "runtime/robot_component.h"

#include <algorithm>
#include <cmath>

#include "robot/kinematics.h"

namespace hrc::runtime {

void RobotParams::validate() const {
  arm.validate();
  controller.validate();
  auto positive = [](double v, const char* f) {
    if (!(v > 0.0 && std::isfinite(v))) {
      throw ModelError(std::string("robot ") + f + " must be a positive finite number");
    }
  };
  positive(state_rate_hz, "state_rate_hz");
  positive(tool_speed, "tool_speed");
  positive(min_motion_s, "min_motion_s");
  positive(grasp_s, "grasp_s");
  positive(ramp_m, "ramp_m");
  if (!(slow_distance_m >= 0.0)) throw ModelError("robot slow_distance_m must be >= 0 [m]");
  if (!(min_speed_scale > 0.0 && min_speed_scale <= 1.0)) {
    throw ModelError("robot min_speed_scale must be in (0, 1]: 0 could stop the arm for good");
  }
  if (state_rate_hz > controller.control_rate_hz) {
    throw ModelError("robot state_rate_hz must not exceed the control rate");
  }
}

std::pair<Station, Station> task_route(Task task) {
  switch (task) {
    case Task::kRefillBlocks:
    case Task::kSupplyContainer:
      return {Station::kStorage, Station::kWs1};
    case Task::kRetrieveWs3:
      return {Station::kWs3, Station::kStorage};
    case Task::kRetrieveWs4:
      return {Station::kWs4, Station::kStorage};
    case Task::kWait:
      break;
  }
  throw InputError("wait is not a robot task with a route");
}

RobotComponent::RobotComponent(const RobotParams& params, std::string name)
    : Component(std::move(name)), params_((params.validate(), params)) {
  world_ = std::make_unique<robot::ScaraWorld>(params_.arm, std::nullopt, params_.controller.dt(),
                                               params_.layout.table_height);
  controller_ = std::make_unique<robot::TaskSpaceController>(params_.arm, params_.controller);
  home_ = robot::home_pose(params_.arm);
  controller_->set_reference(world_->y());
  dt_us_ = static_cast<int64_t>(std::llround(1e6 * params_.controller.dt()));
  state_period_us_ = static_cast<int64_t>(std::llround(1e6 / params_.state_rate_hz));
}

RobotComponent::~RobotComponent() {
  controller_.reset();  // reverse creation order
  world_.reset();
}

int64_t RobotComponent::physics_steps() const { return world_->physics_step_count(); }

void RobotComponent::on_start(Bus& bus, int64_t utime) {
  bus_ = &bus;
  start_utime_ = utime;
  now_ = utime;
  next_state_ = utime;
  bus.subscribe_msg<hrc::robot_cmd_t>(
      kChannelRobotCmd,
      [this](const std::string&, const hrc::robot_cmd_t& c) { inbox_.push_back(c); });
  bus.subscribe_msg<hrc::skeleton_t>(
      kChannelSkeleton, [this](const std::string&, const hrc::skeleton_t& s) {
        if (s.person_id != 0 || s.num_joints <= 4 || s.position.size() <= 4) return;
        const auto& w = s.position[4];
        const Eigen::Vector3d p(w[0], w[1], w[2]);
        if (p.allFinite()) wrist_ = p;
      });
}

Eigen::Vector3d RobotComponent::pose_at(Station s) const {
  // Tool over the station, pointing radially away from the base.
  const Eigen::Vector3d& p = params_.layout.position(s);
  const Eigen::Vector3d& b = params_.arm.base_position;
  return {p.x(), p.y(), std::atan2(p.y() - b.y(), p.x() - b.x())};
}

void RobotComponent::start_task(Task task, int64_t) {
  const auto [pick, place] = task_route(task);
  const double speed = params_.tool_speed;
  auto transfer = [&](const Eigen::Vector3d& from, const Eigen::Vector3d& to) {
    const double d = (to - from).head<2>().norm();
    return Motion{false, to, std::max(params_.min_motion_s, d / speed)};
  };
  const Eigen::Vector3d a = pose_at(pick), b = pose_at(place);
  plan_ = {transfer(home_, a), Motion{true, a, params_.grasp_s}, transfer(a, b),
           Motion{true, b, params_.grasp_s}, transfer(b, home_)};
  task_ = task;
  motion_ = -1;
  start_motion();
}

void RobotComponent::start_motion() {
  ++motion_;
  if (motion_ >= static_cast<int>(plan_.size())) {
    task_ = Task::kWait;
    motion_ = -1;
    plan_.clear();
    ++tasks_done_;
    return;
  }
  const Motion& m = plan_[static_cast<size_t>(motion_)];
  if (m.dwell) {
    dwell_left_ = static_cast<int64_t>(std::llround(m.duration_s * 1e6));
    holding_ = motion_ == 1;  // grasp at the pick, release at the place
  } else {
    // paper 001 §V.B: the reference y_r moves by increments towards the goal.
    controller_->move_to(m.goal, m.duration_s, robot::PathShape::kPolar);
  }
}

double RobotComponent::speed_scale() const {
  if (!wrist_) return 1.0;
  const Eigen::Vector3d y = world_->y();
  const double d = (wrist_->head<2>() - y.head<2>()).norm();
  const double s = (d - params_.slow_distance_m) / params_.ramp_m;
  return std::clamp(s, params_.min_speed_scale, 1.0);
}

void RobotComponent::control_step() {
  const double scale = task_ == Task::kWait ? 1.0 : speed_scale();
  if (task_ != Task::kWait) {
    const Motion& m = plan_[static_cast<size_t>(motion_)];
    if (m.dwell) {
      dwell_left_ -= dt_us_;
      if (dwell_left_ <= 0) start_motion();
    } else if (!controller_->motion_active()) {
      start_motion();
    }
  }
  controller_->step(*world_, scale);
  ++control_steps_;
}

void RobotComponent::publish_state(int64_t utime) {
  hrc::robot_state_t m{};
  m.utime = utime;
  m.num_joints = robot::kNumJoints;
  const Eigen::Vector3d q = world_->q(), qd = world_->qd(), tau = controller_->tau();
  const Eigen::Vector3d y = world_->y(), yr = controller_->y_ref(), w = world_->wrench();
  m.q.assign(q.data(), q.data() + 3);
  m.qd.assign(qd.data(), qd.data() + 3);
  m.tau.assign(tau.data(), tau.data() + 3);
  for (int i = 0; i < 3; ++i) {
    m.y[i] = y[i];
    m.y_ref[i] = yr[i];
    m.wrench[i] = w[i];
  }
  m.task = static_cast<int32_t>(task_);
  m.motion = motion_;
  m.holding = holding_;
  m.speed_scale = task_ == Task::kWait ? 1.0 : speed_scale();
  m.separation_m = wrist_ ? (wrist_->head<2>() - y.head<2>()).norm() : -1.0;
  bus_->publish_msg(kChannelRobotState, m);
}

void RobotComponent::on_tick(int64_t utime) {
  while (!inbox_.empty()) {
    const hrc::robot_cmd_t c = inbox_.front();
    inbox_.pop_front();
    if (task_ != Task::kWait || c.task <= 0 || c.task > kNumTasks) {
      ++ignored_;
      continue;
    }
    start_task(static_cast<Task>(c.task), c.decision_id);
  }
  while (now_ + dt_us_ <= utime) {
    control_step();
    now_ += dt_us_;
  }
  if (utime >= next_state_) {
    publish_state(utime);
    next_state_ += state_period_us_;
    if (next_state_ <= utime) next_state_ = utime + state_period_us_;
  }
}

}  // namespace hrc::runtime
