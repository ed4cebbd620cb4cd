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
};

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
  const TaskProgress& progress() const { return progress_; }
  /// Events since the last call, oldest first.
  std::vector<Delivery> take_events();
  /// Called for every event as it happens (in addition to the queue).
  void set_event_callback(std::function<void(const Delivery&)> callback) {
    callback_ = std::move(callback);
  }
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
