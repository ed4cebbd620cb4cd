#include "robot/task_executor.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <sstream>

#include "common/error.h"
#include "robot/kinematics.h"

namespace hrc::robot {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw ModelError(what);
}

bool positive(double v) { return std::isfinite(v) && v > 0.0; }

bool is_product(ObjectKind k) { return k == ObjectKind::kProduct7 || k == ObjectKind::kProduct13; }

// Distance an arc of the polar reference path sweeps (radius and bearing about the base).
double polar_path_length(const Eigen::Vector2d& base, const Eigen::Vector3d& from,
                         const Eigen::Vector3d& to) {
  const Eigen::Vector2d a = from.head<2>() - base, b = to.head<2>() - base;
  const double dr = b.norm() - a.norm();
  const double dphi = wrap_angle(std::atan2(b.y(), b.x()) - std::atan2(a.y(), a.x()));
  const double r_mean = 0.5 * (a.norm() + b.norm());
  return std::hypot(dr, r_mean * dphi);
}

}  // namespace

const char* motion_name(Motion m) {
  static constexpr const char* kNames[] = {"approach", "grasp", "carry", "place", "return"};
  return kNames[static_cast<int>(m)];
}

void ExecutorParams::validate() const {
  require(positive(cruise_speed_mps) && cruise_speed_mps <= 2.0,
          "ExecutorParams.cruise_speed_mps must be in (0, 2] m/s");
  require(positive(min_motion_s), "ExecutorParams.min_motion_s must be > 0 s");
  require(positive(stroke_s), "ExecutorParams.stroke_s must be > 0 s");
  require(std::isfinite(lift_m) && lift_m >= 0.0 && lift_m <= 0.1,
          "ExecutorParams.lift_m must be in [0, 0.1] m (the arm plane is 0.15 m above the table)");
  require(std::isfinite(settle_s) && settle_s >= 0.0, "ExecutorParams.settle_s must be >= 0 s");
  require(positive(arrive_tol_m), "ExecutorParams.arrive_tol_m must be > 0 m");
  require(positive(arrive_timeout_s), "ExecutorParams.arrive_timeout_s must be > 0 s");
  require(std::isfinite(stop_distance_m) && stop_distance_m >= 0.0 && stop_distance_m <= 0.05,
          "ExecutorParams.stop_distance_m must be in [0, 0.05] m");
  require(max_replans >= 0, "ExecutorParams.max_replans must be >= 0");
  require(positive(detour_speed_mps) && detour_speed_mps <= 2.0,
          "ExecutorParams.detour_speed_mps must be in (0, 2] m/s");
  safety.validate();
}

std::string ExecutorParams::to_string() const {
  std::ostringstream os;
  os << "ExecutorParams(cruise_speed_mps=" << cruise_speed_mps << ", min_motion_s=" << min_motion_s
     << ", stroke_s=" << stroke_s << ", lift_m=" << lift_m << ", settle_s=" << settle_s
     << ", arrive_tol_m=" << arrive_tol_m << ", arrive_timeout_s=" << arrive_timeout_s
     << ", stop_distance_m=" << stop_distance_m << ", max_replans=" << max_replans
     << ", detour_speed_mps=" << detour_speed_mps
     << ", safety=" << safety.to_string() << ")";
  return os.str();
}

RobotTaskExecutor::RobotTaskExecutor(ScaraWorld& world, TaskSpaceController& controller,
                                     const ExecutorParams& params, const CellLayout& cell)
    : world_(world),
      controller_(controller),
      params_(params),
      cell_(cell),
      monitor_(world.params(), params.safety) {
  params_.validate();
  if (std::abs(world.dt() - controller.params().dt()) > 1e-12) {
    throw ModelError("the world steps " + std::to_string(world.dt()) +
                     " s but the controller runs at " + std::to_string(controller.params().dt()) +
                     " s: build both with the same period");
  }
  if (!controller_.reference_set()) controller_.set_reference(world_.y());
  home_ = home_pose(world_.params());
  for (Station s : {Station::kWs1, Station::kWs3, Station::kWs4, Station::kStorage}) {
    for (ObjectKind k : {ObjectKind::kBlocks, ObjectKind::kProduct7}) {
      for (const Eigen::Vector2d& xy : place_slots(s, k)) {
        try {
          inverse_kinematics(world_.params(), pose_over(xy));
        } catch (const InputError& e) {
          throw ModelError(std::string("the arm cannot reach a place at ") + station_name(s) +
                           ": " + e.what() + "; move the station or lengthen the links");
        }
      }
    }
  }
}

Eigen::Vector3d RobotTaskExecutor::pose_over(const Eigen::Vector2d& xy) const {
  const Eigen::Vector2d d = xy - world_.params().base_position.head<2>();
  return {xy.x(), xy.y(), std::atan2(d.y(), d.x())};
}

std::vector<Eigen::Vector2d> RobotTaskExecutor::place_slots(Station s, ObjectKind kind) const {
  const Eigen::Vector2d c = cell_.position(s).head<2>();
  std::vector<Eigen::Vector2d> slots;
  if (s == Station::kStorage) {
    if (kind == ObjectKind::kBlocks) return {c + Eigen::Vector2d(-0.16, 0.0)};
    if (kind == ObjectKind::kContainer) return {c + Eigen::Vector2d(-0.16, 0.10)};
    for (const Eigen::Vector2d& o : {Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(0.10, 0.0),
                                     Eigen::Vector2d(0.0, 0.10), Eigen::Vector2d(0.10, 0.10)}) {
      slots.push_back(c + o);
    }
    return slots;
  }
  // Work stations: the slot nearest the robot first, then beside it.
  const Eigen::Vector2d to_robot = (world_.params().base_position.head<2>() - c).normalized();
  const Eigen::Vector2d side(-to_robot.y(), to_robot.x());
  for (const Eigen::Vector2d& o : {Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(0.0, 0.11),
                                   Eigen::Vector2d(0.0, -0.11), Eigen::Vector2d(0.11, 0.0)}) {
    slots.push_back(c + o(0) * to_robot + o(1) * side);
  }
  return slots;
}

Eigen::Vector3d RobotTaskExecutor::square_place_pose(const Eigen::Vector2d& xy,
                                                     double object_yaw) const {
  // The gripper holds the object rigidly, so the object's yaw turns with the tool angle α.
  // Set down square to the station's slot grid, it is aligned with its neighbours, and
  // slots 0.11 m apart leave a gap beside objects up to 0.10 m wide. Set down as it happens
  // to be turned (15° makes a 0.10 m box 0.12 m wide), it is lowered into its neighbour,
  // and through the grasp that contact kicks the light last link.
  const Eigen::Vector3d natural = pose_over(xy);
  const Station s = place_station_;
  const Eigen::Vector2d c = cell_.position(s).head<2>();
  const Eigen::Vector2d to_robot = world_.params().base_position.head<2>() - c;
  const double grid_yaw = s == Station::kStorage ? 0.0 : std::atan2(to_robot.y(), to_robot.x());
  const double yaw_there = object_yaw + natural(2) - pick_pose_(2);
  const double turn = std::remainder(grid_yaw - yaw_there, 0.5 * M_PI);  // within ±45°
  const Eigen::Vector3d square(xy.x(), xy.y(), natural(2) + turn);
  try {
    inverse_kinematics(world_.params(), square);
  } catch (const InputError&) {
    return natural;  // turned, the slot is out of reach: set down as it is
  }
  return square;
}

std::optional<Eigen::Vector2d> RobotTaskExecutor::free_slot(Station s, ObjectKind kind) const {
  const auto objects = world_.objects();
  for (const Eigen::Vector2d& slot : place_slots(s, kind)) {
    bool free = true;
    for (const ObjectInfo& o : objects) {
      if (!o.held && (o.position.head<2>() - slot).norm() < 0.085) free = false;
    }
    if (free) return slot;
  }
  return std::nullopt;
}

int RobotTaskExecutor::find_object(Station s, bool product) const {
  const Eigen::Vector2d c = cell_.position(s).head<2>();
  int best = -1;
  double best_d = 0.15;
  for (const ObjectInfo& o : world_.objects()) {
    if (o.held || is_product(o.kind) != product) continue;
    const double d = (o.position.head<2>() - c).norm();
    if (d < best_d) {
      best_d = d;
      best = o.id;
    }
  }
  return best;
}

void RobotTaskExecutor::start(Task task) {
  if (busy()) {
    throw InputError(std::string("the robot is busy with task ") + task_name(progress_.task) +
                     ": wait for it to end before starting " + task_name(task));
  }
  progress_ = TaskProgress{};
  progress_.task = task;
  progress_.started_s = world_.time_s();
  if (task == Task::kWait) {
    progress_.status = ExecStatus::kDone;
    progress_.message = "waiting";
    return;
  }
  progress_.status = ExecStatus::kRunning;
  object_ = -1;
  // paper 000 §VI.A: supplies come from Storage to WS1, products go from WS3/WS4 to Storage.
  switch (task) {
    case Task::kRefillBlocks:
    case Task::kSupplyContainer: {
      pick_station_ = Station::kStorage;
      place_station_ = Station::kWs1;
      object_kind_ = task == Task::kRefillBlocks ? ObjectKind::kBlocks : ObjectKind::kContainer;
      // Storage is stocked from outside the cell: a supply is always there to pick.
      const Eigen::Vector2d stock = place_slots(Station::kStorage, object_kind_).front();
      for (const ObjectInfo& o : world_.objects()) {
        if (!o.held && o.kind == object_kind_ && (o.position.head<2>() - stock).norm() < 0.03) {
          object_ = o.id;
        }
      }
      if (object_ < 0) object_ = world_.add_object(object_kind_, stock);
      break;
    }
    default: {
      pick_station_ = task_station(task);
      place_station_ = Station::kStorage;
      object_ = find_object(pick_station_, true);
      if (object_ < 0) {
        finish(ExecStatus::kFailed,
               std::string("no finished product at ") + station_name(pick_station_) + " to retrieve");
        return;
      }
      object_kind_ = world_.object(object_).kind;
      break;
    }
  }
  if (place_station_ == Station::kStorage) {
    // Storage is cleared from outside the cell: the oldest products there leave until a
    // place is free.
    for (const ObjectInfo& o : world_.objects()) {
      if (free_slot(place_station_, object_kind_)) break;
      if (!o.held && is_product(o.kind) &&
          (o.position.head<2>() - cell_.position(Station::kStorage).head<2>()).norm() < 0.25) {
        world_.remove_object(o.id);
      }
    }
  }
  const auto place = free_slot(place_station_, object_kind_);
  if (!place) {
    finish(ExecStatus::kFailed, std::string("no free place at ") + station_name(place_station_));
    return;
  }
  const ObjectInfo picked = world_.object(object_);
  pick_pose_ = pose_over(picked.position.head<2>());
  place_pose_ = square_place_pose(*place, picked.yaw);
  begin_motion(Motion::kApproach);
}

double RobotTaskExecutor::motion_time(const Eigen::Vector3d& from, const Eigen::Vector3d& to) const {
  const double length = polar_path_length(world_.params().base_position.head<2>(), from, to);
  return std::max(params_.min_motion_s, length / params_.cruise_speed_mps);
}

void RobotTaskExecutor::begin_motion(Motion m) {
  progress_.motion = static_cast<int>(m);
  motion_clock_s_ = 0.0;
  wait_s_ = 0.0;
  stroke_phase_ = 0.0;
  grasped_ = released_ = false;
  settle_left_s_ = params_.settle_s;
  detour_.clear();
  detour_next_ = 0;
  motion_replans_ = 0;
  leaving_wall_ = false;
  const Eigen::Vector3d from = controller_.y_ref();
  switch (m) {
    case Motion::kApproach:
      controller_.move_to(pick_pose_, motion_time(from, pick_pose_));
      break;
    case Motion::kCarry:
      controller_.move_to(place_pose_, motion_time(from, place_pose_));
      break;
    case Motion::kReturn:
      controller_.move_to(home_, motion_time(from, home_));
      break;
    case Motion::kGrasp:
    case Motion::kPlace:
      break;
  }
}

void RobotTaskExecutor::finish(ExecStatus status, const std::string& message) {
  progress_.status = status;
  progress_.message = message;
  progress_.motion = -1;
  progress_.elapsed_s = world_.time_s() - progress_.started_s;
  if (status == ExecStatus::kFailed) {
    // Put down whatever is held and go home.
    if (world_.held_object() >= 0) {
      world_.set_grasp_lift(0.0);
      world_.release();
    }
    controller_.stop_motion();
    controller_.move_to(home_, motion_time(controller_.y_ref(), home_));
  }
}

void RobotTaskExecutor::emit(ObjectEvent event, Station station, ObjectKind kind, int id) {
  Delivery d;
  d.utime = world_.utime();
  d.task = progress_.task;
  d.event = event;
  d.station = station;
  d.kind = kind;
  d.object_id = id;
  events_.push_back(d);
  if (callback_) callback_(d);
}

std::vector<Delivery> RobotTaskExecutor::take_events() {
  std::vector<Delivery> out;
  out.swap(events_);
  return out;
}

bool RobotTaskExecutor::arrived(const Eigen::Vector3d& target) const {
  const Eigen::Vector3d y = world_.y();
  return !controller_.motion_active() && (y - target).head<2>().norm() <= params_.arrive_tol_m &&
         world_.qd().norm() < 0.05;
}

std::optional<ToolLoad> RobotTaskExecutor::held_load() const {
  const int id = world_.held_object();
  if (id < 0) return std::nullopt;
  // The object's box in the tool frame: its centre, and the tool-frame bounding box of its
  // footprint (it turns with the tool, so the relative yaw stays as grasped).
  const ObjectInfo o = world_.object(id);
  const Eigen::Vector3d y = world_.y();
  const double c = std::cos(y.z()), s = std::sin(y.z());
  const Eigen::Vector2d d = o.position.head<2>() - y.head<2>();
  const double a = o.yaw - y.z(), ca = std::abs(std::cos(a)), sa = std::abs(std::sin(a));
  ToolLoad load;
  load.offset = {c * d.x() + s * d.y(), -s * d.x() + c * d.y(),
                 o.position.z() - world_.params().base_position.z()};
  load.half_extents = {ca * o.half_extents.x() + sa * o.half_extents.y(),
                       sa * o.half_extents.x() + ca * o.half_extents.y(), o.half_extents.z()};
  return load;
}

bool RobotTaskExecutor::near_wall() const {
  return !world_.walls_touched(world_.q(), params_.stop_distance_m, held_load()).empty();
}

void RobotTaskExecutor::blocked(Motion m, const Eigen::Vector3d& target, const char* why) {
  std::ostringstream os;
  os << motion_name(m) << " blocked: " << why << ", the tool "
     << (world_.y() - target).head<2>().norm() << " m from its target";
  if (!planner_) return finish(ExecStatus::kFailed, os.str());
  if (motion_replans_ >= params_.max_replans) {
    os << "; re-planned " << motion_replans_ << "x and still blocked";
    return finish(ExecStatus::kFailed, os.str());
  }
  ++motion_replans_;
  ++progress_.replans;
  BlockedMotion b;
  b.motion = m;
  b.pose = world_.y();
  b.target = target;
  b.load = held_load();
  b.elbow_sign = world_.q()(1) >= 0.0 ? 1 : -1;
  b.attempt = progress_.replans;
  // The plan is computed within this control period: the simulated clock does not move
  // while it runs (in the lockstep cell the other components wait for this tick, for the
  // wall-clock time the planner's episode budget bounds), and the arm holds still where
  // it stopped.
  Detour d;
  try {
    d = planner_(world_, b);
  } catch (const std::exception& e) {
    os << "; re-planning failed: " << e.what();
    return finish(ExecStatus::kFailed, os.str());
  }
  progress_.replan_episodes += d.episodes;
  progress_.replan_seconds += d.seconds;
  if (d.waypoints.empty()) {
    os << "; re-planned (" << d.episodes << " episodes): " << d.summary;
    return finish(ExecStatus::kFailed, os.str());
  }
  detour_ = d.waypoints;
  detour_next_ = 0;
  wait_s_ = 0.0;
  leaving_wall_ = true;
  // From where the arm stopped, not from the target the reference already reached.
  controller_.set_reference(world_.y());
}

void RobotTaskExecutor::step(const Eigen::Vector3d* wrist) {
  if (wrist == nullptr) return step(nullptr, false);
  const HumanPose hand{*wrist, *wrist};
  step(wrist->allFinite() ? &hand : nullptr, true);
}

void RobotTaskExecutor::step(const HumanPose* human, bool present) {
  const double dt = world_.dt();
  const bool holding = world_.held_object() >= 0;
  const double scale =
      human || present ? monitor_.update(human, world_.q(), world_.qd(),
                                      controller_.reference_velocity(), holding, dt)
                    : monitor_.update_clear(dt);
  if (!busy()) {
    controller_.step(world_, scale);
    return;
  }
  progress_.elapsed_s = world_.time_s() - progress_.started_s;
  motion_clock_s_ += dt;
  const Motion m = static_cast<Motion>(progress_.motion);
  switch (m) {
    case Motion::kApproach:
    case Motion::kCarry:
    case Motion::kReturn: {
      const Eigen::Vector3d& target =
          m == Motion::kApproach ? pick_pose_ : m == Motion::kCarry ? place_pose_ : home_;
      const int64_t fast_steps = world_.fast_step_count();
      controller_.step(world_, scale);
      // No wall near the arm when the step took the contact-free fast path; otherwise
      // an obstacle in the way stops the motion before the arm touches it (safety first).
      if (world_.num_walls() > 0 && world_.fast_step_count() == fast_steps) {
        const bool near = near_wall();
        if (near && !leaving_wall_) {
          blocked(m, target, "an obstacle in the way");
          break;
        }
        leaving_wall_ = leaving_wall_ && near;
      }
      if (detour_next_ < detour_.size()) {
        // Following a detour: the next waypoint once the reference reached the last one.
        if (!controller_.motion_active()) {
          const Eigen::Vector3d from = controller_.y_ref(), to = detour_[detour_next_++];
          const double length =
              (to - from).head<2>().norm() +
              world_.params().link_length(2) * std::abs(wrap_angle(to.z() - from.z()));
          controller_.move_to(to, std::max(0.3, length / params_.detour_speed_mps),
                              PathShape::kLinear);
          // Only the first leg, from where the arm stopped, may start near the wall.
          if (detour_next_ > 1) leaving_wall_ = false;
        }
      } else if (arrived(target)) {
        if (m == Motion::kReturn) {
          std::ostringstream os;
          os << task_name(progress_.task) << " done";
          if (progress_.replans > 0) {
            os << " (re-planned " << progress_.replans << "x, " << progress_.replan_episodes
               << " episodes)";
          }
          finish(ExecStatus::kDone, os.str());
        } else {
          begin_motion(m == Motion::kApproach ? Motion::kGrasp : Motion::kPlace);
        }
      } else if (!controller_.motion_active() && scale > 0.0) {
        wait_s_ += dt;
        if (wait_s_ > params_.arrive_timeout_s) blocked(m, target, "the arm stopped short");
      }
      break;
    }
    case Motion::kGrasp: {
      controller_.step(world_, scale);
      if (!grasped_) {
        try {
          world_.grasp(object_, 0.02);
        } catch (const InputError& e) {
          finish(ExecStatus::kFailed, std::string("grasp failed: ") + e.what());
          break;
        }
        grasped_ = true;
      }
      stroke_phase_ = std::min(1.0, stroke_phase_ + scale * dt / params_.stroke_s);
      world_.set_grasp_lift(params_.lift_m * minimum_jerk(stroke_phase_)(0));
      if (stroke_phase_ >= 1.0) {
        emit(ObjectEvent::kPicked, pick_station_, object_kind_, object_);
        begin_motion(Motion::kCarry);
      }
      break;
    }
    case Motion::kPlace: {
      controller_.step(world_, scale);
      if (!released_) {
        stroke_phase_ = std::min(1.0, stroke_phase_ + scale * dt / params_.stroke_s);
        // Lowers to 2 mm above the resting height, then lets go.
        world_.set_grasp_lift(params_.lift_m +
                              (0.002 - params_.lift_m) * minimum_jerk(stroke_phase_)(0));
        if (stroke_phase_ >= 1.0) {
          world_.set_grasp_lift(0.002);
          world_.release();
          released_ = true;
          emit(ObjectEvent::kPlaced, place_station_, object_kind_, object_);
        }
      } else {
        settle_left_s_ -= dt;
        if (settle_left_s_ <= 0.0) begin_motion(Motion::kReturn);
      }
      break;
    }
  }
}

void RobotTaskExecutor::run(int n, const Eigen::Vector3d* wrist) {
  if (n < 0) throw InputError("run: step count " + std::to_string(n) + " must be >= 0");
  for (int k = 0; k < n; ++k) step(wrist);
}

ExecStatus RobotTaskExecutor::run_to_completion(double timeout_s, const Eigen::Vector3d* wrist) {
  if (!std::isfinite(timeout_s) || timeout_s < 0.0) {
    throw InputError("run_to_completion: timeout " + std::to_string(timeout_s) +
                     " s must be finite and >= 0");
  }
  const double end = world_.time_s() + timeout_s;
  while (busy() && world_.time_s() < end) step(wrist);
  return progress_.status;
}

RobotState RobotTaskExecutor::state() const {
  RobotState s;
  s.utime = world_.utime();
  s.q = world_.q();
  s.qd = world_.qd();
  s.tau = controller_.tau();
  s.y = world_.y();
  s.y_ref = controller_.y_ref();
  s.wrench = world_.wrench();
  s.task = busy() ? static_cast<int>(progress_.task) : 0;
  s.motion = busy() ? progress_.motion : -1;
  s.holding = world_.held_object() >= 0;
  s.speed_scale = monitor_.speed_scale();
  s.separation_m = monitor_.separation_m();
  return s;
}

}  // namespace hrc::robot
