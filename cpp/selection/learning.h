#pragma once
/// @file The learning-time and after-learning task selectors of paper 000 §V (Figs 2–3).
///
/// State (§V.A): the SKT the worker accesses now, the SKT accessed one before and the
/// work-time class; action: the robot's task, 0 = wait. A robot action is a decision
/// that starts a task, or a run of wait decisions in one state; each becomes one step of
/// learning once it closes: when the worker's feedback for it arrives, or when its
/// feedback window has passed without any (learning::TaughtStep).
///
/// - TrainingSelector (§V.B, Fig. 2): the §IV rule acts; the worker's feedback teaches Q
///   by eq. (3) (α = 0.1, γ = 0.9, §VI.A). Every step is journalled before it is learned.
/// - AfterLearningSelector (§V.A, §V.C, Fig. 3): the MDP estimated from the training
///   experience with the learned Q as reward, solved by value iteration (eqs. (1)–(2)),
///   gives the task for the state; the §IV safety exclusions and human-error wait come
///   first, the robot's preconditions limit it, and the need counts of §IV (accesses per
///   SKT against tasks done) break ties and serve states the training never saw. Beyond
///   the paper (§VII.B names both as its limits): re-teaching (feedback keeps teaching and
///   the MDP is solved again) and asking the worker when the two best values are closer
///   than a margin.

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "learning/mdp.h"
#include "learning/teaching.h"
#include "selection/rule_based.h"
#include "selection/selector.h"

namespace hrc::selection {

/// Numbering of the learning states (current SKT, previous SKT, work-time class) of a
/// cell model with K SKTs and C work-time classes: (K + 1)² (C + 1) states, −1 ("none")
/// included in every part.
class LearningStates {
 public:
  /// Throws ModelError unless K >= 1 and C >= 1.
  LearningStates(int num_skts, int num_classes);
  int num_states() const { return (k_ + 1) * (k_ + 1) * (c_ + 1); }
  static constexpr int num_actions() { return kNumTasks + 1; }
  /// The state of @p input (its current, previous SKT and class; a class above C − 1
  /// counts as C − 1).
  int state(const SelectionInput& input) const;
  /// "SKT 2 after SKT 0, class 1" for reasons and logs.
  std::string describe(int state) const;
  /// The current SKT of @p state (−1: none).
  int current_skt(int state) const { return state / ((c_ + 1) * (k_ + 1)) - 1; }
  int num_skts() const { return k_; }
  int num_classes() const { return c_; }

 private:
  int k_, c_;
};

/// Parameters of learning from feedback.
struct LearningParams {
  double alpha = 0.1;   ///< learning rate of eq. (3) (paper 000 §VI.A) [-]
  double gamma = 0.9;   ///< discount rate of eq. (3) and of value iteration (§VI.A) [-]
  double reward = 1.0;  ///< R of a right action; a corrected one gets −R [-]
  /// A step with no feedback closes this long after its last decision [s]: feedback is
  /// given "maybe late, maybe never".
  double feedback_window_s = 10.0;
  /// After learning: ask the worker when the best two values differ by less [-]; 0 = never.
  double ask_margin = 0.0;
  /// After learning: feedback keeps teaching and the MDP is solved again.
  bool reteach = false;

  /// Throws ModelError naming the field out of range.
  void validate() const;
  std::string to_string() const;
};

/// The open robot actions of a learning selector, the journal they close into and the
/// learner they teach. Shared by the training and after-learning selectors.
class Teacher {
 public:
  /// Opens @p journal_path (created when @p writable) and replays it into the learner.
  Teacher(const LearningStates& states, const LearningParams& params,
          const std::string& journal_path, bool writable);

  /// A decision was made in @p state (LearningStates::state).
  void on_decision(const Decision& d, int state);
  /// Feedback for one of this selector's decisions: closes (or revises) its step now,
  /// journalled before it is learned. Throws InputError for a decision this selector
  /// never made or an invalid task number.
  void on_feedback(const Feedback& f, int state_now);
  /// Closes the steps whose window passed by @p utime [us] without feedback.
  void close_expired(int64_t utime, int state_now);
  /// Closes every open step (end of the task).
  void close_all(int64_t utime, int state_now);

  const learning::FeedbackLearner& learner() const { return learner_; }
  const learning::TeachingJournal& journal() const { return journal_; }
  /// Steps closed in this run with feedback, revisions, and without.
  int64_t taught() const { return taught_; }
  int64_t revisions() const { return revisions_; }
  int64_t rewarded() const { return rewarded_; }

 private:
  struct Open {
    int64_t first_id = 0, last_id = 0;
    int64_t last_utime = 0;
    int state = 0, action = 0;
  };
  void close(const Open& o, int64_t utime, int next_state, int taught, bool revision);

  LearningParams params_;
  learning::TeachingJournal journal_;
  learning::FeedbackLearner learner_;
  std::vector<Open> open_;
  /// decision id → the step it belongs to (first id of the action); closed steps too.
  std::map<int64_t, int64_t> action_of_;
  bool writable_;
  int64_t taught_ = 0, revisions_ = 0, rewarded_ = 0;
};

/// What the training and after-learning selectors share: the learning states, the §IV
/// rule (which executes tasks and keeps their counts) and the Teacher.
class LearningSelector : public Selector {
 public:
  void on_task_started(Task task, int64_t utime) override { rule_.on_task_started(task, utime); }
  void on_task_done(Task task, int64_t utime, bool completed) override {
    rule_.on_task_done(task, utime, completed);
  }
  const Teacher& teacher() const { return teacher_; }
  const LearningStates& states() const { return states_; }

 protected:
  LearningSelector(const LearningStates& states, const LearningParams& params,
                   const RuleBasedParams& rule, const std::string& journal_path, bool writable)
      : states_(states), rule_(rule), teacher_(states, params, journal_path, writable) {}

  LearningStates states_;
  RuleBasedSelector rule_;
  Teacher teacher_;
  int state_now_ = 0;  ///< the learning state at the last tick
};

/// paper 000 §V.B, Fig. 2: the §IV rule acts, the worker's feedback teaches.
class TrainingSelector final : public LearningSelector {
 public:
  /// Opens (or creates) the journal at @p journal_path and resumes from it.
  TrainingSelector(const LearningStates& states, const std::string& journal_path,
                   const LearningParams& params = {}, const RuleBasedParams& rule = {});

  Decision decide(const SelectionInput& input) override;
  void on_feedback(const Feedback& feedback) override;
  void observe(const SelectionInput& input) override;
  void finish(const SelectionInput& input) override;
  Mode mode() const override { return Mode::kTraining; }
};

/// paper 000 §V.A and §V.C, Fig. 3: the task the MDP of the training experience gives.
class AfterLearningSelector final : public LearningSelector {
 public:
  /// Reads the journal at @p journal_path (written by a TrainingSelector of the same
  /// LearningStates); with params.reteach it keeps appending to it.
  AfterLearningSelector(const LearningStates& states, const std::string& journal_path,
                        const LearningParams& params = {}, const RuleBasedParams& rule = {});

  Decision decide(const SelectionInput& input) override;
  void on_feedback(const Feedback& feedback) override;
  void observe(const SelectionInput& input) override;
  void finish(const SelectionInput& input) override;
  Mode mode() const override { return Mode::kAfterLearning; }

  /// Q* of value iteration on the experience MDP (NaN where an action was never seen).
  const Eigen::MatrixXd& values() const { return q_star_; }
  /// The value the selector ranks @p action by in @p state: Q*, or where the experience
  /// of the state lacks the action, the mean Q* of the action over the states with the
  /// same current SKT, then over all states (as the task-process model backs off to
  /// coarser contexts); NaN if the action was never seen at all. @p backed_off tells which.
  double value(int state, int action, bool* backed_off = nullptr) const;
  /// Decisions that asked the worker.
  int64_t asks() const { return asks_; }

 private:
  void solve();

  LearningParams params_;
  RuleBasedParams rule_params_;
  Eigen::MatrixXd q_star_;
  Eigen::MatrixXd q_by_skt_;  ///< (K + 1) × actions: mean finite Q* per current SKT
  Eigen::VectorXd q_all_;     ///< mean finite Q* per action
  /// Answers to asks: state → the task the worker named.
  std::map<int, Task> answers_;
  std::map<int64_t, int> asked_state_;  ///< decision id of an ask → its state
  int64_t last_id_ = 0;
  int64_t last_utime_ = INT64_MIN;
  int64_t asks_ = 0;
};

}  // namespace hrc::selection
