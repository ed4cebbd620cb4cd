#pragma once
/// @file The robot as a component: the Bullet SCARA arm of paper 001 §V.B under its
/// Jacobian-transpose PD controller at the control rate (1 kHz), carrying out the cell's
/// robot tasks of paper 000 §VI.A (HRC_ROBOT_CMD) and reporting HRC_ROBOT_STATE at a
/// lower publish rate.

#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <hrc/robot_cmd_t.hpp>
#include <hrc/robot_state_t.hpp>
#include <hrc/skeleton_t.hpp>

#include "common/cell.h"
#include "robot/controller.h"
#include "robot/params.h"
#include "robot/scara_world.h"
#include "runtime/component.h"

namespace hrc::runtime {

/// Parameters of the robot component.
struct RobotParams {
  robot::ScaraParams arm;              ///< the SCARA arm
  robot::ControllerParams controller;  ///< eq. (2) gains and the control rate (1 kHz)
  CellLayout layout;                   ///< where the stations are
  double state_rate_hz = 50.0;         ///< HRC_ROBOT_STATE publish rate [Hz]
  double tool_speed = 0.5;             ///< mean tool speed of a transfer [m/s]
  double min_motion_s = 1.0;           ///< shortest transfer [s]
  double grasp_s = 0.5;                ///< time to grasp or release at a station [s]
  /// Speed-and-separation scaling (not in the papers): full speed beyond
  /// slow_distance_m + ramp_m from the worker's wrist, min_speed_scale within
  /// slow_distance_m [m].
  double slow_distance_m = 0.10;
  double ramp_m = 0.30;
  double min_speed_scale = 0.25;

  /// Throws ModelError naming the bad field.
  void validate() const;
};

/// The pick and place stations of a robot task (task_station is the one the worker
/// shares): refill and supply carry from Storage to WS1, retrievals from WS3 / WS4 to
/// Storage. Throws InputError for kWait.
std::pair<Station, Station> task_route(Task task);

/// HRC_ROBOT_CMD (+ HRC_SKELETON for separation) → the arm moves → HRC_ROBOT_STATE.
/// A task runs as motions home → pick (0), grasp (1), pick → place (2), release (3),
/// place → home (4); the state's task returns to 0 when the last motion ends.
/// A command while a task runs is counted and ignored.
class RobotComponent final : public Component {
 public:
  explicit RobotComponent(const RobotParams& params = {}, std::string name = "robot");
  ~RobotComponent() override;
  void on_start(Bus& bus, int64_t utime) override;
  void on_tick(int64_t utime) override;

  /// Tasks finished, commands ignored because busy or invalid.
  int64_t tasks_done() const { return tasks_done_; }
  int64_t commands_ignored() const { return ignored_; }
  /// Control periods run with physics, and advanced while at rest.
  int64_t physics_steps() const;
  int64_t control_steps() const { return control_steps_; }
  /// The task running, kWait when idle.
  Task task() const { return task_; }
  /// The arm's world.
  const robot::ScaraWorld& world() const { return *world_; }

 private:
  struct Motion {
    bool dwell = false;
    Eigen::Vector3d goal = Eigen::Vector3d::Zero();
    double duration_s = 0.0;
  };
  Eigen::Vector3d pose_at(Station s) const;
  void start_task(Task task, int64_t decision_id);
  void start_motion();
  void control_step();
  void publish_state(int64_t utime);
  double speed_scale() const;

  RobotParams params_;
  Bus* bus_ = nullptr;
  std::unique_ptr<robot::ScaraWorld> world_;
  std::unique_ptr<robot::TaskSpaceController> controller_;
  Eigen::Vector3d home_ = Eigen::Vector3d::Zero();
  int64_t start_utime_ = 0;
  int64_t now_ = 0;
  int64_t dt_us_ = 1000;
  int64_t state_period_us_ = 20000;
  int64_t next_state_ = 0;
  int64_t control_steps_ = 0;
  std::deque<hrc::robot_cmd_t> inbox_;
  std::optional<Eigen::Vector3d> wrist_;
  Task task_ = Task::kWait;
  std::vector<Motion> plan_;
  int motion_ = -1;
  int64_t dwell_left_ = 0;
  bool holding_ = false;
  int64_t tasks_done_ = 0;
  int64_t ignored_ = 0;
};

}  // namespace hrc::runtime
