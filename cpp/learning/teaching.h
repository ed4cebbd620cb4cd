#pragma once
/// @file Learning from the worker's feedback (paper 000 §V.B): the steps the robot was
/// taught, the journal that keeps them on disk, and the Q-learner rebuilt from them.
///
/// Every robot action (a task it started, or a wait) becomes one step once it closes:
/// no feedback rewards the executed action; feedback k penalises it and rewards task k
/// (eq. (3), α = 0.1, γ = 0.9 from §VI.A). A revision is a late correction of what was
/// taught for an action (§VI.A: the engineer "corrected the learning content").
///
/// The journal is the learned state: an append-only file of fixed-size, checksummed
/// records, each written and fsync'd before the learner applies it, so a process killed
/// at any moment loses nothing it had accepted. Replaying the journal gives the same Q
/// bit for bit.
///
/// Format, little-endian: header "HRCJRNL\0", uint32 version, uint32 num_states, uint32
/// num_actions, uint32 0, uint64 FNV-1a 64 of the header's first 24 bytes; then records of
/// int64 utime, int64 decision_id, int32 state, int32 action, int32 next_state, int32
/// taught, uint8 revision, 7 zero bytes, uint64 FNV-1a 64 of the record's first 40 bytes.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "learning/mdp.h"
#include "learning/q_learning.h"

namespace hrc::learning {

/// The journal schema this build writes and the newest it reads.
inline constexpr uint32_t kJournalVersion = 1;

/// One closed step of learning from feedback.
struct TaughtStep {
  int64_t utime = 0;        ///< when the step closed [us]
  int64_t decision_id = 0;  ///< the robot action it is about
  int state = 0;            ///< s, where the action was taken
  int action = 0;           ///< a, what the robot did (0 = wait)
  int next_state = 0;       ///< s', the state when the step closed
  int taught = -1;          ///< the task number the worker entered; -1: no feedback
  bool revision = false;    ///< replaces what was taught for decision_id

  std::string to_string() const;
};

/// The journal file of one learner. Not thread-safe.
class TeachingJournal {
 public:
  /// Opens @p path for a space of @p num_states × @p num_actions and reads every record.
  /// A missing file is created when @p writable (else an empty journal). A torn last
  /// record (a write cut short by a crash) is cut off and counted in torn_bytes(); any
  /// other damage — a foreign or newer file, another state space, a bad checksum before
  /// the last record — throws ModelError naming the record and its byte offset.
  TeachingJournal(std::string path, int num_states, int num_actions, bool writable);
  ~TeachingJournal();
  TeachingJournal(const TeachingJournal&) = delete;
  TeachingJournal& operator=(const TeachingJournal&) = delete;

  /// Every step read or appended, in order.
  const std::vector<TaughtStep>& steps() const { return steps_; }
  /// Appends @p step; with @p durable it is fsync'd before this returns (feedback), else
  /// only written (a crash may lose it: a reward the run would give again).
  void append(const TaughtStep& step, bool durable = true);
  /// Bytes of a torn last record cut off on opening.
  int64_t torn_bytes() const { return torn_bytes_; }
  const std::string& path() const { return path_; }
  int num_states() const { return num_states_; }
  int num_actions() const { return num_actions_; }

 private:
  std::string path_;
  int num_states_;
  int num_actions_;
  int fd_ = -1;
  std::vector<TaughtStep> steps_;
  int64_t torn_bytes_ = 0;
};

/// Q-learning from feedback (eq. (3)) and the experience it saw, for the after-learning
/// MDP (§V.A: "the learning result of the Q-value is used as the reward").
class FeedbackLearner {
 public:
  /// @p params: α, γ (ε is unused: the robot acts by the §IV rule while it learns).
  /// @p reward: R for a right action; −R for a corrected one. Q starts at R / (1 − γ),
  /// the value of an action that is always right: an action nobody corrected is presumed
  /// right, so one correction puts the taught task above the corrected one (from Q = 0,
  /// the action the rule repeats most would outweigh any correction for a long time).
  FeedbackLearner(int num_states, int num_actions, const QLearningParams& params,
                  double reward = 1.0);

  /// Applies one step. Throws InputError for an index out of range, a taught number that
  /// is not an action, or a revision of a decision never seen.
  void apply(const TaughtStep& step);
  /// Applies every step of @p journal (sizes must match).
  void replay(const TeachingJournal& journal);

  /// The learned values.
  const QTable& q() const { return learner_.q_table(); }
  /// Whether any step started in @p state.
  bool visited(int state) const;
  /// The greedy action of @p state among the actions its experience holds (executed or
  /// taught there; lowest index on ties), −1 if none. Untried actions keep their initial
  /// value and do not count.
  int greedy_action(int state) const;
  /// Steps applied, and of them the ones with feedback (revisions included).
  int64_t steps() const { return steps_; }
  int64_t taught() const { return taught_; }
  /// The tasks the worker taught in @p state (and did not revise away), ascending.
  std::vector<int> taught_actions(int state) const;
  /// The MDP of the experience: P from the observed transitions s, a → s' (a taught task
  /// counts as taken from s to s'), R(s, a, s') = the learned Q(s, a).
  Mdp mdp() const;
  int num_states() const { return q().num_states(); }
  int num_actions() const { return q().num_actions(); }

 private:
  struct Applied {
    int state = 0, action = 0, next_state = 0, taught = -1;
  };
  void teach(int state, int wrong, int right, int next_state);

  QLearning learner_;
  double reward_;
  std::map<int64_t, Applied> by_decision_;
  /// (s, a, s') → count of the transitions the MDP is estimated from.
  std::map<std::tuple<int, int, int>, int64_t> transitions_;
  /// (s, a) → times a was taught in s (revisions move the count).
  std::map<std::pair<int, int>, int64_t> taught_in_;
  int64_t steps_ = 0;
  int64_t taught_ = 0;
};

}  // namespace hrc::learning
