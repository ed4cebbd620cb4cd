#pragma once
/// @file Running the cell: the run configuration, the set of components a process hosts,
/// and EmbeddedRun — every component in one process on memq:// with the simulated clock,
/// deterministic for a seed (the same seed writes the same log bytes).
///
/// Python binding (hrc_cpp._core.runtime), for `hrc run` / `hrc log`:
///   RunConfig()                 fields below, validate(), __repr__
///   EmbeddedRun(config).run()   -> TaskSummary (GIL released while running)
///   TaskSummary                 fields below (messages: dict channel -> ChannelStats)
///   ChannelStats                published, received, decode_errors
///   load_cell_model(dir)        -> CellModel (skts, tracker fields, markov_counts, ...)
///   access_accuracy(truth, recognized, skt_station) -> (visits, recognized)

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "bus/bus.h"
#include "cell/perception.h"
#include "cell/robot_component.h"
#include "cell/selector_component.h"
#include "model/bundle.h"
#include "selection/decision.h"
#include "world/world.h"

namespace hrc::runs {

/// What one run of the cell does. Plain fields; validate() says what to fix.
struct RunConfig {
  /// The simulated worker: sim::parse_profile key/values (`base` a shipped profile,
  /// `name`, field overrides such as `wrist_noise`).
  std::map<std::string, std::string> profile{{"base", "average"}};
  uint64_t seed = 1;         ///< seed of the worker's random streams
  int task_index = 0;        ///< the task's number in the study (>= demo_tasks: after demos)
  /// "operator" (the robot run by the skilled-operator oracle: demonstrations, §VI.B
  /// step (1)), "rule_based" (paper 000 §IV), "training" (§V.B: the rule acts, the
  /// worker's feedback teaches) or "after_learning" (§V.A, §V.C: the learned MDP).
  selection::Mode mode = selection::Mode::kRuleBased;
  /// The teaching journal (training: resumed and appended; after_learning: read, and
  /// appended with reteach). Required by both learning modes.
  std::string learning_path;
  bool reteach = false;      ///< after_learning keeps learning from feedback (beyond §V.C)
  double ask_margin = 0.0;   ///< after_learning asks when Q* margins are below it; 0 never
  std::string lcm_url = "memq://";  ///< LCM provider URL
  double duration_s = 300.0;  ///< task time limit [s] (paper 000 §VI.A: about 5 minutes)
  bool stop_when_finished = true;  ///< end early once every product is stored
  /// Cell-model bundle directory (required by rule_based; optional with operator, where
  /// it adds the recognizer and estimator and so access accuracy).
  std::string model_dir;
  std::string log_path;       ///< LCM log to write; empty: none
  int64_t tick_us = 10000;    ///< lockstep tick [us]; every component runs once per tick
  double control_rate_hz = 1000.0;   ///< robot control and physics rate [Hz]
  double robot_state_rate_hz = 50.0;  ///< HRC_ROBOT_STATE rate [Hz]
  double skeleton_rate_hz = 30.0;     ///< HRC_SKELETON rate [Hz]
  double decision_period_s = 0.5;     ///< fastest re-decision while the robot idles [s]

  /// Throws ModelError (InputError for a bad URL) naming the field and what to do.
  void validate() const;
  std::string to_string() const;
};

/// Ground truth vs recognition (paper 000 §VI.C): "the ratio of the number of correct
/// access decisions to the number of times a worker actually worked on each SKT".
struct AccessAccuracy {
  int64_t visits = 0;      ///< true work visits at stations that have an SKT
  int64_t recognized = 0;  ///< of those, visits overlapped by an access of an SKT there
  int64_t accesses = 0;    ///< recognized accesses of SKTs at a station
  int64_t false_accesses = 0;  ///< of those, accesses that overlap no true visit there
  /// recognized / visits; NaN without visits.
  double rate() const;
};

/// The one access-accuracy rule (C++ and Python): a true visit [start, end] [us] at a
/// station counts as recognized when a recognized access of an SKT at that station
/// overlaps it at all — the robot's choice turns on the access being recognized, not on
/// how much of the visit it covers. Visits at stations no SKT sits at are not counted.
/// A recognized access that overlaps no true visit of its station is a false access.
AccessAccuracy access_accuracy(const std::vector<sim::WorkInterval>& truth,
                               const std::vector<skt::AccessInterval>& recognized,
                               const std::vector<std::optional<Station>>& skt_station);

/// What one task of a run produced.
struct TaskSummary {
  selection::Mode mode = selection::Mode::kRuleBased;  ///< the run's mode
  uint64_t seed = 0;
  double sim_duration_s = 0.0;    ///< simulated time run [s]
  double wall_s = 0.0;            ///< wall time the run took [s]
  double cpu_s = 0.0;             ///< CPU time this process used during the run [s]
  double achievement_rate = 0.0;  ///< paper 000 §VI.A (made + stored) / 8
  int assemblies_made = 0;
  int stored = 0;
  bool finished = false;          ///< all products stored
  AccessAccuracy access;          ///< needs a model (recognizer)
  int64_t decisions = 0;          ///< HRC_DECISION published
  std::vector<int64_t> decisions_per_task = std::vector<int64_t>(kNumTasks + 1, 0);
  int64_t wrong_decisions = 0;    ///< decisions the operator would not accept
  int64_t feedback = 0;           ///< HRC_FEEDBACK sent by the worker
  int64_t feedback_received = 0;  ///< HRC_FEEDBACK the selector counted
  int64_t feedback_refused = 0;   ///< feedback the selector refused (unknown decision, bad number)
  /// paper 000 Table I: actions the worker should have corrected, corrections given,
  /// late corrections (revisions) — as the simulated worker made them.
  int64_t feedback_should = 0;
  int64_t feedback_given = 0;
  int64_t revisions = 0;
  int64_t actions_judged = 0;     ///< robot actions the worker judged
  int64_t asks = 0;               ///< decisions that asked the worker (after_learning)
  int64_t taught = 0;             ///< steps learned with feedback in this task
  int64_t journal_steps = 0;      ///< steps in the teaching journal after the task
  int64_t robot_tasks_done = 0;   ///< tasks the arm completed
  int64_t robot_tasks_failed = 0; ///< tasks the arm failed (not applied to the cell)
  double max_hand_force_n = 0.0;  ///< largest arm–hand contact force in Bullet [N]
  /// The arm's share of those forces: what its own motion pressed into the hand [N]
  double max_hand_force_by_arm_n = 0.0;
  double max_contact_approach_mps = 0.0;  ///< arm's fastest approach at a contact's onset [m/s]
  int64_t robot_tasks_refused = 0;  ///< finished robot tasks the cell could not apply
  int64_t commands_lost = 0;
  cell::RecognizerCounts recognizer;  ///< frames skipped by reason
  int64_t estimator_rejected = 0;
  int64_t physics_steps = 0;      ///< Bullet steps run
  int64_t control_steps = 0;      ///< control periods (physics or idle)
  std::map<std::string, bus::ChannelStats> messages;  ///< per channel
  int64_t decode_errors = 0;      ///< over all channels
  int64_t rejected = 0;           ///< decoded messages refused, over all channels
  int64_t logged_events = 0;
  /// Faults (multi-process runs): robot tasks ended by the task timeout, or because the
  /// selector or recognizer went silent; messages this process could not publish while
  /// the hub was away, and how often it reconnected.
  int64_t robot_tasks_timed_out = 0;
  int64_t robot_silent_stops = 0;
  int64_t messages_lost = 0;
  int64_t hub_reconnects = 0;
  /// How the run ended: "completed", or "aborted: WHO stopped answering" — then the
  /// summary is partial (the tasks and messages up to the end).
  std::string ended = "completed";
  bool partial = false;
  /// Skeleton-to-command latency at the robot [ms] (wall-clock runs; empty otherwise).
  std::vector<double> command_latency_ms;

  std::string to_string() const;
};

/// The components one process hosts, in tick order, with typed views of each.
struct ComponentSet {
  std::optional<model::CellModel> model;
  std::vector<std::unique_ptr<bus::Component>> components;
  world::WorkerComponent* worker = nullptr;
  world::OperatorComponent* op = nullptr;
  cell::AccessRecognizer* recognizer = nullptr;
  cell::TaskEstimatorComponent* estimator = nullptr;
  cell::SelectorComponent* selector = nullptr;
  cell::RobotComponent* robot = nullptr;
};

/// Component names a process can host: worker (with the cell; and the operator in
/// operator mode), recognizer, estimator, selector, robot; "all" is every one the mode
/// uses.
const std::vector<std::string>& component_names();

/// Builds the named components for @p config (validated). Throws InputError for an
/// unknown name, ModelError if a component needs the model and there is none.
ComponentSet make_components(const RunConfig& config, const std::vector<std::string>& names);

/// Every component in one process on config.lcm_url (memq:// by default) with the
/// simulated clock: tick k at utime k * tick_us runs every component, then delivers what
/// they published, as lockstep does across processes.
class EmbeddedRun {
 public:
  /// Validates @p config.
  explicit EmbeddedRun(RunConfig config);
  /// Runs the task; returns its summary. Throws what the components throw.
  TaskSummary run();
  const RunConfig& config() const { return config_; }

 private:
  RunConfig config_;
};

/// Counts the decisions on the bus by task (any process can host one).
class DecisionTally {
 public:
  explicit DecisionTally(bus::Bus& bus);
  const std::vector<int64_t>& per_task() const { return per_task_; }
  int64_t total() const { return total_; }

 private:
  std::vector<int64_t> per_task_ = std::vector<int64_t>(kNumTasks + 1, 0);
  int64_t total_ = 0;
};

/// Fills a summary from the components hosted here and the bus after a run.
TaskSummary summarize(const RunConfig& config, const ComponentSet& set, const bus::LcmBus& bus,
                      const DecisionTally& tally, double sim_duration_s, double wall_s);

}  // namespace hrc::runs
