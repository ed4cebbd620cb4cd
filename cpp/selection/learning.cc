#include "selection/learning.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "common/error.h"

namespace hrc::selection {

namespace {

learning::QLearningParams q_params(const LearningParams& p) {
  learning::QLearningParams q;
  q.alpha = p.alpha;
  q.gamma = p.gamma;
  q.epsilon_initial = 0.0;  // the §IV rule acts while the robot learns: no exploration
  return q;
}

std::string fixed(double v) {
  std::ostringstream os;
  os.precision(3);
  os << std::fixed << v;
  return os.str();
}

}  // namespace

LearningStates::LearningStates(int num_skts, int num_classes) : k_(num_skts), c_(num_classes) {
  if (num_skts < 1 || num_classes < 1) {
    throw ModelError("learning states need a cell model with at least one SKT and one "
                     "work-time class; fit the model from demonstrations first");
  }
}

int LearningStates::state(const SelectionInput& in) const {
  auto skt = [this](int k) { return k < 0 || k >= k_ ? 0 : k + 1; };
  const int cls = in.work_time_class < 0 ? 0 : std::min(in.work_time_class, c_ - 1) + 1;
  return (skt(in.current_skt) * (k_ + 1) + skt(in.previous_skt)) * (c_ + 1) + cls;
}

std::string LearningStates::describe(int state) const {
  const int cls = state % (c_ + 1) - 1;
  const int prev = (state / (c_ + 1)) % (k_ + 1) - 1;
  const int cur = state / ((c_ + 1) * (k_ + 1)) - 1;
  auto name = [](int k) { return k < 0 ? std::string("no SKT") : "SKT " + std::to_string(k); };
  return name(cur) + " after " + name(prev) +
         (cls < 0 ? std::string(", no class") : ", class " + std::to_string(cls));
}

void LearningParams::validate() const {
  auto bad = [](const char* field, double v, const char* range) {
    throw ModelError(std::string("learning ") + field + " = " + std::to_string(v) +
                     " is out of range: use " + range);
  };
  if (!(alpha > 0.0 && alpha <= 1.0)) bad("alpha", alpha, "0 < alpha <= 1 (paper 000: 0.1)");
  if (!(gamma >= 0.0 && gamma < 1.0)) bad("gamma", gamma, "0 <= gamma < 1 (paper 000: 0.9)");
  if (!(reward > 0.0 && std::isfinite(reward))) bad("reward", reward, "a positive number");
  if (!(feedback_window_s > 0.0 && std::isfinite(feedback_window_s))) {
    bad("feedback_window_s", feedback_window_s, "a positive number of seconds");
  }
  if (!(ask_margin >= 0.0 && std::isfinite(ask_margin))) {
    bad("ask_margin", ask_margin, "a value margin >= 0 (0 never asks)");
  }
}

std::string LearningParams::to_string() const {
  std::ostringstream os;
  os << "LearningParams(alpha=" << alpha << ", gamma=" << gamma << ", reward=" << reward
     << ", feedback_window_s=" << feedback_window_s << ", ask_margin=" << ask_margin
     << ", reteach=" << (reteach ? "true" : "false") << ")";
  return os.str();
}

Teacher::Teacher(const LearningStates& states, const LearningParams& params,
                 const std::string& journal_path, bool writable)
    : params_((params.validate(), params)),
      journal_(journal_path, states.num_states(), LearningStates::num_actions(), writable),
      learner_(states.num_states(), LearningStates::num_actions(), q_params(params),
               params.reward),
      writable_(writable) {
  if (journal_path.empty()) {
    throw ModelError("a learning selector needs the path of its teaching journal");
  }
  learner_.replay(journal_);
}

void Teacher::on_decision(const Decision& d, int state) {
  const int action = static_cast<int>(d.task);
  for (Open& o : open_) {
    // A run of waits in one state is one action, judged once.
    if (action == 0 && o.action == 0 && o.state == state && o.last_id == d.decision_id - 1) {
      o.last_id = d.decision_id;
      o.last_utime = d.utime;
      action_of_[d.decision_id] = o.first_id;
      return;
    }
  }
  open_.push_back({d.decision_id, d.decision_id, d.utime, state, action});
  action_of_[d.decision_id] = d.decision_id;
}

void Teacher::close(const Open& o, int64_t utime, int next_state, int taught, bool revision) {
  if (!writable_) return;
  learning::TaughtStep s;
  s.utime = utime;
  s.decision_id = o.first_id;
  s.state = o.state;
  s.action = o.action;
  s.next_state = next_state;
  s.taught = taught;
  s.revision = revision;
  // What the worker taught is on disk before it is learned; a plain reward need not be.
  journal_.append(s, taught >= 0 || revision);
  learner_.apply(s);
  if (revision) {
    ++revisions_;
  } else if (taught >= 0) {
    ++taught_;
  } else {
    ++rewarded_;
  }
}

void Teacher::on_feedback(const Feedback& f, int state_now) {
  const int task = static_cast<int>(f.task);
  if (task < 0 || task > kNumTasks) {
    throw InputError("invalid task number " + std::to_string(task) +
                     " in feedback: enter 0 (wait) to " + std::to_string(kNumTasks));
  }
  auto it = action_of_.find(f.decision_id);
  if (it == action_of_.end()) {
    throw InputError("feedback for decision " + std::to_string(f.decision_id) +
                     ", which this selector never made: give feedback on the robot's "
                     "current or a recent action");
  }
  const int64_t first = it->second;
  auto open = std::find_if(open_.begin(), open_.end(),
                           [&](const Open& o) { return o.first_id == first; });
  if (open != open_.end()) {
    const Open o = *open;
    open_.erase(open);
    close(o, f.utime, state_now, task, false);
    return;
  }
  // Its window had passed, or it was taught already: a late correction.
  Open o;
  o.first_id = first;
  close(o, f.utime, 0, task, true);
}

void Teacher::close_expired(int64_t utime, int state_now) {
  const auto window = static_cast<int64_t>(std::llround(params_.feedback_window_s * 1e6));
  for (size_t i = 0; i < open_.size();) {
    if (utime - open_[i].last_utime > window) {
      const Open o = open_[i];
      open_.erase(open_.begin() + static_cast<std::ptrdiff_t>(i));
      close(o, utime, state_now, -1, false);
    } else {
      ++i;
    }
  }
}

void Teacher::close_all(int64_t utime, int state_now) {
  const std::vector<Open> all = open_;
  open_.clear();
  for (const Open& o : all) close(o, utime, state_now, -1, false);
}

TrainingSelector::TrainingSelector(const LearningStates& states, const std::string& journal_path,
                                   const LearningParams& params, const RuleBasedParams& rule)
    : LearningSelector(states, params, rule, journal_path, true) {}

Decision TrainingSelector::decide(const SelectionInput& input) {
  Decision d = rule_.decide(input);
  d.mode = mode();
  d.state = state_now_ = states_.state(input);
  teacher_.on_decision(d, d.state);
  return d;
}

void TrainingSelector::on_feedback(const Feedback& feedback) {
  teacher_.on_feedback(feedback, state_now_);
}

void TrainingSelector::observe(const SelectionInput& input) {
  state_now_ = states_.state(input);
  teacher_.close_expired(input.utime, state_now_);
}

void TrainingSelector::finish(const SelectionInput& input) {
  teacher_.close_all(input.utime, states_.state(input));
}

AfterLearningSelector::AfterLearningSelector(const LearningStates& states,
                                             const std::string& journal_path,
                                             const LearningParams& params,
                                             const RuleBasedParams& rule)
    : LearningSelector(states, params, rule, journal_path, params.reteach),
      params_(params),
      rule_params_(rule) {
  solve();
}

void AfterLearningSelector::solve() {
  const learning::Mdp mdp = teacher_.learner().mdp();
  q_star_ = learning::value_iteration(mdp, params_.gamma).q;
  const int na = LearningStates::num_actions();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Eigen::MatrixXd sum_skt = Eigen::MatrixXd::Zero(states_.num_skts() + 1, na);
  Eigen::MatrixXd n_skt = Eigen::MatrixXd::Zero(states_.num_skts() + 1, na);
  for (int s = 0; s < q_star_.rows(); ++s) {
    const int g = states_.current_skt(s) + 1;
    for (int a = 0; a < na; ++a) {
      if (!std::isfinite(q_star_(s, a))) continue;
      sum_skt(g, a) += q_star_(s, a);
      n_skt(g, a) += 1.0;
    }
  }
  q_by_skt_ = Eigen::MatrixXd::Constant(sum_skt.rows(), na, nan);
  q_all_ = Eigen::VectorXd::Constant(na, nan);
  for (int a = 0; a < na; ++a) {
    for (int g = 0; g < sum_skt.rows(); ++g) {
      if (n_skt(g, a) > 0) q_by_skt_(g, a) = sum_skt(g, a) / n_skt(g, a);
    }
    if (n_skt.col(a).sum() > 0) q_all_[a] = sum_skt.col(a).sum() / n_skt.col(a).sum();
  }
}

double AfterLearningSelector::value(int state, int action, bool* backed_off) const {
  if (backed_off) *backed_off = false;
  const double v = q_star_(state, action);
  if (std::isfinite(v)) return v;
  if (backed_off) *backed_off = true;
  const double by_skt = q_by_skt_(states_.current_skt(state) + 1, action);
  return std::isfinite(by_skt) ? by_skt : q_all_[action];
}

Decision AfterLearningSelector::decide(const SelectionInput& input) {
  input.validate();
  if (input.utime < last_utime_) {
    throw InputError("selection input utime " + std::to_string(input.utime) +
                     " is earlier than the previous decision's; pass decisions in time order");
  }
  last_utime_ = input.utime;
  const Decision rule = RuleBasedSelector::apply_rule(input, rule_.executed_counts(), rule_params_);
  const int s = state_now_ = states_.state(input);
  Decision d = rule;
  d.decision_id = ++last_id_;
  d.mode = mode();
  d.state = s;
  if (rule.human_error) return d;  // §IV first: safety and the human-error wait

  auto allowed = [&](int a) { return a == 0 || d.executable[static_cast<size_t>(a - 1)]; };
  if (auto it = answers_.find(s); it != answers_.end() && allowed(static_cast<int>(it->second))) {
    d.task = it->second;
    d.reason = std::string(task_name(d.task)) + ": the worker's answer in " + states_.describe(s);
    if (params_.reteach) teacher_.on_decision(d, s);
    return d;
  }
  // §V.C: the §IV choice (need counts from the work log) unless the worker taught
  // something else here — in this state or, if nothing was taught in it, in the states
  // with the same current SKT — that safety and the preconditions allow; the MDP's values
  // rank them, a taught task winning a tie.
  const learning::FeedbackLearner& learner = teacher_.learner();
  std::vector<int> taught = learner.taught_actions(s);
  bool similar = false;
  if (taught.empty()) {
    similar = true;
    const int per_skt = states_.num_states() / (states_.num_skts() + 1);
    const int first = (states_.current_skt(s) + 1) * per_skt;
    for (int o = first; o < first + per_skt; ++o) {
      for (int a : learner.taught_actions(o)) {
        if (std::find(taught.begin(), taught.end(), a) == taught.end()) taught.push_back(a);
      }
    }
  }
  const int rule_choice = static_cast<int>(rule.task);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto v = [&](int a) {
    const double x = value(s, a);
    return std::isfinite(x) ? x : -std::numeric_limits<double>::infinity();
  };
  int best = rule_choice, second = -1;
  for (int a : taught) {
    if (!allowed(a) || a == best) continue;
    if (v(a) >= v(best)) {
      second = best;
      best = a;
    } else if (second < 0 || v(a) > v(second)) {
      second = a;
    }
  }
  if (best == rule_choice) {
    if (!learner.visited(s)) {
      d.reason = "not in the training experience (" + states_.describe(s) + "), §IV rule: " +
                 rule.reason;
    } else {
      d.reason = "§IV rule, nothing else taught for " + states_.describe(s) + ": " + rule.reason;
    }
  } else {
    const double vb = v(best);
    const double vs = second >= 0 ? v(second) : nan;
    if (params_.ask_margin > 0.0 && second >= 0 && vb - vs < params_.ask_margin) {
      d.task = Task::kWait;
      d.asking = true;
      d.reason = "asking the worker: " + std::string(task_name(static_cast<Task>(best))) +
                 " (Q* " + fixed(vb) + ") or " + task_name(static_cast<Task>(second)) +
                 " (Q* " + fixed(vs) + ") in " + states_.describe(s);
      asked_state_[d.decision_id] = s;
      ++asks_;
      return d;
    }
    d.task = static_cast<Task>(best);
    d.reason = std::string(task_name(d.task)) + ": taught in " +
               (similar ? "states like " : "") + states_.describe(s) + " (Q* " + fixed(vb) +
               (second >= 0 ? ", next " + std::string(task_name(static_cast<Task>(second))) +
                                  " " + fixed(vs)
                            : std::string()) +
               ")";
  }
  if (params_.reteach) teacher_.on_decision(d, s);
  return d;
}

void AfterLearningSelector::on_feedback(const Feedback& feedback) {
  if (auto it = asked_state_.find(feedback.decision_id); it != asked_state_.end()) {
    if (static_cast<int>(feedback.task) < 0 || static_cast<int>(feedback.task) > kNumTasks) {
      throw InputError("invalid task number in the answer: enter 0 (wait) to " +
                       std::to_string(kNumTasks));
    }
    answers_[it->second] = feedback.task;
    return;
  }
  if (!params_.reteach) {
    if (feedback.decision_id < 1 || feedback.decision_id > last_id_) {
      throw InputError("feedback for decision " + std::to_string(feedback.decision_id) +
                       ", which this selector never made");
    }
    return;  // the paper's after-learning system cannot be re-taught (§VII.B)
  }
  teacher_.on_feedback(feedback, state_now_);
  solve();
}

void AfterLearningSelector::observe(const SelectionInput& input) {
  state_now_ = states_.state(input);
  if (params_.reteach) teacher_.close_expired(input.utime, state_now_);
}

void AfterLearningSelector::finish(const SelectionInput& input) {
  if (params_.reteach) teacher_.close_all(input.utime, states_.state(input));
}

}  // namespace hrc::selection
