#pragma once
/// @file Access tracking with hysteresis: the wrist's stream of positions becomes ENTER /
/// EXIT events and the work log of paper 000 §III.B ("the time when the worker is
/// accessing and not accessing each generated SKT is stored as a work log").

#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "skt/skt.h"

namespace hrc::skt {

/// Longest trailing window of the exit gate's speed [s].
inline constexpr double kMaxSpeedWindowS = 60.0;

/// Parameters of the access tracker.
struct TrackerParams {
  /// Exit band [-]: an access ends only when the Mahalanobis distance exceeds
  /// access_radius * (1 + hysteresis). >= 0.
  double hysteresis = 0.15;
  /// Minimum duration of an access [s]; shorter passes are discarded. >= 0.
  double min_dwell_s = 0.2;
  /// Longest run of missing samples an access survives [s]. > 0.
  double max_gap_s = 0.5;
  /// Past the paper (whose access is by region alone): no access while the wrist's speed,
  /// averaged over speed_window_s (WristSpeed), exceeds this [m/s] — a wrist that fast is
  /// passing through a work area, not working in it. > 0; infinity (the default) is off.
  double exit_speed_mps = std::numeric_limits<double>::infinity();
  /// Trailing window of that speed [s]. >= 0.
  double speed_window_s = 0.2;

  /// Throws hrc::ModelError naming the bad field and its valid range.
  void validate() const;
  /// E.g. "TrackerParams(hysteresis=0.15, min_dwell_s=0.2, max_gap_s=0.5)" (and the
  /// exit speed when it is on).
  std::string to_string() const;
};

/// An ENTER or EXIT of one SKT (lcmtypes/hrc/access_event_t.lcm).
struct AccessEvent {
  /// Event kind; values equal access_event_t.ENTER / EXIT.
  enum Kind : int8_t { kEnter = 1, kExit = 2 };
  /// ENTER: time the wrist entered; EXIT: time of the first sample outside (or of the
  /// last sample seen before a gap or finish) [us].
  int64_t utime = 0;
  /// SKT index.
  int skt = -1;
  /// kEnter or kExit.
  Kind kind = kEnter;
  /// EXIT: exit utime - enter utime [s]; 0 on ENTER.
  double duration_s = 0.0;
  /// Wrist position at the sample the event is stamped with, cell frame [m].
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  /// Mahalanobis distance of that position to the SKT [-].
  double mahalanobis = 0.0;
};

/// The wrist's speed for the exit gate, causal: two-frame differences |p_i − p_(i−2)| /
/// (t_i − t_(i−2)) (a centred difference one frame late, so camera jitter weighs as in
/// the fitter's speeds) averaged over a trailing window. 0 until three samples have come;
/// a gap longer than max_gap_s starts it over.
class WristSpeed {
 public:
  WristSpeed(double window_s, double max_gap_s);
  /// Feeds a valid sample (utime increasing) and returns the speed there [m/s].
  double update(int64_t utime, const Eigen::Vector3d& wrist);

 private:
  int64_t window_us_, max_gap_us_;
  std::deque<std::pair<int64_t, Eigen::Vector3d>> last_;  // up to the last two samples
  std::deque<std::pair<int64_t, double>> speeds_;         // within the window
  double sum_ = 0.0;
};

/// WristSpeed over a whole recording (NaN rows are skipped and get NaN): the speeds the
/// tracker's exit gate sees, for choosing its threshold.
Eigen::VectorXd wrist_speeds(const Eigen::Ref<const Eigen::VectorX<int64_t>>& utimes,
                             const Eigen::Ref<const RowMatrixX3d>& points, double window_s,
                             double max_gap_s);

/// One completed access of one SKT: an entry of the work log (paper 000 §III.B). Between
/// an SKT's intervals the SKT was not accessed.
struct AccessInterval {
  /// SKT index.
  int skt = -1;
  /// Time the wrist entered [us].
  int64_t start_utime = 0;
  /// Time the access ended [us] (the EXIT event's utime).
  int64_t end_utime = 0;
  /// end_utime - start_utime [s].
  double duration_s() const {
    return 1e-6 * static_cast<double>(end_utime - start_utime);
  }
};

/// Turns wrist samples into access events with hysteresis and a minimum dwell.
///
/// Rules (paper 000 §III.B, made robust to camera noise and gaps):
/// - An access of SKT k starts when the wrist is inside k's access_radius (the nearest
///   such SKT in Mahalanobis distance, as SktSet::access).
/// - It ends at the first sample where the wrist is outside
///   access_radius * (1 + hysteresis); or where another SKT contains the wrist in its
///   access_radius and is strictly nearer in Mahalanobis distance (the other SKT's access
///   starts at the same utime); or when no valid sample arrived for longer than max_gap_s
///   (ended at the last valid sample); or at finish().
/// - An access shorter than min_dwell_s is discarded and produces no events. ENTER is
///   emitted as soon as the access has lasted min_dwell_s, stamped with the entry time;
///   EXIT with the exit time. Each emitted EXIT appends one AccessInterval to work_log().
class AccessTracker {
 public:
  /// Validates params (hrc::ModelError).
  AccessTracker(SktSet skts, TrackerParams params);

  /// Feeds one wrist sample at utime [us], position [m]. A wrist with NaN is a missing
  /// sample: counted in skipped(), no access decision. Throws hrc::InputError if utime
  /// does not increase. Returns the events this sample completes, in time order.
  std::vector<AccessEvent> update(int64_t utime, const Eigen::Vector3d& wrist);
  /// Ends the stream at utime [us] (>= the last sample's utime): closes the current
  /// access at utime (or at the last valid sample if the gap since exceeds max_gap_s).
  /// Tracking may continue afterwards with later samples.
  std::vector<AccessEvent> finish(int64_t utime);

  /// SKT whose access has been confirmed (ENTER emitted) and not yet ended; -1 when none.
  int current() const { return confirmed_ ? active_ : -1; }
  /// Completed accesses in order of their end.
  const std::vector<AccessInterval>& work_log() const { return work_log_; }
  /// Number of missing (NaN) samples so far.
  int64_t skipped() const { return skipped_; }
  /// The SKT set tracked.
  const SktSet& skts() const { return skts_; }
  /// The parameters.
  const TrackerParams& params() const { return params_; }

 private:
  void start(int k, int64_t utime, const Eigen::Vector3d& wrist, double d2);
  void end(int64_t utime, const Eigen::Vector3d& wrist, std::vector<AccessEvent>& events);
  void confirm_if_dwelled(int64_t utime, std::vector<AccessEvent>& events);
  void check_time(int64_t utime, const char* what) const;

  SktSet skts_;
  TrackerParams params_;
  int64_t min_dwell_us_;
  int64_t max_gap_us_;
  std::vector<double> outer2_;  // (access_radius * (1 + hysteresis))^2 per SKT
  Eigen::VectorXd d2_;          // squared distances of the current sample

  bool has_time_ = false;
  int64_t last_utime_ = 0;  // last update() or finish() utime
  bool has_valid_ = false;
  int64_t last_valid_utime_ = 0;
  Eigen::Vector3d last_valid_wrist_ = Eigen::Vector3d::Zero();

  int active_ = -1;  // SKT of the access in progress (confirmed or not)
  bool confirmed_ = false;
  int64_t enter_utime_ = 0;
  Eigen::Vector3d enter_wrist_ = Eigen::Vector3d::Zero();
  double enter_d2_ = 0.0;

  std::vector<AccessInterval> work_log_;
  int64_t skipped_ = 0;
  WristSpeed speed_;
};

/// Batch tracking of a whole recording (for `hrc worklog`): update() for every row, then
/// finish(utimes[last]). utimes [us] (N,), points [m] (N, 3), NaN rows are missing
/// samples. Writes the number of missing samples to *skipped if not null. Throws
/// hrc::InputError if sizes differ or utimes do not increase.
std::vector<AccessInterval> track(const SktSet& skts, const TrackerParams& params,
                                  const Eigen::Ref<const Eigen::VectorX<int64_t>>& utimes,
                                  const Eigen::Ref<const RowMatrixX3d>& points,
                                  int64_t* skipped);

}  // namespace hrc::skt
