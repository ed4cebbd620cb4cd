#pragma once
/// @file A simulated worker doing the assembly task of paper 000 §VI.A: a state machine
/// over collect (WS1) → assemble (WS2) → place (WS3 / WS4) for four assemblies, moving
/// the right wrist with minimum-jerk reaches and posing a COCO-18 body around it, with
/// the human errors and habits of §VI.B. Deterministic from a seed; no wall clock.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <deque>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "common/cell.h"
#include "sim/inventory.h"
#include "sim/profile.h"
#include "sim/skeleton.h"

namespace hrc::sim {

/// What the worker is doing.
enum class Phase : int {
  kIdle = 0,     ///< before begin_task()
  kMoving = 1,   ///< reaching between positions (including passing over a station)
  kWorking = 2,  ///< dwelling at a station doing the real work
  kRedoing = 3,  ///< an aborted visit (human error) and the way out and back
  kWaiting = 4,  ///< hand at rest, waiting for the robot (WS1 empty, WS3 / WS4 full)
  kResting = 5,  ///< hand resting near a neighbouring station during the WS2 work
  kDone = 6,     ///< all four products placed
};
const char* phase_name(Phase p);

/// One true visit of a station (ground truth for access accuracy, paper 000 §VI.A).
struct WorkInterval {
  Station station = Station::kWs1;
  int64_t start_utime = 0;  ///< hand arrived [us]
  int64_t end_utime = 0;    ///< hand left [us]
  bool was_error = false;   ///< an aborted visit that the worker then redid
  int assembly_size = 0;    ///< blocks of the assembly this visit belongs to
};

/// The number a worker types to correct the robot (paper 000 §V.B).
struct Feedback {
  int64_t utime = 0;       ///< when the number is entered [us]
  Task task = Task::kWait; ///< the task the robot should have chosen
};

/// The worker's true state, for the oracle and for metrics.
struct WorkerTruth {
  int64_t utime = 0;                     ///< [us]
  Phase phase = Phase::kIdle;
  std::optional<Station> current_station;  ///< where the hand works now, if anywhere
  std::optional<Station> next_station;     ///< the next station the hand will work at
  Task waiting_for = Task::kWait;  ///< the robot task the worker waits for (kWaiting)
  int assembly_index = 0;          ///< assemblies begun, 0..4 (current one is index-1)
  int assembly_size = 0;           ///< blocks of the current assembly (0 if none)
  int products_placed = 0;         ///< products put down at WS3 / WS4
  Eigen::Vector3d wrist = Eigen::Vector3d::Zero();  ///< true right wrist, no noise [m]
};

/// One camera frame of the simulated worker.
struct SkeletonFrame {
  int64_t utime = 0;         ///< [us]
  JointPositions position = JointPositions::Zero();  ///< cell frame [m]; NaN if not seen
  JointConfidence confidence = JointConfidence::Zero();  ///< [0, 1]; 0 if not seen
};

/// A simulated worker. Not thread-safe; every draw comes from its seed.
class SimulatedWorker {
 public:
  /// Throws ModelError if the profile or body is invalid.
  SimulatedWorker(const WorkerProfile& profile, uint64_t seed,
                  const CellLayout& layout = CellLayout(), const BodyModel& body = BodyModel());

  /// Starts task number `task_index` (0-based over the whole study; tasks >=
  /// profile.demo_tasks are after the demonstrations, paper 000 §VI.B step (1)) at
  /// `start_utime` [us] for `inventory`: a new assembly order, new per-task work positions.
  /// Throws InputError if task_index < 0 or the inventory does not ask for 7- and 13-block
  /// assemblies.
  void begin_task(int task_index, const Inventory& inventory, int64_t start_utime);

  /// Advances the worker by `dt` [s] (> 0, finite), doing its steps on `inventory` (collect,
  /// finish, place) as they complete. Throws InputError for a bad dt or before begin_task().
  void step(double dt, Inventory& inventory);

  /// Current simulated time [us].
  int64_t utime() const { return now_; }
  /// The skeleton now, stamped `utime` [us]: the body posed around the wrist plus camera
  /// noise and dropouts drawn from (seed, utime), so the same call gives the same frame.
  SkeletonFrame skeleton(int64_t utime) const;
  /// The true wrist position now, without camera noise [m].
  const Eigen::Vector3d& wrist() const { return wrist_; }
  /// Where the wrist waits between reaches: hands in front of the body, above the table's
  /// front edge, clear of every station [m].
  Eigen::Vector3d rest_position() const;
  /// Ground truth now.
  WorkerTruth truth() const;
  /// Every true work interval so far (this task and earlier ones), in the order they
  /// happened; each task's times start at its begin_task() utime.
  const std::vector<WorkInterval>& work_log() const { return log_; }
  /// All four products placed.
  bool done() const { return phase_ == Phase::kDone; }
  /// The assembly sizes in the order this task makes them.
  const std::vector<int>& assembly_order() const { return order_; }

  /// Whether and when the worker notices a wrong robot decision made at `decision_utime`
  /// [us] and enters the right task number (paper 000 §V.B, §VI.A): nothing if
  /// robot_task == right_task, else with probability notice_prob a Feedback after a
  /// notice_delay draw. Uses its own random stream, so motion does not depend on it.
  std::optional<Feedback> notice(int64_t decision_utime, Task robot_task, Task right_task);

  /// The number typed for a noticed action (paper 000 §VI.A): @p noticed's task, or with
  /// mistype_prob another task number; a mistyped number is then corrected with
  /// revise_prob after a revise_delay draw (returned as the second element).
  std::pair<Feedback, std::optional<Feedback>> type_number(const Feedback& noticed);

  /// Whether and when the worker answers a robot that asks which task to run (beyond the
  /// paper): with answer_prob, `right_task` after a notice_delay draw.
  std::optional<Feedback> answer(int64_t decision_utime, Task right_task);

  const WorkerProfile& profile() const { return profile_; }
  const CellLayout& layout() const { return layout_; }
  /// Work position of station `s` in the current task (nominal + per-task offset) [m].
  Eigen::Vector3d work_position(Station s) const;

 private:
  enum class Stage { kCollect, kAssemble, kPlace };
  enum class SegmentKind { kMove, kWork, kErrorWork, kPause, kWait, kRest };
  struct Segment {
    SegmentKind kind = SegmentKind::kMove;
    Phase phase = Phase::kMoving;
    int64_t duration = 0;  ///< [us]; waits end on a condition instead
    Eigen::Vector3d from = Eigen::Vector3d::Zero();
    Eigen::Vector3d to = Eigen::Vector3d::Zero();
    Station station = Station::kWs1;
    bool log = false;      ///< a work interval to record
    bool was_error = false;
    bool completes_stage = false;
  };

  double lognormal(const Lognormal& d);
  double uniform();
  double normal();
  int64_t to_us(double seconds) const;
  Station stage_station() const;
  double stage_dwell_median() const;
  double draw_dwell();
  Eigen::Vector3d visit_position(Station s);
  void push_reach(const Eigen::Vector3d& from, const Eigen::Vector3d& to, Phase phase);
  void plan_stage(Inventory& inventory);
  void plan_visit(const Eigen::Vector3d& from);
  bool stage_available(const Inventory& inventory) const;
  Task stage_blocker(const Inventory& inventory) const;
  void complete_stage(Inventory& inventory);
  void start_segment(int64_t t0);
  void update_wrist();
  Eigen::Vector3d planned_end() const;

  WorkerProfile profile_;
  CellLayout layout_;
  BodyModel body_;
  uint64_t seed_;
  std::mt19937_64 rng_;
  std::mt19937_64 notice_rng_;
  Eigen::Vector3d drift_dir_ = Eigen::Vector3d::UnitX();

  bool started_ = false;
  int task_index_ = 0;
  int small_size_ = 7;
  int large_size_ = 13;
  std::vector<int> order_;
  int k_ = 0;  ///< index of the current assembly in order_
  Stage stage_ = Stage::kCollect;
  int placed_ = 0;
  std::array<Eigen::Vector3d, kNumStations> task_offset_{};
  double scatter_ = 0.0;

  int64_t now_ = 0;
  Phase phase_ = Phase::kIdle;
  std::deque<Segment> plan_;
  bool in_segment_ = false;
  Segment seg_;
  int64_t seg_start_ = 0;
  Task waiting_for_ = Task::kWait;
  Eigen::Vector3d wrist_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d tremor_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d last_end_ = Eigen::Vector3d::Zero();  ///< where the last segment ended
  std::vector<WorkInterval> log_;
};

}  // namespace hrc::sim
