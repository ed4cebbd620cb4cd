#include "cell/perception.h"

#include <cmath>
#include <iostream>

#include "common/skeleton.h"

namespace hrc::cell {

skt::AccessTracker make_access_tracker(const model::CellModel& model) {
  std::vector<skt::Skt> skts;
  for (const auto& s : model.skts) {
    skt::Skt k;
    k.mean = s.mean;
    k.covariance = s.covariance;
    k.access_radius = s.access_radius;
    skts.push_back(k);
  }
  return skt::AccessTracker(skt::SktSet(std::move(skts)), model.tracker);
}

estimation::TaskProcessEstimator make_task_process_estimator(const model::CellModel& model) {
  estimation::ConditionalMarkov markov(model.num_skts(), model.markov_num_classes,
                                       model.markov_counts, model.markov_smoothing);
  estimation::WorkTimeClasses classes(model.work_time_edges);
  std::vector<std::optional<estimation::WorkTimeHmm>> hmms;
  for (const auto& h : model.work_time_hmm) {
    if (!h) {
      hmms.emplace_back(std::nullopt);
      continue;
    }
    hmms.push_back(estimation::WorkTimeHmm{estimation::Hmm(h->startprob, h->transmat),
                                           h->means, h->vars});
  }
  return estimation::TaskProcessEstimator(std::move(markov), std::move(classes),
                                          std::move(hmms));
}

AccessRecognizer::AccessRecognizer(const model::CellModel& model, std::string name)
    : bus::Component(std::move(name)), tracker_(make_access_tracker(model)) {}

void AccessRecognizer::on_start(bus::Bus& bus, int64_t) {
  bus_ = &bus;
  bus.subscribe_msg<hrc::skeleton_t>(
      bus::kChannelSkeleton,
      [this](const std::string&, const hrc::skeleton_t& s) { inbox_.push_back(s); });
}

void AccessRecognizer::on_tick(int64_t utime) {
  while (!inbox_.empty()) {
    const hrc::skeleton_t s = std::move(inbox_.front());
    inbox_.pop_front();
    ++counts_.frames;
    if (s.person_id != 0) continue;
    if (s.num_joints <= kRightWristIndex ||
        static_cast<int>(s.position.size()) != s.num_joints) {
      ++counts_.malformed;
      continue;
    }
    // Checked before the order: a frame from the future must not become the last one,
    // or every real frame after it would look backwards.
    if (s.utime > utime + kFrameFutureToleranceUs) {
      ++counts_.future_time;
      bus_->count_rejected(
          bus::kChannelSkeleton,
          "a frame stamped " + std::to_string(s.utime - utime) + " us ahead of the clock");
      continue;
    }
    if (has_last_ && s.utime <= last_utime_) {
      ++counts_.backwards_time;
      continue;
    }
    has_last_ = true;
    last_utime_ = s.utime;
    const auto& w = s.position[kRightWristIndex];
    const Eigen::Vector3d wrist(w[0], w[1], w[2]);
    if (!wrist.allFinite()) {
      ++counts_.nan_wrist;
    }
    // A non-finite wrist is a missing sample for the tracker (it bridges short gaps).
    const Eigen::Vector3d sample =
        wrist.allFinite() ? wrist : Eigen::Vector3d::Constant(std::nan(""));
    for (const auto& ev : tracker_.update(s.utime, sample)) {
      hrc::access_event_t m{};
      m.utime = ev.utime;
      m.skt = ev.skt;
      m.kind = static_cast<int8_t>(ev.kind);
      m.duration_s = ev.duration_s;
      for (int i = 0; i < 3; ++i) m.position[i] = ev.position[i];
      m.mahalanobis = ev.mahalanobis;
      bus_->publish_msg(bus::kChannelAccess, m);
      ++counts_.events;
    }
  }
}

hrc::task_estimate_t to_msg(const estimation::TaskEstimate& e) {
  hrc::task_estimate_t m{};
  m.utime = e.utime;
  m.current_skt = e.current_skt;
  m.previous_skt = e.previous_skt;
  m.work_time_class = e.work_time_class;
  m.elapsed_s = e.elapsed_s;
  m.expected_work_time_s = e.expected_work_time_s;
  m.human_error = e.human_error;
  m.estimated_next_skt = e.estimated_next_skt;
  m.num_skts = static_cast<int32_t>(e.next_skt_prob.size());
  m.next_skt_prob.assign(e.next_skt_prob.data(), e.next_skt_prob.data() + e.next_skt_prob.size());
  m.completed_accesses = e.completed_accesses;
  return m;
}

TaskEstimatorComponent::TaskEstimatorComponent(const model::CellModel& model, int64_t period_us,
                                               std::string name)
    : bus::Component(std::move(name)),
      estimator_(make_task_process_estimator(model)),
      period_us_(period_us) {
  if (period_us_ <= 0) throw InputError("the estimate period must be positive [us]");
}

void TaskEstimatorComponent::on_start(bus::Bus& bus, int64_t utime) {
  bus_ = &bus;
  next_periodic_ = utime;
  bus.subscribe_msg<hrc::access_event_t>(
      bus::kChannelAccess,
      [this](const std::string&, const hrc::access_event_t& e) { inbox_.push_back(e); });
}

void TaskEstimatorComponent::publish(const estimation::TaskEstimate& e) {
  bus_->publish_msg(bus::kChannelTaskEstimate, to_msg(e));
  ++published_;
}

void TaskEstimatorComponent::on_tick(int64_t utime) {
  bool any = false;
  while (!inbox_.empty()) {
    const hrc::access_event_t e = inbox_.front();
    inbox_.pop_front();
    try {
      if (e.kind == hrc::access_event_t::ENTER) {
        publish(estimator_.on_enter(e.utime, e.skt));
      } else if (e.kind == hrc::access_event_t::EXIT) {
        publish(estimator_.on_exit(e.utime, e.skt, e.duration_s));
      } else {
        ++rejected_;
        continue;
      }
      any = true;
    } catch (const InputError& err) {
      if (rejected_++ == 0) {
        std::cerr << "hrc estimator: access event skipped: " << err.what() << "\n";
      }
    }
  }
  if (any) {
    next_periodic_ = utime + period_us_;
  } else if (utime >= next_periodic_) {
    try {
      publish(estimator_.estimate(utime));
    } catch (const InputError&) {
      ++rejected_;  // an event stamped after this tick: estimate next tick
    }
    next_periodic_ = utime + period_us_;
  }
}

}  // namespace hrc::cell
