#pragma once
/// @file What a task selector sees (SelectionInput), what it decides (Decision), and
/// the worker's correction (Feedback). Plain values, so the runtime can fill them from
/// the task-process estimate, the cell model and the work log without this area
/// depending on theirs.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "common/cell.h"

namespace hrc::selection {

/// How a decision was made; the numbers equal selection_decision_t's constants.
enum class Mode : int8_t {
  kRuleBased = 1,      ///< paper 000 §IV
  kTraining = 2,       ///< paper 000 §V.B: rule-based choice, Q-learning from feedback
  kAfterLearning = 3,  ///< paper 000 §V.C: MDP + value iteration
  kOperator = 4,       ///< a skilled operator (the study's oracle)
};

/// "rule_based", "training", "after_learning" or "operator".
const char* mode_name(Mode mode);
/// The mode a name means; throws ModelError naming the modes for anything else.
Mode mode_from_name(const std::string& name);
/// The modes a run can be in, in the order the study runs them (paper 000 §VI.B).
inline constexpr std::array<Mode, 4> kRunModes{Mode::kOperator, Mode::kRuleBased, Mode::kTraining,
                                               Mode::kAfterLearning};
/// Whether a run in @p mode learns from the worker's feedback (paper 000 §V).
inline bool is_learning(Mode mode) {
  return mode == Mode::kTraining || mode == Mode::kAfterLearning;
}

/// Everything a selector needs for one decision.
struct SelectionInput {
  int64_t utime = 0;            ///< decision time [us], never decreasing
  int current_skt = -1;         ///< SKT the worker's wrist is in now, −1 if none
  int estimated_next_skt = -1;  ///< SKT the task-process estimate says comes next, −1 unknown
  int previous_skt = -1;        ///< SKT of the previous completed access, −1 if none
  int work_time_class = -1;     ///< class of the current or last work time, −1 if none
  bool human_error = false;     ///< the estimator flagged a human error (§III.C / §IV)
  /// Station of each SKT of the cell model (index = SKT id); nullopt for an SKT that is
  /// at no station. Its size is the number of SKTs.
  std::vector<std::optional<Station>> skt_station;
  /// Completed accesses of each SKT so far (work log), one per SKT [-].
  std::vector<int64_t> skt_access_count;
  /// Times each task 1..4 was executed (index task − 1) [-]. Empty: the selector uses
  /// the counts it keeps from on_task_started / on_task_done.
  std::vector<int64_t> task_executed_count;
  /// Whether the robot can physically run each task 1..4 now (preconditions it knows,
  /// e.g. stock in Storage). Empty: all can run.
  std::vector<bool> robot_can_run;
  /// Distance from the worker's right wrist to each station (index Station) [m]. Empty:
  /// unknown. Used only by a selector with a clearance margin.
  std::vector<double> wrist_distance_m;

  /// Number of SKTs (size of skt_station).
  int num_skts() const { return static_cast<int>(skt_station.size()); }

  /// Throws InputError for SKT ids out of range, vectors of the wrong size, negative
  /// counts, a negative time, or non-finite / negative distances.
  void validate() const;
  std::string to_string() const;
};

/// One decision with its reasons (channel HRC_DECISION, selection_decision_t).
struct Decision {
  int64_t utime = 0;                   ///< decision time [us]
  int64_t decision_id = 0;             ///< 1, 2, 3 … per selector
  Mode mode = Mode::kRuleBased;
  Task task = Task::kWait;             ///< chosen task; kWait = wait
  int current_skt = -1;                ///< as in the input
  int estimated_next_skt = -1;         ///< as in the input
  bool human_error = false;            ///< waited because of a human error
  bool asking = false;                 ///< waits for the worker to say which task (beyond §V.C)
  int state = -1;                      ///< learning state of the decision, −1 if none
  std::array<bool, kNumTasks> executable{};  ///< task t at index t − 1: not excluded
  std::array<double, kNumTasks> priority{};  ///< ranking score of task t (index t − 1)
  std::string reason;                  ///< one line a person can read

  std::string to_string() const;
};

/// The worker's correction (paper 000 §V.B): the task number the robot should have run
/// for a decision.
struct Feedback {
  int64_t utime = 0;        ///< when it was entered [us]
  int64_t decision_id = 0;  ///< the decision it corrects
  Task task = Task::kWait;  ///< the right task (0 = the robot should have waited)
  bool revision = false;    ///< a late correction of what was taught for decision_id

  std::string to_string() const;
};

}  // namespace hrc::selection
