#pragma once
/// @file The robot as a component: the Bullet SCARA arm of paper 001 §V.B under its
/// Jacobian-transpose PD controller at the control rate (1 kHz), carrying out the cell's
/// robot tasks of paper 000 §VI.A (HRC_ROBOT_CMD) through robot::RobotTaskExecutor —
/// real Bullet objects grasped with a constraint and carried, speed and separation
/// monitoring around the worker's wrist (HRC_SKELETON joint 4), the contact wrench from
/// Bullet's manifolds — and reporting HRC_ROBOT_STATE at a lower publish rate.
///
/// The Bullet world follows the cell (HRC_CELL): a product the worker puts down at WS3 /
/// WS4 appears there as a product object; blocks and containers the worker takes from
/// WS1 leave the robot's world. Storage is stocked and cleared from outside the cell
/// (robot::RobotTaskExecutor::start).
///
/// The worker (HRC_SKELETON person 0, wrist joint 4 and elbow joint 3) is believed only
/// through robot::HumanGate: a frame of low confidence, outside the cell or reached by a
/// jump faster than any hand is refused, and a believed pose older than the reaction
/// time T_r counts as unseen, which is a protective stop. The arm never moves without a
/// current view of the worker. The believed hand and forearm are kinematic bodies in the
/// arm's Bullet world, moved toward each new pose over one camera period, so a contact
/// with them is measured from Bullet's manifolds (max_hand_force_n).
///
/// A motion blocked by an obstacle is re-planned around it (planning::plan_detour, paper 001
/// §IV) before the task fails; progress() counts the re-plans.
///
/// Faults: a task running longer than task_timeout_s is ended as failed. Across processes
/// the robot watches the lockstep acks of the processes hosting the selector and the
/// recognizer as heartbeats (once it has heard one): with none for silent_hold_s the
/// arm holds still (the monitor's protective stop: reference frozen), and after
/// silent_stop_s the running task is ended (a controlled stop, the arm powered and
/// held). In lockstep a silent process stops the clock, so this acts in wall-clock runs.
///
/// Task reporting on HRC_ROBOT_STATE: `task` is T while task T runs and 0 when idle; a
/// task that failed (executor status kFailed: nothing to retrieve, no free place, arm
/// blocked) is reported by one state with task = −T before the idle states, so the cell
/// (world::RobotTaskWatcher) does not apply it.

#include <chrono>
#include <cstdint>
#include <map>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <hrc/cell_state_t.hpp>
#include <hrc/robot_cmd_t.hpp>
#include <hrc/robot_state_t.hpp>
#include <hrc/sim_clock_t.hpp>
#include <hrc/skeleton_t.hpp>

#include "bus/component.h"
#include "common/cell.h"
#include "robot/controller.h"
#include "robot/params.h"
#include "robot/scara_world.h"
#include "robot/task_executor.h"

namespace hrc::cell {

/// Parameters of the robot component.
struct RobotParams {
  robot::ScaraParams arm;              ///< the SCARA arm
  robot::ControllerParams controller;  ///< eq. (2) gains and the control rate (1 kHz)
  robot::ExecutorParams executor;      ///< task motions and speed-and-separation monitoring
  CellLayout layout;                   ///< where the stations are
  double state_rate_hz = 50.0;         ///< HRC_ROBOT_STATE publish rate [Hz]
  double task_timeout_s = 120.0;       ///< a robot task running longer fails [s]
  double silent_hold_s = 0.3;          ///< selector/recognizer silent: hold still [s]
  double silent_stop_s = 2.0;          ///< ... and end the running task [s]

  /// Throws ModelError naming the bad field.
  void validate() const;
};

/// HRC_ROBOT_CMD + HRC_SKELETON + HRC_CELL → RobotTaskExecutor on the Bullet arm →
/// HRC_ROBOT_STATE. A command while a task runs (or with an invalid task number) is
/// counted and ignored; a command of another run (robot_cmd_t::run_id not this
/// component's run_id()) is refused and counted as rejected on HRC_ROBOT_CMD.
class RobotComponent final : public bus::Component {
 public:
  /// Throws ModelError for invalid parameters or a cell the arm cannot reach.
  explicit RobotComponent(const RobotParams& params = {}, std::string name = "robot");
  ~RobotComponent() override;
  void on_start(bus::Bus& bus, int64_t utime) override;
  void on_tick(int64_t utime) override;
  void on_join(int64_t utime) override { now_ = next_state_ = utime; }

  /// Tasks the executor finished (kDone), and those it failed (kFailed).
  int64_t tasks_done() const { return tasks_done_; }
  int64_t tasks_failed() const { return tasks_failed_; }
  /// Blocked motions re-planned, over the tasks that ended.
  int64_t replans() const { return replans_; }
  /// Commands ignored because busy or invalid.
  int64_t commands_ignored() const { return ignored_; }
  /// Products added at WS3 / WS4 because the cell reported them; products the cell
  /// reported that found no free place in the robot's world.
  int64_t products_added() const { return products_added_; }
  int64_t products_unplaced() const { return products_unplaced_; }
  /// Control periods run with physics, and all control periods.
  int64_t physics_steps() const;
  int64_t control_steps() const { return control_steps_; }
  /// Largest normal force between the arm and the worker's hand/forearm bodies in any
  /// physics step so far [N].
  double max_hand_force_n() const { return max_hand_force_n_; }
  /// The arm's share of those forces (robot::ContactAttribution): what its own motion
  /// presses into the hand. A worker striking an arm that is held counts only in
  /// max_hand_force_n [N].
  double max_hand_force_by_arm_n() const { return contacts_.max_force_n(); }
  /// Fastest approach of the arm toward the hand at the onset of a contact [m/s].
  double max_contact_approach_mps() const { return contacts_.max_onset_approach_mps(); }
  /// Control periods spent in a protective stop (worker unseen).
  int64_t protective_stop_steps() const { return executor_->monitor().protective_stop_steps(); }
  /// Tasks ended by task_timeout_s; tasks ended because the selector or recognizer went
  /// silent; control periods held still for that silence.
  int64_t tasks_timed_out() const { return tasks_timed_out_; }
  int64_t silent_stops() const { return silent_stops_; }
  int64_t silent_hold_steps() const { return silent_hold_steps_; }
  /// Wall time from the arrival of the newest skeleton frame a command's decision could
  /// have seen (stamped at or before the command) to the command's arrival [ms], one per
  /// command; meaningful when the clock is paced by wall time.
  const std::vector<double>& command_latencies_ms() const { return latencies_ms_; }
  /// Skeleton frames believed and refused, by reason.
  const robot::HumanGateCounts& gate_counts() const { return gate_.counts(); }
  /// The task running, kWait when idle.
  Task task() const;
  /// The executor's progress of the current (or last) task.
  const robot::TaskProgress& progress() const { return executor_->progress(); }
  /// The arm's world.
  const robot::ScaraWorld& world() const { return *world_; }
  /// Puts a static box in the arm's world (something left on the bench) [m, rad]; returns
  /// its wall index. A motion it blocks is re-planned around it.
  int add_obstacle(const Eigen::Vector3d& center, const Eigen::Vector3d& half_extents,
                   double yaw = 0.0) {
    return world_->add_wall(center, half_extents, yaw);
  }
  /// The executor's state (what HRC_ROBOT_STATE carries, before the failure report).
  robot::RobotState state() const { return executor_->state(); }

 private:
  void on_cell(const hrc::cell_state_t& c);
  void add_products(Station s, int n);
  void remove_supplies(robot::ObjectKind kind, int n);
  void after_executor();
  void publish_state(int64_t utime);
  void on_skeleton(const hrc::skeleton_t& s);
  std::optional<robot::HumanPose> human_at(int64_t utime);
  /// The heartbeat that has been silent longest, and since when [us]; nullopt while
  /// every watched process answers.
  std::optional<std::pair<std::string, int64_t>> silent_since() const;

  RobotParams params_;
  bus::Bus* bus_ = nullptr;
  std::unique_ptr<robot::ScaraWorld> world_;
  std::unique_ptr<robot::TaskSpaceController> controller_;
  std::unique_ptr<robot::RobotTaskExecutor> executor_;
  int64_t now_ = 0;
  int64_t dt_us_ = 1000;
  int64_t state_period_us_ = 20000;
  int64_t next_state_ = 0;
  int64_t control_steps_ = 0;
  std::deque<hrc::robot_cmd_t> inbox_;
  std::deque<hrc::cell_state_t> cell_inbox_;
  std::deque<hrc::skeleton_t> skeleton_inbox_;
  robot::HumanGate gate_;
  // The hand/forearm bodies move from body_from_ to body_to_ over one camera period.
  std::optional<robot::HumanPose> body_from_, body_to_;
  int64_t body_start_us_ = 0;
  bool body_placed_ = false;
  double max_hand_force_n_ = 0.0;
  robot::ContactAttribution contacts_;
  std::optional<hrc::cell_state_t> last_cell_;
  bool was_busy_ = false;
  Task failed_report_ = Task::kWait;  // a failed task to report once as −T
  std::map<std::string, int64_t> heartbeats_;  // watched process name -> last ack utime
  std::deque<std::pair<int64_t, std::chrono::steady_clock::time_point>> frame_arrivals_;
  std::vector<double> latencies_ms_;
  int64_t tasks_timed_out_ = 0;
  int64_t silent_stops_ = 0;
  int64_t silent_hold_steps_ = 0;
  bool silent_stopped_ = false;
  int64_t tasks_done_ = 0;
  int64_t tasks_failed_ = 0;
  int64_t replans_ = 0;
  int64_t ignored_ = 0;
  int64_t products_added_ = 0;
  int64_t products_unplaced_ = 0;
};

}  // namespace hrc::cell
