#include "estimation/task_process.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.h"

namespace hrc::estimation {

TaskProcessEstimator::TaskProcessEstimator(
    ConditionalMarkov markov, WorkTimeClasses classes,
    std::vector<std::optional<WorkTimeHmm>> work_time_hmms)
    : markov_(std::move(markov)),
      classes_(std::move(classes)),
      hmms_(std::move(work_time_hmms)) {
  const int k = markov_.num_skts();
  if (classes_.num_skts() != k) {
    throw ModelError("TaskProcessEstimator: the work-time classes cover " +
                     std::to_string(classes_.num_skts()) + " SKTs, the Markov model " +
                     std::to_string(k) + "; fit both from the same SKT set");
  }
  if (classes_.num_classes() != markov_.num_classes()) {
    throw ModelError("TaskProcessEstimator: the work-time classes give " +
                     std::to_string(classes_.num_classes()) +
                     " classes, the Markov model has " +
                     std::to_string(markov_.num_classes()) +
                     "; num_classes must be 1 + the largest number of edges");
  }
  if (static_cast<int>(hmms_.size()) != k) {
    throw ModelError("TaskProcessEstimator: " + std::to_string(hmms_.size()) +
                     " work-time HMMs for " + std::to_string(k) +
                     " SKTs; pass one per SKT (std::nullopt / None where there is none)");
  }
  completed_.assign(static_cast<size_t>(k), 0);
  filters_.reserve(hmms_.size());
  for (size_t i = 0; i < hmms_.size(); ++i) {
    if (hmms_[i]) {
      try {
        hmms_[i]->validate();
      } catch (const ModelError& e) {
        throw ModelError("TaskProcessEstimator: SKT " + std::to_string(i) + ": " + e.what());
      }
      filters_.emplace_back(std::in_place, hmms_[i]->hmm, hmms_[i]->means, hmms_[i]->vars);
    } else {
      filters_.emplace_back(std::nullopt);
    }
  }
}

void TaskProcessEstimator::check_event(int64_t utime, int skt, const char* what) const {
  if (skt < 0 || skt >= num_skts()) {
    throw InputError(std::string("TaskProcessEstimator::") + what + ": SKT " +
                     std::to_string(skt) + " is outside [0, " + std::to_string(num_skts()) +
                     ")");
  }
  if (any_event_ && utime < last_utime_) {
    throw InputError(std::string("TaskProcessEstimator::") + what + ": utime " +
                     std::to_string(utime) + " us is before the last event at " +
                     std::to_string(last_utime_) + " us; deliver events in time order");
  }
}

double TaskProcessEstimator::expected_work_time(int skt) const {
  if (skt < 0 || skt >= num_skts()) {
    throw InputError("TaskProcessEstimator::expected_work_time: SKT " +
                     std::to_string(skt) + " is outside [0, " + std::to_string(num_skts()) +
                     ")");
  }
  const auto& hmm = hmms_[static_cast<size_t>(skt)];
  if (!hmm) return std::numeric_limits<double>::quiet_NaN();
  // The regime distribution of the next access: the filter's one-step prediction.
  return hmm->expected_work_time(filters_[static_cast<size_t>(skt)]->predict());
}

TaskEstimate TaskProcessEstimator::on_enter(int64_t utime, int skt) {
  check_event(utime, skt, "on_enter");
  if (current_ != -1) {
    throw InputError("TaskProcessEstimator::on_enter: SKT " + std::to_string(skt) +
                     " entered while still in SKT " + std::to_string(current_) +
                     "; deliver the exit from SKT " + std::to_string(current_) + " first");
  }
  current_ = skt;
  enter_utime_ = utime;
  // Re-entering the last completed SKT continues that access (repeats merge).
  context_prev_ = skt == prev_ ? prev_before_ : prev_;
  // paper 000 §IV: back at the SKT of a human error is the redo the estimate expected.
  redo_ = human_error_ && error_skt_ == skt;
  if (!redo_) {
    human_error_ = false;
    error_skt_ = -1;
  }
  last_utime_ = utime;
  any_event_ = true;
  return estimate(utime);
}

// paper 000 §III.C: a work time under the threshold is a human error and the process
// does not transition; §IV: the robot then expects the worker to redo that SKT.
TaskEstimate TaskProcessEstimator::on_exit(int64_t utime, int skt, double duration_s) {
  check_event(utime, skt, "on_exit");
  if (current_ != skt) {
    throw InputError("TaskProcessEstimator::on_exit: exit from SKT " + std::to_string(skt) +
                     (current_ == -1 ? std::string(" while in no SKT")
                                     : " while in SKT " + std::to_string(current_)) +
                     "; every exit must follow the enter of the same SKT");
  }
  if (!std::isfinite(duration_s) || duration_s < 0.0) {
    throw InputError("TaskProcessEstimator::on_exit: duration " +
                     std::to_string(duration_s) +
                     " s is not a work time; pass a finite number of seconds >= 0");
  }
  const int cls = classes_.classify(skt, duration_s);
  if (cls == 0) {
    human_error_ = true;
    error_skt_ = skt;
  } else {
    auto& filter = filters_[static_cast<size_t>(skt)];
    if (filter) {
      const Eigen::Matrix<double, 1, 1> x(std::log(duration_s));
      filter->update(x);
    }
    if (skt == prev_) {
      last_class_ = std::max(last_class_, cls);
    } else {
      prev_before_ = context_prev_;
      prev_ = skt;
      last_class_ = cls;
      ++completed_[static_cast<size_t>(skt)];
    }
    human_error_ = false;
    error_skt_ = -1;
  }
  current_ = -1;
  redo_ = false;
  last_utime_ = utime;
  any_event_ = true;
  return estimate(utime);
}

TaskEstimate TaskProcessEstimator::estimate(int64_t utime) const {
  if (any_event_ && utime < last_utime_) {
    throw InputError("TaskProcessEstimator::estimate: utime " + std::to_string(utime) +
                     " us is before the last event at " + std::to_string(last_utime_) +
                     " us; ask for estimates in time order");
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  TaskEstimate e;
  e.utime = utime;
  e.human_error = human_error_;
  e.completed_accesses = completed_;
  if (current_ != -1) {
    e.current_skt = current_;
    e.previous_skt = context_prev_;
    e.elapsed_s = static_cast<double>(utime - enter_utime_) * 1e-6;
    e.expected_work_time_s = expected_work_time(current_);
    const int elapsed_cls = classes_.classify(current_, e.elapsed_s);
    const int expected_cls = std::isnan(e.expected_work_time_s)
                                 ? 1
                                 : classes_.classify(current_, e.expected_work_time_s);
    e.work_time_class = std::min(std::max(expected_cls, elapsed_cls),
                                 markov_.num_classes() - 1);
    if (redo_ && elapsed_cls == 0) {
      e.work_time_class = 0;
      e.next_skt_prob = one_hot(current_);
      e.estimated_next_skt = current_;
    } else {
      e.human_error = false;
      e.next_skt_prob = markov_.next_distribution(current_, context_prev_, e.work_time_class);
      e.estimated_next_skt = argmax(e.next_skt_prob);
    }
  } else if (human_error_) {
    e.previous_skt = prev_;
    e.work_time_class = 0;
    e.next_skt_prob = one_hot(error_skt_);
    e.estimated_next_skt = error_skt_;
    e.expected_work_time_s = expected_work_time(error_skt_);
  } else if (prev_ != -1) {
    e.previous_skt = prev_;
    e.work_time_class = last_class_;
    e.next_skt_prob = markov_.next_distribution(prev_, prev_before_, last_class_);
    e.estimated_next_skt = argmax(e.next_skt_prob);
    e.expected_work_time_s = expected_work_time(e.estimated_next_skt);
  } else {
    e.next_skt_prob = Eigen::VectorXd::Constant(num_skts(), 1.0 / num_skts());
    e.expected_work_time_s = nan;
  }
  return e;
}

void TaskProcessEstimator::reset() {
  for (auto& f : filters_) {
    if (f) f->reset();
  }
  any_event_ = false;
  last_utime_ = 0;
  current_ = -1;
  enter_utime_ = 0;
  context_prev_ = prev_ = prev_before_ = -1;
  last_class_ = -1;
  human_error_ = false;
  error_skt_ = -1;
  redo_ = false;
  std::fill(completed_.begin(), completed_.end(), 0);
}

Eigen::VectorXd TaskProcessEstimator::one_hot(int skt) const {
  Eigen::VectorXd p = Eigen::VectorXd::Zero(num_skts());
  p[skt] = 1.0;
  return p;
}

int TaskProcessEstimator::argmax(const Eigen::VectorXd& p) {
  Eigen::Index best = 0;
  p.maxCoeff(&best);
  return static_cast<int>(best);
}

}  // namespace hrc::estimation
