#include "selection/rule_based.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <sstream>
#include <utility>
#include <vector>

#include "common/error.h"

namespace hrc::selection {

namespace {

std::string skt_label(const SelectionInput& in, int skt) {
  std::string s = "SKT " + std::to_string(skt);
  if (skt >= 0 && in.skt_station[skt]) s += std::string(" (") + station_name(*in.skt_station[skt]) + ")";
  return s;
}

std::string format_distance(double d) {
  std::ostringstream os;
  os.precision(2);
  os << std::fixed << d;
  return os.str();
}

/// "a, b (cause); c (cause2)" grouping tasks by the reason they were excluded.
std::string excluded_text(const std::vector<std::pair<std::string, std::string>>& excluded) {
  std::vector<std::pair<std::string, std::vector<std::string>>> groups;
  for (const auto& [task, cause] : excluded) {
    auto it = std::find_if(groups.begin(), groups.end(),
                           [&](const auto& g) { return g.first == cause; });
    if (it == groups.end()) {
      groups.push_back({cause, {task}});
    } else {
      it->second.push_back(task);
    }
  }
  std::string out;
  for (size_t g = 0; g < groups.size(); ++g) {
    if (g) out += "; ";
    for (size_t i = 0; i < groups[g].second.size(); ++i) {
      out += (i ? ", " : "") + groups[g].second[i];
    }
    out += " (" + groups[g].first + ")";
  }
  return out;
}

}  // namespace

void RuleBasedParams::validate() const {
  if (!std::isfinite(min_clearance_m) || min_clearance_m < 0.0) {
    throw ModelError("RuleBasedParams.min_clearance_m = " + std::to_string(min_clearance_m) +
                     " must be a finite distance >= 0 [m] (0 turns the margin off)");
  }
  std::array<bool, kNumTasks> seen{};
  for (int t : tie_order) {
    if (t < 1 || t > kNumTasks || seen[t - 1]) {
      throw ModelError("RuleBasedParams.tie_order must list each task 1..4 exactly once");
    }
    seen[t - 1] = true;
  }
}

std::string RuleBasedParams::to_string() const {
  std::ostringstream os;
  os << "RuleBasedParams(min_clearance_m=" << min_clearance_m << ", tie_order=["
     << tie_order[0] << ", " << tie_order[1] << ", " << tie_order[2] << ", " << tie_order[3]
     << "])";
  return os.str();
}

RuleBasedSelector::RuleBasedSelector(const RuleBasedParams& params) : params_(params) {
  params_.validate();
}

std::array<int64_t, kNumTasks> RuleBasedSelector::executed_counts() const {
  std::array<int64_t, kNumTasks> counts = done_;
  if (running_) counts[static_cast<int>(*running_) - 1] += 1;
  return counts;
}

Decision RuleBasedSelector::apply_rule(const SelectionInput& in,
                                       const std::array<int64_t, kNumTasks>& executed,
                                       const RuleBasedParams& params) {
  in.validate();
  params.validate();
  Decision d;
  d.utime = in.utime;
  d.mode = Mode::kRuleBased;
  d.current_skt = in.current_skt;
  d.estimated_next_skt = in.estimated_next_skt;

  auto station_of = [&](int skt) -> std::optional<Station> {
    return skt >= 0 ? in.skt_station[skt] : std::nullopt;
  };
  const std::optional<Station> here = station_of(in.current_skt);
  const std::optional<Station> next = station_of(in.estimated_next_skt);

  // Step 3: need = accesses of the task's station SKTs − executions of the task.
  std::array<int64_t, kNumStations> accesses{};
  for (int k = 0; k < in.num_skts(); ++k) {
    if (in.skt_station[k]) accesses[static_cast<int>(*in.skt_station[k])] += in.skt_access_count[k];
  }
  // Step 2: safety first, paper 000 §IV.
  std::vector<std::pair<std::string, std::string>> excluded;
  for (int i = 0; i < kNumTasks; ++i) {
    const Task task = static_cast<Task>(i + 1);
    const Station st = task_station(task);
    d.priority[i] = static_cast<double>(accesses[static_cast<int>(st)] - executed[i]);
    std::string cause;
    if (here && *here == st) {
      cause = std::string("worker at ") + station_name(st);
    } else if (next && *next == st) {
      cause = std::string("worker next at ") + station_name(st);
    } else if (!in.robot_can_run.empty() && !in.robot_can_run[i]) {
      cause = "robot cannot run it now";
    } else if (params.min_clearance_m > 0.0 && !in.wrist_distance_m.empty() &&
               in.wrist_distance_m[static_cast<int>(st)] < params.min_clearance_m) {
      cause = "wrist " + format_distance(in.wrist_distance_m[static_cast<int>(st)]) +
              " m from " + station_name(st) + " < " + format_distance(params.min_clearance_m) +
              " m";
    }
    d.executable[i] = cause.empty();
    if (!cause.empty()) excluded.emplace_back(task_name(task), cause);
  }
  const std::string excluded_note =
      excluded.empty() ? std::string() : "; excluded " + excluded_text(excluded);

  // Step 1: human error, paper 000 §IV ("the robot waits as a human error").
  const bool same_skt = in.current_skt >= 0 && in.current_skt == in.estimated_next_skt;
  if (in.human_error || same_skt) {
    d.human_error = true;
    d.task = Task::kWait;
    d.reason = same_skt ? "wait: human error (worker at " + skt_label(in, in.current_skt) +
                              " and estimated to work there next)"
                        : "wait: human error flagged by the task-process estimate (worker at " +
                              (in.current_skt >= 0 ? skt_label(in, in.current_skt)
                                                   : std::string("no SKT")) +
                              ")";
    return d;
  }

  // Step 4: highest need among executable tasks; ties by the fixed task order.
  int best = -1;
  for (int t : params.tie_order) {
    const int i = t - 1;
    if (!d.executable[i] || d.priority[i] <= 0.0) continue;
    if (best < 0 || d.priority[i] > d.priority[best]) best = i;
  }
  if (std::none_of(d.executable.begin(), d.executable.end(), [](bool b) { return b; })) {
    d.reason = "wait: no executable task" + excluded_note;
    return d;
  }
  if (best < 0) {
    d.reason = "wait: no task needed (every executable task served as often as its station "
               "was accessed)" +
               excluded_note;
    return d;
  }
  const Task task = static_cast<Task>(best + 1);
  const Station st = task_station(task);
  d.task = task;
  d.reason = std::string(task_name(task)) + ": " + station_name(st) + " accessed " +
             std::to_string(accesses[static_cast<int>(st)]) + "× vs served " +
             std::to_string(executed[best]) + "×" + excluded_note;
  return d;
}

Decision RuleBasedSelector::decide(const SelectionInput& input) {
  input.validate();
  if (input.utime < last_utime_) {
    throw InputError("selection input utime " + std::to_string(input.utime) +
                     " is earlier than the previous decision's (" +
                     std::to_string(last_utime_) + "); pass decisions in time order");
  }
  std::array<int64_t, kNumTasks> executed{};
  if (input.task_executed_count.empty()) {
    executed = executed_counts();
  } else {
    std::copy(input.task_executed_count.begin(), input.task_executed_count.end(),
              executed.begin());
  }
  Decision d = apply_rule(input, executed, params_);
  last_utime_ = input.utime;
  d.decision_id = ++last_decision_id_;
  d.mode = mode();
  return d;
}

void RuleBasedSelector::on_task_started(Task task, int64_t utime) {
  (void)utime;
  if (task == Task::kWait || static_cast<int>(task) < 0 ||
      static_cast<int>(task) > kNumTasks) {
    throw InputError("on_task_started: task " + std::to_string(static_cast<int>(task)) +
                     " is not a robot task; pass 1..4");
  }
  if (running_) {
    throw InputError(std::string("on_task_started(") + task_name(task) + ") while " +
                     task_name(*running_) +
                     " is still running; the robot runs one task at a time — call "
                     "on_task_done first");
  }
  running_ = task;
}

void RuleBasedSelector::on_task_done(Task task, int64_t utime, bool completed) {
  (void)utime;
  if (task == Task::kWait || static_cast<int>(task) < 0 ||
      static_cast<int>(task) > kNumTasks) {
    throw InputError("on_task_done: task " + std::to_string(static_cast<int>(task)) +
                     " is not a robot task; pass 1..4");
  }
  if (running_ && *running_ != task) {
    throw InputError(std::string("on_task_done(") + task_name(task) + ") but " +
                     task_name(*running_) + " is the task running");
  }
  running_.reset();
  if (completed) done_[static_cast<int>(task) - 1] += 1;
}

}  // namespace hrc::selection
