#include "sim/worker.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.h"

namespace hrc::sim {
namespace {

using Eigen::Vector3d;

constexpr double kPi = 3.14159265358979323846;
constexpr double kWorkHeight = 0.05;      ///< wrist above the table top while working [m]
constexpr double kTremorTau = 0.3;        ///< correlation time of the dwelling motion [s]
constexpr double kNeighbourRestAt = 0.85;  ///< how far towards the neighbour the hand rests [-]
const Lognormal kErrorPause{0.5, 0.3};    ///< pause before returning to redo a visit [s]

uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

double draw_lognormal(std::mt19937_64& rng, const Lognormal& d) {
  std::normal_distribution<double> n(0.0, 1.0);
  return d.median * std::exp(d.spread * n(rng));
}

/// Minimum-jerk position profile s ∈ [0, 1] → [0, 1] (zero velocity and acceleration at
/// both ends), the classic model of a human point-to-point reach.
double minimum_jerk(double s) { return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s); }

/// Horizontal distance from point p to the segment a-b and the segment parameter.
std::pair<double, double> segment_distance(const Vector3d& a, const Vector3d& b,
                                           const Vector3d& p) {
  Eigen::Vector2d ab = (b - a).head<2>();
  Eigen::Vector2d ap = (p - a).head<2>();
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp(ap.dot(ab) / len2, 0.0, 1.0) : 0.0;
  return {(ap - t * ab).norm(), t};
}

}  // namespace

const char* phase_name(Phase p) {
  static constexpr const char* kNames[] = {"idle",    "moving",  "working", "redoing",
                                           "waiting", "resting", "done"};
  return kNames[static_cast<int>(p)];
}

SimulatedWorker::SimulatedWorker(const WorkerProfile& profile, uint64_t seed,
                                 const CellLayout& layout, const BodyModel& body)
    : profile_(profile),
      layout_(layout),
      body_(body),
      seed_(seed),
      rng_(splitmix64(seed)),
      notice_rng_(splitmix64(seed ^ 0x6E6F74696365ULL)) {
  profile_.validate();
  body_.validate();
  const double angle = std::uniform_real_distribution<double>(0.0, 2.0 * kPi)(rng_);
  drift_dir_ = Vector3d(std::cos(angle), std::sin(angle), 0.0);
  wrist_ = last_end_ = rest_position();
}

double SimulatedWorker::lognormal(const Lognormal& d) { return draw_lognormal(rng_, d); }
double SimulatedWorker::uniform() {
  return std::uniform_real_distribution<double>(0.0, 1.0)(rng_);
}
double SimulatedWorker::normal() { return std::normal_distribution<double>(0.0, 1.0)(rng_); }
int64_t SimulatedWorker::to_us(double seconds) const {
  return static_cast<int64_t>(std::llround(seconds * 1e6));
}

Vector3d SimulatedWorker::rest_position() const {
  // Hands in front of the body, above the table's front edge, clear of every station.
  return Vector3d(0.0, -0.32, layout_.table_height + 0.10);
}

Vector3d SimulatedWorker::work_position(Station s) const {
  return layout_.position(s) + Vector3d(0.0, 0.0, kWorkHeight) +
         task_offset_[static_cast<int>(s)];
}

void SimulatedWorker::begin_task(int task_index, const Inventory& inventory, int64_t start_utime) {
  if (task_index < 0) {
    throw InputError("begin_task: task_index " + std::to_string(task_index) +
                     " is negative: number the study's tasks from 0");
  }
  const InventoryParams& cp = inventory.params();
  task_index_ = task_index;
  small_size_ = cp.small_size;
  large_size_ = cp.large_size;
  order_.assign(cp.small_count, cp.small_size);
  order_.insert(order_.end(), cp.large_count, cp.large_size);
  std::shuffle(order_.begin(), order_.end(), rng_);  // the worker's own order, §VI.A

  // Reproducibility, paper 000 §VI.B cause 1: a per-task offset of each work position,
  // plus a systematic drift once the demonstration phase is over.
  const bool after_demo = task_index >= profile_.demo_tasks;
  const double drift =
      after_demo ? std::min(profile_.drift_max,
                            profile_.drift_per_task * (task_index - profile_.demo_tasks + 1))
                 : 0.0;
  for (auto& o : task_offset_) {
    o = profile_.station_offset * Vector3d(normal(), normal(), 0.3 * normal()) +
        drift * drift_dir_;
  }
  scatter_ = profile_.visit_scatter * (after_demo ? profile_.scatter_after_demo : 1.0);

  k_ = 0;
  stage_ = Stage::kCollect;
  placed_ = 0;
  plan_.clear();
  in_segment_ = false;
  waiting_for_ = Task::kWait;
  last_end_ = rest_position();
  tremor_.setZero();
  now_ = start_utime;
  phase_ = Phase::kMoving;
  started_ = true;
  update_wrist();
}

Station SimulatedWorker::stage_station() const {
  switch (stage_) {
    case Stage::kCollect:
      return Station::kWs1;
    case Stage::kAssemble:
      return Station::kWs2;
    case Stage::kPlace:
      break;
  }
  return order_[k_] == small_size_ ? Station::kWs3 : Station::kWs4;
}

double SimulatedWorker::stage_dwell_median() const {
  switch (stage_) {
    case Stage::kCollect:
      return profile_.dwell_ws1.median;
    case Stage::kAssemble:
      return order_[k_] == small_size_ ? profile_.dwell_ws2_small.median
                                       : profile_.dwell_ws2_large.median;
    case Stage::kPlace:
      break;
  }
  return profile_.dwell_place.median;
}

double SimulatedWorker::draw_dwell() {
  switch (stage_) {
    case Stage::kCollect:
      return lognormal(profile_.dwell_ws1);
    case Stage::kAssemble:
      return lognormal(order_[k_] == small_size_ ? profile_.dwell_ws2_small
                                                 : profile_.dwell_ws2_large);
    case Stage::kPlace:
      break;
  }
  return lognormal(profile_.dwell_place);
}

Vector3d SimulatedWorker::visit_position(Station s) {
  return work_position(s) + scatter_ * Vector3d(normal(), normal(), 0.5 * normal());
}

bool SimulatedWorker::stage_available(const Inventory& inventory) const {
  if (stage_ == Stage::kCollect) return inventory.can_collect(order_[k_]);
  if (stage_ == Stage::kPlace) return inventory.can_place(order_[k_]);
  return true;
}

Task SimulatedWorker::stage_blocker(const Inventory& inventory) const {
  if (stage_available(inventory)) return Task::kWait;
  if (stage_ == Stage::kCollect) {
    return inventory.blocks_ws1() < order_[k_] ? Task::kRefillBlocks : Task::kSupplyContainer;
  }
  return order_[k_] == small_size_ ? Task::kRetrieveWs3 : Task::kRetrieveWs4;
}

Vector3d SimulatedWorker::planned_end() const {
  if (!plan_.empty()) return plan_.back().to;
  if (in_segment_) return seg_.to;
  return last_end_;
}

void SimulatedWorker::push_reach(const Vector3d& from, const Vector3d& to, Phase phase) {
  auto move = [&](const Vector3d& a, const Vector3d& b) {
    const double dist = (b - a).norm();
    Segment s;
    s.kind = SegmentKind::kMove;
    s.phase = phase;
    s.from = a;
    s.to = b;
    s.duration = to_us(std::max(profile_.reach_time_min, dist / profile_.hand_speed) *
                       std::exp(profile_.reach_jitter * normal()));
    plan_.push_back(s);
  };
  // Cause 2 habit (paper 000 §VI.B): a reach between stations that passes close to
  // another station sometimes goes over it and pauses there.
  if (profile_.pass_over_prob > 0.0 && (to - from).head<2>().norm() > 0.15) {
    std::optional<Station> nearest;
    double best = profile_.pass_over_radius;
    for (int i = 0; i < kNumStations; ++i) {
      const Station s = static_cast<Station>(i);
      if (s == Station::kStorage) continue;
      const Vector3d p = work_position(s);
      if ((p - from).head<2>().norm() < 0.08 || (p - to).head<2>().norm() < 0.08) continue;
      const auto [d, t] = segment_distance(from, to, p);
      if (t > 0.1 && t < 0.9 && d < best) {
        best = d;
        nearest = s;
      }
    }
    if (nearest && uniform() < profile_.pass_over_prob) {
      const Vector3d via = work_position(*nearest) + scatter_ * Vector3d(normal(), normal(), 0.0);
      move(from, via);
      Segment pause;
      pause.kind = SegmentKind::kPause;
      pause.phase = phase;
      pause.from = pause.to = via;
      pause.duration = to_us(lognormal(profile_.pass_over_linger));
      plan_.push_back(pause);
      move(via, to);
      return;
    }
  }
  move(from, to);
}

void SimulatedWorker::plan_visit(const Vector3d& from) {
  const Station s = stage_station();
  Vector3d at = visit_position(s);
  Phase reach_phase = Phase::kMoving;
  // Human error (paper 000 §III.C, §VI.B): the visit is cut short, the hand leaves and
  // comes back to redo it.
  if (uniform() < profile_.error_rate) {
    push_reach(from, at, Phase::kMoving);
    Segment err;
    err.kind = SegmentKind::kErrorWork;
    err.phase = Phase::kRedoing;
    err.from = err.to = at;
    err.station = s;
    err.log = true;
    err.was_error = true;
    err.duration = to_us(lognormal(profile_.error_dwell_fraction) * stage_dwell_median());
    plan_.push_back(err);
    Vector3d away = rest_position() - at;
    away.z() = 0.0;
    const Vector3d leave = at + profile_.error_leave_distance * away.normalized() +
                           Vector3d(0.0, 0.0, 0.05);
    Segment out;
    push_reach(at, leave, Phase::kRedoing);
    out.kind = SegmentKind::kPause;
    out.phase = Phase::kRedoing;
    out.from = out.to = leave;
    out.duration = to_us(lognormal(kErrorPause));
    plan_.push_back(out);
    const Vector3d again = visit_position(s);
    push_reach(leave, again, Phase::kRedoing);
    at = again;
  } else {
    push_reach(from, at, reach_phase);
  }

  const double dwell = draw_dwell();
  Segment work;
  work.kind = SegmentKind::kWork;
  work.phase = Phase::kWorking;
  work.from = work.to = at;
  work.station = s;
  work.log = true;

  // Cause 2 habit: while assembling, the hand rests for a while next to the nearest
  // other station.
  if (stage_ == Stage::kAssemble && profile_.neighbour_rest_prob > 0.0 &&
      uniform() < profile_.neighbour_rest_prob) {
    std::optional<Station> nearest;
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i < kNumStations; ++i) {
      const Station n = static_cast<Station>(i);
      if (n == s || n == Station::kStorage) continue;
      const double d = (work_position(n) - at).head<2>().norm();
      if (d < best) {
        best = d;
        nearest = n;
      }
    }
    const double first = std::uniform_real_distribution<double>(0.3, 0.7)(rng_);
    Segment part = work;
    part.duration = to_us(first * dwell);
    plan_.push_back(part);
    const Vector3d rest = at + kNeighbourRestAt * (work_position(*nearest) - at);
    push_reach(at, rest, Phase::kResting);
    Segment r;
    r.kind = SegmentKind::kRest;
    r.phase = Phase::kResting;
    r.from = r.to = rest;
    r.duration = to_us(lognormal(profile_.neighbour_rest));
    plan_.push_back(r);
    push_reach(rest, at, Phase::kMoving);
    work.duration = to_us((1.0 - first) * dwell);
  } else {
    work.duration = to_us(dwell);
  }
  work.completes_stage = true;
  plan_.push_back(work);
}

void SimulatedWorker::plan_stage(Inventory& inventory) {
  const Vector3d from = planned_end();
  if (k_ >= static_cast<int>(order_.size())) {
    if ((from - rest_position()).norm() > 1e-9) {
      push_reach(from, rest_position(), Phase::kMoving);
    } else {
      phase_ = Phase::kDone;
    }
    return;
  }
  if (!stage_available(inventory)) {
    // paper 000 §VI.A: WS1 lacks blocks or a container, or WS3 / WS4 is full; the hand
    // waits at rest, out of the robot's way.
    if ((from - rest_position()).norm() > 1e-9) {
      push_reach(from, rest_position(), Phase::kMoving);
      return;
    }
    Segment w;
    w.kind = SegmentKind::kWait;
    w.phase = Phase::kWaiting;
    w.from = w.to = rest_position();
    plan_.push_back(w);
    return;
  }
  plan_visit(from);
}

void SimulatedWorker::complete_stage(Inventory& inventory) {
  const int size = order_[k_];
  switch (stage_) {
    case Stage::kCollect:
      if (!inventory.can_collect(size)) return;  // taken meanwhile: the stage is planned again
      inventory.collect(size);
      stage_ = Stage::kAssemble;
      break;
    case Stage::kAssemble:
      inventory.finish_assembly(size);
      stage_ = Stage::kPlace;
      break;
    case Stage::kPlace:
      if (!inventory.can_place(size)) return;
      inventory.place(size);
      ++placed_;
      ++k_;
      stage_ = Stage::kCollect;
      break;
  }
}

void SimulatedWorker::start_segment(int64_t t0) {
  seg_ = plan_.front();
  plan_.pop_front();
  seg_start_ = t0;
  in_segment_ = true;
  phase_ = seg_.phase;
}

void SimulatedWorker::step(double dt, Inventory& inventory) {
  if (!started_) {
    throw InputError("SimulatedWorker::step: call begin_task() before step()");
  }
  if (!(dt > 0.0) || !std::isfinite(dt) || dt > 60.0) {
    throw InputError("SimulatedWorker::step: dt = " + std::to_string(dt) +
                     " s is invalid: use a time step in (0, 60] s");
  }
  const int64_t end = now_ + std::max<int64_t>(1, to_us(dt));
  int64_t t = now_;
  for (int guard = 0; guard < 100000 && phase_ != Phase::kDone; ++guard) {
    if (!in_segment_) {
      if (plan_.empty()) plan_stage(inventory);
      if (phase_ == Phase::kDone) break;
      if (plan_.empty()) continue;
      start_segment(t);
    }
    if (seg_.kind == SegmentKind::kWait) {
      waiting_for_ = stage_blocker(inventory);
      if (waiting_for_ != Task::kWait) break;  // still blocked
      in_segment_ = false;
      last_end_ = seg_.to;
      continue;
    }
    const int64_t seg_end = seg_start_ + seg_.duration;
    if (seg_end > end) break;
    in_segment_ = false;
    last_end_ = seg_.to;
    t = seg_end;
    if (seg_.log) {
      log_.push_back({seg_.station, seg_start_, seg_end, seg_.was_error, order_[k_]});
    }
    if (seg_.completes_stage) complete_stage(inventory);
  }
  if (in_segment_ && seg_.kind != SegmentKind::kWait) waiting_for_ = Task::kWait;
  const double step_s = static_cast<double>(end - now_) * 1e-6;
  const double decay = std::exp(-step_s / kTremorTau);
  const double kick = profile_.tremor * std::sqrt(1.0 - decay * decay);
  tremor_ = decay * tremor_ + kick * Vector3d(normal(), normal(), normal());
  now_ = end;
  update_wrist();
}

void SimulatedWorker::update_wrist() {
  Vector3d base;
  if (!started_) {
    base = rest_position();
  } else if (!in_segment_) {
    base = last_end_;
  } else if (seg_.kind == SegmentKind::kMove) {
    const double s = seg_.duration > 0
                         ? std::clamp(static_cast<double>(now_ - seg_start_) /
                                          static_cast<double>(seg_.duration),
                                      0.0, 1.0)
                         : 1.0;
    const double dist = (seg_.to - seg_.from).norm();
    const double lift = profile_.lift_height * std::min(1.0, dist / 0.3);
    base = seg_.from + minimum_jerk(s) * (seg_.to - seg_.from) +
           Vector3d(0.0, 0.0, lift * 16.0 * s * s * (1.0 - s) * (1.0 - s));
  } else {
    base = seg_.to;
  }
  wrist_ = base + tremor_;
}

WorkerTruth SimulatedWorker::truth() const {
  WorkerTruth w;
  w.utime = now_;
  w.phase = phase_;
  w.wrist = wrist_;
  w.products_placed = placed_;
  const int n = static_cast<int>(order_.size());
  w.assembly_index = std::min(k_ + 1, n);
  w.assembly_size = k_ < n ? order_[k_] : 0;
  if (phase_ == Phase::kDone || !started_) return w;
  w.waiting_for = in_segment_ && seg_.kind == SegmentKind::kWait ? waiting_for_ : Task::kWait;
  const bool working =
      in_segment_ && (seg_.kind == SegmentKind::kWork || seg_.kind == SegmentKind::kErrorWork);
  if (working) w.current_station = seg_.station;
  for (const Segment& s : plan_) {
    if ((s.kind == SegmentKind::kWork || s.kind == SegmentKind::kErrorWork) &&
        (!w.current_station || s.station != *w.current_station)) {
      w.next_station = s.station;
      return w;
    }
  }
  const bool completing = in_segment_ && seg_.completes_stage;
  if (k_ >= n) return w;
  if (!completing) {
    const Station s = stage_station();
    if (!w.current_station || s != *w.current_station) w.next_station = s;
    return w;
  }
  switch (stage_) {
    case Stage::kCollect:
      w.next_station = Station::kWs2;
      break;
    case Stage::kAssemble:
      w.next_station = order_[k_] == small_size_ ? Station::kWs3 : Station::kWs4;
      break;
    case Stage::kPlace:
      if (k_ + 1 < n) w.next_station = Station::kWs1;
      break;
  }
  return w;
}

SkeletonFrame SimulatedWorker::skeleton(int64_t utime) const {
  std::mt19937_64 rng(splitmix64(seed_ ^ splitmix64(static_cast<uint64_t>(utime))));
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  SkeletonFrame f;
  f.utime = utime;
  if (profile_.dropout_rate > 0.0 && u(rng) < profile_.dropout_rate) {
    f.position.setConstant(std::numeric_limits<double>::quiet_NaN());
    f.confidence.setZero();
    return f;
  }
  f.position = pose_body(body_, wrist_);
  for (int j = 0; j < kNumSkeletonJoints; ++j) {
    for (int c = 0; c < 3; ++c) f.position(j, c) += profile_.wrist_noise * n(rng);
    // Seen from the ceiling (§VI.A): head and arms clearly, legs partly hidden by the table.
    const bool leg = j >= static_cast<int>(Joint::kRightHip) &&
                     j <= static_cast<int>(Joint::kLeftAnkle);
    const double base = leg ? 0.55 : 0.9;
    f.confidence(j) = static_cast<float>(std::clamp(base - 0.05 * std::abs(n(rng)), 0.0, 1.0));
  }
  return f;
}

std::optional<Feedback> SimulatedWorker::notice(int64_t decision_utime, Task robot_task,
                                                Task right_task) {
  if (robot_task == right_task) return std::nullopt;
  // paper 000 §VI.A: only a wrong action the worker notices is corrected.
  if (std::uniform_real_distribution<double>(0.0, 1.0)(notice_rng_) >= profile_.notice_prob) {
    return std::nullopt;
  }
  const double delay = draw_lognormal(notice_rng_, profile_.notice_delay);
  return Feedback{decision_utime + to_us(delay), right_task};
}

std::pair<Feedback, std::optional<Feedback>> SimulatedWorker::type_number(
    const Feedback& noticed) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  if (u(notice_rng_) >= profile_.mistype_prob) return {noticed, std::nullopt};
  // A slip of the finger: any other task number, 0 (wait) included.
  const int shift = std::uniform_int_distribution<int>(1, kNumTasks)(notice_rng_);
  const Task typed = static_cast<Task>((static_cast<int>(noticed.task) + shift) % (kNumTasks + 1));
  std::optional<Feedback> revision;
  if (u(notice_rng_) < profile_.revise_prob) {
    revision = Feedback{noticed.utime + to_us(draw_lognormal(notice_rng_, profile_.revise_delay)),
                        noticed.task};
  }
  return {Feedback{noticed.utime, typed}, revision};
}

std::optional<Feedback> SimulatedWorker::answer(int64_t decision_utime, Task right_task) {
  if (std::uniform_real_distribution<double>(0.0, 1.0)(notice_rng_) >= profile_.answer_prob) {
    return std::nullopt;
  }
  return Feedback{decision_utime + to_us(draw_lognormal(notice_rng_, profile_.notice_delay)),
                  right_task};
}

}  // namespace hrc::sim
