#include "skt/access_tracker.h"

#include <cmath>
#include <limits>
#include <sstream>

#include "common/error.h"

namespace hrc::skt {
namespace {

void require(bool ok, const char* field, double value, const char* range) {
  if (!ok) {
    std::ostringstream s;
    s << "TrackerParams." << field << " must be " << range << ", got " << value;
    throw ModelError(s.str());
  }
}

int64_t to_us(double seconds) {
  return static_cast<int64_t>(std::llround(seconds * 1e6));
}

}  // namespace

static_assert(kMaxSpeedWindowS == 60.0, "validate() states the speed window's bound as 60 s");

void TrackerParams::validate() const {
  require(std::isfinite(hysteresis) && hysteresis >= 0.0, "hysteresis", hysteresis,
          "a finite fraction >= 0 (e.g. 0.15)");
  require(std::isfinite(min_dwell_s) && min_dwell_s >= 0.0 && min_dwell_s < 1e6,
          "min_dwell_s", min_dwell_s, "finite seconds in [0, 1e6) (e.g. 0.2)");
  require(std::isfinite(max_gap_s) && max_gap_s > 0.0 && max_gap_s < 1e6, "max_gap_s",
          max_gap_s, "finite seconds in (0, 1e6) (e.g. 0.5)");
  require(exit_speed_mps > 0.0, "exit_speed_mps", exit_speed_mps,
          "> 0 m/s, or infinity for no exit gate (the paper's access)");
  require(std::isfinite(speed_window_s) && speed_window_s >= 0.0 &&
              speed_window_s < kMaxSpeedWindowS,
          "speed_window_s", speed_window_s, "finite seconds in [0, 60) (e.g. 0.2)");
}

std::string TrackerParams::to_string() const {
  std::ostringstream s;
  s << "TrackerParams(hysteresis=" << hysteresis << ", min_dwell_s=" << min_dwell_s
    << ", max_gap_s=" << max_gap_s;
  if (std::isfinite(exit_speed_mps)) {
    s << ", exit_speed_mps=" << exit_speed_mps << ", speed_window_s=" << speed_window_s;
  }
  s << ")";
  return s.str();
}

WristSpeed::WristSpeed(double window_s, double max_gap_s)
    : window_us_(to_us(window_s)), max_gap_us_(to_us(max_gap_s)) {}

double WristSpeed::update(int64_t utime, const Eigen::Vector3d& wrist) {
  if (!last_.empty() && utime - last_.back().first > max_gap_us_) {
    last_.clear();
    speeds_.clear();
    sum_ = 0.0;
  }
  if (last_.size() == 2) {
    const auto& [t0, p0] = last_.front();
    const double v = (wrist - p0).norm() / (1e-6 * static_cast<double>(utime - t0));
    speeds_.emplace_back(utime, v);
    sum_ += v;
    last_.pop_front();
  }
  last_.emplace_back(utime, wrist);
  while (speeds_.size() > 1 && speeds_.front().first < utime - window_us_) {
    sum_ -= speeds_.front().second;
    speeds_.pop_front();
  }
  return speeds_.empty() ? 0.0 : sum_ / static_cast<double>(speeds_.size());
}

Eigen::VectorXd wrist_speeds(const Eigen::Ref<const Eigen::VectorX<int64_t>>& utimes,
                             const Eigen::Ref<const RowMatrixX3d>& points, double window_s,
                             double max_gap_s) {
  if (utimes.size() != points.rows()) {
    throw InputError("wrist_speeds: " + std::to_string(utimes.size()) + " utimes but " +
                     std::to_string(points.rows()) + " points; pass one utime per row");
  }
  TrackerParams check;
  check.speed_window_s = window_s;
  check.max_gap_s = max_gap_s;
  check.validate();
  WristSpeed speed(window_s, max_gap_s);
  Eigen::VectorXd out(points.rows());
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if (i > 0 && utimes[i] <= utimes[i - 1]) {
      throw InputError("wrist_speeds: timestamps must increase (row " + std::to_string(i) +
                       "); sort the samples by utime and drop duplicates");
    }
    const Eigen::Vector3d p = points.row(i).transpose();
    out[i] = p.allFinite() ? speed.update(utimes[i], p) : NAN;
  }
  return out;
}

AccessTracker::AccessTracker(SktSet skts, TrackerParams params)
    : skts_(std::move(skts)),
      params_(params),
      speed_(params.speed_window_s, params.max_gap_s) {
  params_.validate();
  min_dwell_us_ = to_us(params_.min_dwell_s);
  max_gap_us_ = to_us(params_.max_gap_s);
  outer2_.resize(skts_.size());
  for (int k = 0; k < skts_.size(); ++k) {
    const double outer = skts_[k].access_radius * (1.0 + params_.hysteresis);
    outer2_[k] = outer * outer;
  }
  d2_.resize(skts_.size());
}

void AccessTracker::check_time(int64_t utime, const char* what) const {
  if (has_time_ && utime <= last_utime_) {
    std::ostringstream s;
    s << "timestamps must increase: got " << utime << " after " << last_utime_ << " ("
      << what << "); sort the samples by utime and drop duplicates";
    throw InputError(s.str());
  }
}

std::vector<AccessEvent> AccessTracker::update(int64_t utime,
                                               const Eigen::Vector3d& wrist) {
  check_time(utime, "update");
  const bool missing = wrist.array().isNaN().any();
  if (!missing && !wrist.allFinite()) {
    std::ostringstream s;
    s << "wrist (" << wrist.x() << ", " << wrist.y() << ", " << wrist.z()
      << ") has an infinite value; pass NaN for a missing sample";
    throw InputError(s.str());
  }
  has_time_ = true;
  last_utime_ = utime;
  std::vector<AccessEvent> events;
  if (active_ >= 0 && utime - last_valid_utime_ > max_gap_us_) {
    end(last_valid_utime_, last_valid_wrist_, events);
  }
  if (missing) {
    ++skipped_;
    return events;
  }

  // The paper's tracker (no exit speed) does no speed work.
  const bool fast = std::isfinite(params_.exit_speed_mps) &&
                    speed_.update(utime, wrist) > params_.exit_speed_mps;
  skts_.squared_mahalanobis(wrist, d2_);
  int nearest = -1;
  double best = std::numeric_limits<double>::infinity();
  for (int k = 0; k < skts_.size(); ++k) {
    const double r = skts_[k].access_radius;
    if (d2_[k] <= r * r && d2_[k] < best) {
      best = d2_[k];
      nearest = k;
    }
  }
  if (fast) nearest = -1;  // passing through: inside no SKT
  if (active_ < 0) {
    if (nearest >= 0) start(nearest, utime, wrist, d2_[nearest]);
  } else if (nearest >= 0 && nearest != active_ && d2_[nearest] < d2_[active_]) {
    end(utime, wrist, events);
    start(nearest, utime, wrist, d2_[nearest]);
  } else if (fast || d2_[active_] > outer2_[active_]) {
    end(utime, wrist, events);
    if (nearest >= 0) start(nearest, utime, wrist, d2_[nearest]);
  }
  confirm_if_dwelled(utime, events);
  has_valid_ = true;
  last_valid_utime_ = utime;
  last_valid_wrist_ = wrist;
  return events;
}

std::vector<AccessEvent> AccessTracker::finish(int64_t utime) {
  if (has_time_ && utime < last_utime_) {
    std::ostringstream s;
    s << "finish time " << utime << " is before the last sample " << last_utime_
      << "; pass the utime of the last sample or later";
    throw InputError(s.str());
  }
  std::vector<AccessEvent> events;
  if (active_ >= 0) {
    const bool gap = utime - last_valid_utime_ > max_gap_us_;
    end(gap ? last_valid_utime_ : utime, last_valid_wrist_, events);
  }
  has_time_ = true;
  last_utime_ = utime;
  return events;
}

void AccessTracker::start(int k, int64_t utime, const Eigen::Vector3d& wrist, double d2) {
  active_ = k;
  confirmed_ = false;
  enter_utime_ = utime;
  enter_wrist_ = wrist;
  enter_d2_ = d2;
}

void AccessTracker::confirm_if_dwelled(int64_t utime, std::vector<AccessEvent>& events) {
  if (active_ < 0 || confirmed_ || utime - enter_utime_ < min_dwell_us_) return;
  AccessEvent e;
  e.utime = enter_utime_;
  e.skt = active_;
  e.kind = AccessEvent::kEnter;
  e.duration_s = 0.0;
  e.position = enter_wrist_;
  e.mahalanobis = std::sqrt(enter_d2_);
  events.push_back(e);
  confirmed_ = true;
}

// paper 000 §III.B: the work log stores when each SKT was accessed; an access is one
// ENTER/EXIT pair and one interval.
void AccessTracker::end(int64_t utime, const Eigen::Vector3d& wrist,
                        std::vector<AccessEvent>& events) {
  confirm_if_dwelled(utime, events);
  if (confirmed_) {
    Eigen::VectorXd d2(skts_.size());
    skts_.squared_mahalanobis(wrist, d2);
    AccessEvent e;
    e.utime = utime;
    e.skt = active_;
    e.kind = AccessEvent::kExit;
    e.duration_s = 1e-6 * static_cast<double>(utime - enter_utime_);
    e.position = wrist;
    e.mahalanobis = std::sqrt(d2[active_]);
    events.push_back(e);
    work_log_.push_back(AccessInterval{active_, enter_utime_, utime});
  }
  active_ = -1;
  confirmed_ = false;
}

std::vector<AccessInterval> track(const SktSet& skts, const TrackerParams& params,
                                  const Eigen::Ref<const Eigen::VectorX<int64_t>>& utimes,
                                  const Eigen::Ref<const RowMatrixX3d>& points,
                                  int64_t* skipped) {
  if (utimes.size() != points.rows()) {
    throw InputError("track needs one utime per point: got " +
                     std::to_string(utimes.size()) + " utimes and " +
                     std::to_string(points.rows()) + " points");
  }
  AccessTracker tracker(skts, params);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    try {
      tracker.update(utimes[i], points.row(i).transpose());
    } catch (const InputError& e) {
      throw InputError("row " + std::to_string(i) + ": " + e.what());
    }
  }
  if (utimes.size() > 0) tracker.finish(utimes[utimes.size() - 1]);
  if (skipped != nullptr) *skipped = tracker.skipped();
  return tracker.work_log();
}

}  // namespace hrc::skt
