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
/// A motion blocked by an obstacle is re-planned around it (space::plan_detour, paper 001
/// §IV) before the task fails; progress() counts the re-plans.
///
/// Task reporting on HRC_ROBOT_STATE: `task` is T while task T runs and 0 when idle; a
/// task that failed (executor status kFailed: nothing to retrieve, no free place, arm
/// blocked) is reported by one state with task = −T before the idle states, so the cell
/// (runtime::RobotTaskWatcher) does not apply it.

#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <hrc/cell_state_t.hpp>
#include <hrc/robot_cmd_t.hpp>
#include <hrc/robot_state_t.hpp>
#include <hrc/skeleton_t.hpp>

#include "common/cell.h"
#include "robot/controller.h"
#include "robot/params.h"
#include "robot/scara_world.h"
#include "robot/task_executor.h"
#include "runtime/component.h"

namespace hrc::runtime {

/// Parameters of the robot component.
struct RobotParams {
  robot::ScaraParams arm;              ///< the SCARA arm
  robot::ControllerParams controller;  ///< eq. (2) gains and the control rate (1 kHz)
  robot::ExecutorParams executor;      ///< task motions and speed-and-separation monitoring
  CellLayout layout;                   ///< where the stations are
  double state_rate_hz = 50.0;         ///< HRC_ROBOT_STATE publish rate [Hz]

  /// Throws ModelError naming the bad field.
  void validate() const;
};

/// HRC_ROBOT_CMD + HRC_SKELETON + HRC_CELL → RobotTaskExecutor on the Bullet arm →
/// HRC_ROBOT_STATE. A command while a task runs (or with an invalid task number) is
/// counted and ignored.
class RobotComponent final : public Component {
 public:
  /// Throws ModelError for invalid parameters or a cell the arm cannot reach.
  explicit RobotComponent(const RobotParams& params = {}, std::string name = "robot");
  ~RobotComponent() override;
  void on_start(Bus& bus, int64_t utime) override;
  void on_tick(int64_t utime) override;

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
  /// Control periods spent in a protective stop (worker unseen).
  int64_t protective_stop_steps() const { return executor_->monitor().protective_stop_steps(); }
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

  RobotParams params_;
  Bus* bus_ = nullptr;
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
  std::optional<hrc::cell_state_t> last_cell_;
  bool was_busy_ = false;
  Task failed_report_ = Task::kWait;  // a failed task to report once as −T
  int64_t tasks_done_ = 0;
  int64_t tasks_failed_ = 0;
  int64_t replans_ = 0;
  int64_t ignored_ = 0;
  int64_t products_added_ = 0;
  int64_t products_unplaced_ = 0;
};

}  // namespace hrc::runtime
