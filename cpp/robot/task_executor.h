#pragma once
/// @file The robot's tasks of paper 000 §VI.A (refill blocks and supply empty
/// containers at WS1, retrieve finished products from WS3 and WS4 to Storage) as
/// sequences of motions of the SCARA arm, stepped at the control rate, with speed and
/// separation monitoring around the worker's wrist (paper 000 §IV, safety first).

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "common/cell.h"
#include "robot/controller.h"
#include "robot/robot_state.h"
#include "robot/safety.h"
#include "robot/scara_world.h"

namespace hrc::robot {

/// Timing and tolerances of the task motions.
struct ExecutorParams {
  /// Mean tool speed along a carry/approach path; a motion lasts path length / speed
  /// (at least min_motion_s) [m/s].
  double cruise_speed_mps = 0.35;
  /// Shortest approach/carry/return motion [s].
  double min_motion_s = 1.5;
  /// Gripper stroke: time to lift a grasped object or lower it to the table [s].
  double stroke_s = 0.6;
  /// Height the object is lifted while carried [m]: clears the tallest object (0.07 m)
  /// on the table, so a carried object never sweeps others off their places.
  double lift_m = 0.075;
  /// Dwell after release before returning [s].
  double settle_s = 0.3;
  /// Tool position tolerance to count as arrived [m].
  double arrive_tol_m = 0.004;
  /// Time allowed after the reference has arrived for the tool to arrive [s]; longer
  /// means the arm is blocked and the task fails.
  double arrive_timeout_s = 3.0;
  /// A motion is blocked at once where the arm's links or the held object come this near
  /// a wall (a Bullet contact test of the boxes grown by it, every control period the
  /// physics could touch one) [m]; it stops before touching.
  double stop_distance_m = 0.012;
  /// Re-plans allowed per motion when a detour planner is set; one more block fails it.
  int max_replans = 2;
  /// Tool speed along a re-planned detour [m/s] (path length in x, y plus the tool link
  /// swept by α), slower than cruising: the detour passes close to what blocked the arm.
  double detour_speed_mps = 0.12;
  /// The speed and separation monitor.
  SafetyParams safety;

  /// Throws ModelError naming the first invalid field and what to change.
  void validate() const;
  std::string to_string() const;
};

/// Where the executor is.
enum class ExecStatus : int { kIdle = 0, kRunning = 1, kDone = 2, kFailed = 3 };

/// The motions of a task, in order.
enum class Motion : int { kApproach = 0, kGrasp = 1, kCarry = 2, kPlace = 3, kReturn = 4 };
inline constexpr int kNumMotions = 5;
/// "approach", "grasp", "carry", "place", "return".
const char* motion_name(Motion m);

/// Progress of the current (or last) task.
struct TaskProgress {
  Task task = Task::kWait;         ///< the task
  int motion = -1;                 ///< index of the motion (Motion), −1 when idle
  ExecStatus status = ExecStatus::kIdle;
  std::string message;             ///< why it failed, or what it did
  double started_s = 0.0;          ///< simulated start time [s]
  double elapsed_s = 0.0;          ///< simulated time since start [s]
  int replans = 0;                 ///< blocked motions re-planned (paper 001 §IV)
  int64_t replan_episodes = 0;     ///< Q-learning episodes those re-plans ran
  double replan_seconds = 0.0;     ///< wall-clock time they took [s]
};

/// A motion that stopped short of its target (the arm blocked), as the executor hands
/// it to a detour planner.
struct BlockedMotion {
  Motion motion = Motion::kApproach;
  Eigen::Vector3d pose = Eigen::Vector3d::Zero();    ///< tool pose now (x, y, α)
  Eigen::Vector3d target = Eigen::Vector3d::Zero();  ///< where the motion goes
  std::optional<ToolLoad> load;  ///< the held object as a box in the tool frame
  int elbow_sign = 1;            ///< the arm's elbow branch (sign of θ2)
  int attempt = 1;               ///< re-plans of this task so far, this one included
};

/// A path around what blocked a motion: tool poses to pass through in order, the
/// target last; empty when the planner found none.
struct Detour {
  std::vector<Eigen::Vector3d> waypoints;
  int64_t episodes = 0;  ///< learning episodes it ran
  int states = 0;        ///< lattice states it planned over
  double seconds = 0.0;  ///< wall-clock time [s]
  std::string summary;   ///< what it did, and why no path if none
};

/// Plans a detour in the arm's own world (its walls are the obstacles).
using DetourPlanner = std::function<Detour(const ScaraWorld&, const BlockedMotion&)>;

/// What happened to an object, for the cell's inventory.
enum class ObjectEvent : int { kPicked = 0, kPlaced = 1 };

/// An object picked up from or placed at a station.
struct Delivery {
  int64_t utime = 0;                   ///< when [us]
  Task task = Task::kWait;             ///< during which task
  ObjectEvent event = ObjectEvent::kPlaced;
  Station station = Station::kStorage; ///< where
  ObjectKind kind = ObjectKind::kOther;
  int object_id = -1;                  ///< ScaraWorld object id
};

/// Turns task numbers into motions (approach, grasp, carry, place, return) on a
/// ScaraWorld with a TaskSpaceController, one control period per `step`. Holds
/// references to both: they must outlive the executor.
class RobotTaskExecutor {
 public:
  /// Throws ModelError for invalid parameters or a cell whose stations the arm cannot
  /// reach.
  RobotTaskExecutor(ScaraWorld& world, TaskSpaceController& controller,
                    const ExecutorParams& params = ExecutorParams{},
                    const CellLayout& cell = CellLayout{});

  /// Starts a task; Task::kWait does nothing. Throws InputError while another task runs.
  /// A task that cannot start (nothing to retrieve, no free place) ends at once with
  /// status kFailed and a message.
  void start(Task task);
  /// One control period with the worker's forearm as the robot sees it (nullptr: unseen)
  /// while the worker is `present` in the cell; unseen and present is a protective stop,
  /// not present lets the arm run at full speed.
  void step(const HumanPose* human, bool present);
  /// One control period. `wrist` is the worker's wrist position [m] (cell frame, a hand
  /// without a forearm; NaN: unseen), or nullptr when no worker is in the cell.
  void step(const Eigen::Vector3d* wrist = nullptr);
  /// n control periods with the wrist held where it is.
  void run(int n, const Eigen::Vector3d* wrist = nullptr);
  /// Runs until the task ends or `timeout_s` of simulated time passes; returns the
  /// status.
  ExecStatus run_to_completion(double timeout_s = 60.0, const Eigen::Vector3d* wrist = nullptr);

  /// True while a task runs.
  bool busy() const { return progress_.status == ExecStatus::kRunning; }
  /// Ends the running task as failed with @p why (what is held is put down, the arm
  /// goes home as far as the monitor lets it); nothing when idle.
  void abort(const std::string& why) {
    if (busy()) finish(ExecStatus::kFailed, why);
  }
  const TaskProgress& progress() const { return progress_; }
  /// Events since the last call, oldest first.
  std::vector<Delivery> take_events();
  /// Called for every event as it happens (in addition to the queue).
  void set_event_callback(std::function<void(const Delivery&)> callback) {
    callback_ = std::move(callback);
  }
  /// Sets the planner a blocked motion asks for a detour (none: a blocked motion fails
  /// the task, as without re-planning).
  void set_detour_planner(DetourPlanner planner) { planner_ = std::move(planner); }
  /// Waypoints of the detour the current motion follows (empty when none).
  const std::vector<Eigen::Vector3d>& detour() const { return detour_; }
  /// The publishable state now.
  RobotState state() const;
  /// The tool pose over a point on the table: tool at `xy`, pointing away from the base.
  Eigen::Vector3d pose_over(const Eigen::Vector2d& xy) const;
  /// The places objects are put at a station, in order of preference (xy [m]).
  std::vector<Eigen::Vector2d> place_slots(Station s, ObjectKind kind) const;
  /// The monitor (its last speed scale and separation).
  const SpeedSeparationMonitor& monitor() const { return monitor_; }
  const ExecutorParams& params() const { return params_; }

 private:
  void begin_motion(Motion m);
  void finish(ExecStatus status, const std::string& message);
  void emit(ObjectEvent event, Station station, ObjectKind kind, int id);
  double motion_time(const Eigen::Vector3d& from, const Eigen::Vector3d& to) const;
  bool arrived(const Eigen::Vector3d& target) const;
  void blocked(Motion m, const Eigen::Vector3d& target, const char* why);
  bool near_wall() const;
  std::optional<ToolLoad> held_load() const;
  int find_object(Station s, bool product) const;
  std::optional<Eigen::Vector2d> free_slot(Station s, ObjectKind kind) const;
  /// The tool pose over `xy` at place_station_ that sets the held object (yaw
  /// `object_yaw` [rad] at pick_pose_) square to the station's slot grid.
  Eigen::Vector3d square_place_pose(const Eigen::Vector2d& xy, double object_yaw) const;

  ScaraWorld& world_;
  TaskSpaceController& controller_;
  ExecutorParams params_;
  CellLayout cell_;
  SpeedSeparationMonitor monitor_;
  TaskProgress progress_;
  std::vector<Delivery> events_;
  std::function<void(const Delivery&)> callback_;
  DetourPlanner planner_;
  std::vector<Eigen::Vector3d> detour_;  // waypoints of the current detour
  size_t detour_next_ = 0;               // the next waypoint to move to
  int motion_replans_ = 0;               // re-plans of the current motion
  bool leaving_wall_ = false;            // a detour starts near the wall: no test until clear
  // The task being run.
  Station pick_station_ = Station::kStorage, place_station_ = Station::kStorage;
  int object_ = -1;
  ObjectKind object_kind_ = ObjectKind::kOther;
  Eigen::Vector3d pick_pose_ = Eigen::Vector3d::Zero(), place_pose_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d home_ = Eigen::Vector3d::Zero();
  double motion_clock_s_ = 0.0;   // time in the current motion [s]
  double stroke_phase_ = 0.0;     // gripper stroke progress [0, 1]
  double wait_s_ = 0.0;           // time waiting for arrival after the reference ended [s]
  double settle_left_s_ = 0.0;
  bool grasped_ = false, released_ = false;
};

}  // namespace hrc::robot
