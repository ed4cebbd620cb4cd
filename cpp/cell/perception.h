#pragma once
/// @file The perception side of the cell's data flow (paper 000 §III): the access
/// recognizer (skeleton → SKT enter / exit) and the task-process estimator
/// (access events → next-SKT distribution, work time, human error).

#include <cstdint>
#include <deque>
#include <memory>
#include <string>

#include <hrc/access_event_t.hpp>
#include <hrc/skeleton_t.hpp>
#include <hrc/task_estimate_t.hpp>

#include "bus/component.h"
#include "estimation/task_process.h"
#include "model/bundle.h"
#include "skt/access_tracker.h"

namespace hrc::cell {

/// The SKT set and tracker parameters of a cell model.
skt::AccessTracker make_access_tracker(const model::CellModel& model);
/// The task-process estimator of a cell model.
estimation::TaskProcessEstimator make_task_process_estimator(const model::CellModel& model);

/// Frames the recognizer could not use, by reason.
struct RecognizerCounts {
  int64_t frames = 0;           ///< skeleton frames received
  int64_t nan_wrist = 0;        ///< right wrist NaN or not finite: a missing sample
  int64_t backwards_time = 0;   ///< utime not after the previous frame's: skipped
  int64_t future_time = 0;      ///< utime beyond the clock + tolerance: rejected
  int64_t malformed = 0;        ///< num_joints too small for the right wrist: skipped
  int64_t events = 0;           ///< access events published
};

/// How far a frame may be stamped ahead of the recognizer's clock [us]: one camera
/// period at 30 Hz and some skew. A frame further ahead is rejected, so one stamped far
/// in the future cannot make every later real frame look "backwards".
inline constexpr int64_t kFrameFutureToleranceUs = 50000;

/// HRC_SKELETON → HRC_ACCESS (paper 000 §III.B): the right wrist of person 0 through the
/// hysteresis access tracker. Bad frames are counted and skipped, never thrown.
class AccessRecognizer final : public bus::Component {
 public:
  explicit AccessRecognizer(const model::CellModel& model, std::string name = "recognizer");
  void on_start(bus::Bus& bus, int64_t utime) override;
  void on_tick(int64_t utime) override;

  /// Counters so far.
  const RecognizerCounts& counts() const { return counts_; }
  /// SKT currently accessed (confirmed), -1 if none.
  int current() const { return tracker_.current(); }
  /// The tracker (work log).
  const skt::AccessTracker& tracker() const { return tracker_; }

 private:
  bus::Bus* bus_ = nullptr;
  skt::AccessTracker tracker_;
  std::deque<hrc::skeleton_t> inbox_;
  bool has_last_ = false;
  int64_t last_utime_ = 0;
  RecognizerCounts counts_;
};

/// HRC_ACCESS → HRC_TASK_ESTIMATE (paper 000 §III.C): one estimate per access event and
/// one every @p period_us [us] in between (elapsed time grows). Events the estimator
/// rejects (an exit without its enter, time going back) are counted and skipped.
class TaskEstimatorComponent final : public bus::Component {
 public:
  TaskEstimatorComponent(const model::CellModel& model, int64_t period_us = 500000,
                         std::string name = "estimator");
  void on_start(bus::Bus& bus, int64_t utime) override;
  void on_tick(int64_t utime) override;
  void on_join(int64_t utime) override { next_periodic_ = utime; }

  /// Access events the estimator rejected.
  int64_t rejected() const { return rejected_; }
  /// Estimates published.
  int64_t published() const { return published_; }

 private:
  void publish(const estimation::TaskEstimate& e);

  bus::Bus* bus_ = nullptr;
  estimation::TaskProcessEstimator estimator_;
  int64_t period_us_;
  int64_t next_periodic_ = 0;
  std::deque<hrc::access_event_t> inbox_;
  int64_t rejected_ = 0;
  int64_t published_ = 0;
};

/// The lcm message of an estimate.
hrc::task_estimate_t to_msg(const estimation::TaskEstimate& e);

}  // namespace hrc::cell
