#include "cell/robot_component.h"

#include <algorithm>
#include <cmath>

#include "common/skeleton.h"
#include "planning/detour.h"

namespace hrc::cell {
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
  if (!(task_timeout_s > 0.0) || !(silent_hold_s > 0.0) || !(silent_stop_s >= silent_hold_s)) {
    throw ModelError("robot task_timeout_s and silent_hold_s must be positive and silent_stop_s "
                     "at least silent_hold_s [s]");
  }
  if (state_rate_hz > controller.control_rate_hz) {
    throw ModelError("robot state_rate_hz must not exceed the control rate: lower it to at most " +
                     std::to_string(controller.control_rate_hz) + " Hz");
  }
}

RobotComponent::RobotComponent(const RobotParams& params, std::string name)
    : bus::Component(std::move(name)),
      params_((params.validate(), params)),
      gate_(params_.executor.safety) {
  world_ = std::make_unique<robot::ScaraWorld>(params_.arm, std::nullopt, params_.controller.dt(),
                                               params_.layout.table_height);
  const robot::SafetyParams& sp = params_.executor.safety;
  robot::HumanBodyParams body;
  body.hand_radius_m = sp.hand_radius_m;
  body.forearm_radius_m = sp.forearm_radius_m;
  body.stiffness_n_per_m = sp.hand_stiffness_n_per_m;
  body.max_speed_mps = sp.human_speed_mps;
  world_->add_human(body);
  controller_ = std::make_unique<robot::TaskSpaceController>(params_.arm, params_.controller);
  controller_->set_reference(world_->y());
  executor_ = std::make_unique<robot::RobotTaskExecutor>(*world_, *controller_, params_.executor,
                                                         params_.layout);
  // A blocked motion re-plans around what blocks it (paper 001 §IV) before it fails.
  executor_->set_detour_planner(planning::detour_planner());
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

void RobotComponent::on_start(bus::Bus& bus, int64_t utime) {
  bus_ = &bus;
  now_ = utime;
  next_state_ = utime;
  bus.subscribe_msg<hrc::robot_cmd_t>(
      bus::kChannelRobotCmd, [this](const std::string&, const hrc::robot_cmd_t& c) {
        if (c.run_id != run_id()) {
          // Only the selector of this run commands the arm (an LCM bus trusts everyone).
          bus_->count_rejected(bus::kChannelRobotCmd, "a command of another run");
          return;
        }
        const auto now = std::chrono::steady_clock::now();
        for (auto it = frame_arrivals_.rbegin(); it != frame_arrivals_.rend(); ++it) {
          if (it->first <= c.utime) {
            latencies_ms_.push_back(
                std::chrono::duration<double, std::milli>(now - it->second).count());
            break;
          }
        }
        inbox_.push_back(c);
      });
  // Heartbeats: the lockstep acks of the processes that host the selector or the
  // recognizer (their names join their components with '+').
  bus.subscribe_msg<hrc::sim_clock_t>(
      bus::kChannelSimAck, [this](const std::string&, const hrc::sim_clock_t& ack) {
        const std::string& who = ack.component;
        if (who.find("selector") == std::string::npos &&
            who.find("recognizer") == std::string::npos) {
          return;
        }
        int64_t& last = heartbeats_[who];
        last = std::max(last, ack.utime);
      });
  bus.subscribe_msg<hrc::cell_state_t>(
      bus::kChannelCell,
      [this](const std::string&, const hrc::cell_state_t& c) { cell_inbox_.push_back(c); });
  bus.subscribe_msg<hrc::skeleton_t>(
      bus::kChannelSkeleton,
      [this](const std::string&, const hrc::skeleton_t& s) {
        frame_arrivals_.emplace_back(s.utime, std::chrono::steady_clock::now());
        if (frame_arrivals_.size() > 256) frame_arrivals_.pop_front();
        skeleton_inbox_.push_back(s);
      });
}

std::optional<std::pair<std::string, int64_t>> RobotComponent::silent_since() const {
  std::optional<std::pair<std::string, int64_t>> oldest;
  for (const auto& [who, last] : heartbeats_) {
    if (!oldest || last < oldest->second) oldest = std::make_pair(who, last);
  }
  return oldest;
}

void RobotComponent::on_skeleton(const hrc::skeleton_t& s) {
  // paper 000 §III.A: joint 4 is the wrist the worker reaches with, joint 3 its elbow.
  constexpr int kElbow = kRightElbowIndex, kWrist = kRightWristIndex;
  if (s.person_id != 0 || s.num_joints <= kWrist || s.position.size() <= kWrist ||
      s.confidence.size() <= kWrist) {
    return;
  }
  const auto point = [&](int j) {
    return Eigen::Vector3d(s.position[j][0], s.position[j][1], s.position[j][2]);
  };
  const robot::HumanPose pose{point(kWrist), point(kElbow)};
  if (!gate_.offer(s.utime, pose, s.confidence[kWrist], s.confidence[kElbow])) return;
  const int64_t t = now_;
  body_from_ = body_to_ ? human_at(t) : pose;
  body_to_ = pose;
  body_start_us_ = t;
}

std::optional<robot::HumanPose> RobotComponent::human_at(int64_t utime) {
  if (!body_to_) return std::nullopt;
  const double period_us = 1e6 * params_.executor.safety.camera_period_s;
  const double a =
      std::clamp(static_cast<double>(utime - body_start_us_) / period_us, 0.0, 1.0);
  return robot::HumanPose{body_from_->wrist + a * (body_to_->wrist - body_from_->wrist),
                          body_from_->elbow + a * (body_to_->elbow - body_from_->elbow)};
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
    replans_ += p.replans;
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
  bus_->publish_msg(bus::kChannelRobotState, m);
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
  // Frames captured before the last tick only: across processes a frame published in
  // this tick may already have arrived, and must act from the next tick as embedded.
  // A frame stamped more than a second ahead is dropped.
  std::deque<hrc::skeleton_t> later;
  for (const hrc::skeleton_t& f : skeleton_inbox_) {
    if (f.utime <= now_) {
      on_skeleton(f);
    } else if (f.utime <= now_ + 1000000) {
      later.push_back(f);
    }
  }
  skeleton_inbox_.swap(later);
  const double t_r = params_.executor.safety.reaction_time_s(params_.controller.dt());
  while (now_ + dt_us_ <= utime) {
    const int64_t t = now_ + dt_us_;
    const std::optional<robot::HumanPose> body = human_at(t);
    if (body) {
      world_->move_human(body->elbow, body->wrist, !body_placed_);  // first: placed at rest
      body_placed_ = true;
    }
    // Unseen (never, or not for T_r) while the cell runs: a protective stop; so is a
    // selector or recognizer gone silent, and after silent_stop_s the task ends.
    const std::optional<robot::HumanPose> seen = gate_.current(t, t_r);
    const auto silent = silent_since();
    const double silent_s = silent ? 1e-6 * static_cast<double>(t - silent->second) : 0.0;
    if (silent_s > params_.silent_hold_s) {
      ++silent_hold_steps_;
      if (silent_s > params_.silent_stop_s && executor_->busy() && !silent_stopped_) {
        ++silent_stops_;
        silent_stopped_ = true;
        executor_->abort("stopped: " + silent->first + " went silent for " +
                         std::to_string(silent_s) + " s");
      }
      executor_->step(nullptr, true);
    } else {
      silent_stopped_ = false;
      executor_->step(seen ? &*seen : nullptr, true);
    }
    if (executor_->busy() && executor_->progress().elapsed_s > params_.task_timeout_s) {
      ++tasks_timed_out_;
      executor_->abort("timed out after " + std::to_string(params_.task_timeout_s) + " s");
    }
    const double force = world_->human_contact_force();
    max_hand_force_n_ = std::max(max_hand_force_n_, force);
    // Against the Bullet hand, not the perceived one: whose contact it is, not what the
    // monitor knew. Cheap to skip while the hand cannot reach the arm within a step.
    double toward = 0.0, distance = INFINITY;
    if (body && !world_->human_clear()) {
      const robot::HumanPose truth{world_->hand_position(), body->elbow};
      const auto near = robot::arm_proximity(params_.arm, params_.executor.safety, world_->q(),
                                             world_->qd(), truth, world_->held_object() >= 0);
      toward = near.toward_speed_mps;
      distance = near.distance_m;
    }
    contacts_.update(force, toward, distance, executor_->monitor().speed_scale() > 0.0,
                     params_.controller.dt());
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

}  // namespace hrc::cell
