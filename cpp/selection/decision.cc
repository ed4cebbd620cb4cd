#include "selection/decision.h"

#include <cmath>
#include <sstream>

#include "common/error.h"

namespace hrc::selection {

const char* mode_name(Mode mode) {
  switch (mode) {
    case Mode::kRuleBased:
      return "rule_based";
    case Mode::kTraining:
      return "training";
    case Mode::kAfterLearning:
      return "after_learning";
    case Mode::kOperator:
      return "operator";
  }
  return "unknown";
}

Mode mode_from_name(const std::string& name) {
  for (Mode m : kRunModes) {
    if (name == mode_name(m)) return m;
  }
  throw ModelError("run mode '" + name +
                   "' is unknown: use operator, rule_based, training or after_learning");
}

void SelectionInput::validate() const {
  const int n = num_skts();
  if (utime < 0) {
    throw InputError("selection input utime " + std::to_string(utime) +
                     " is negative; pass microseconds since the start of the run");
  }
  auto check_skt = [n](int skt, const char* what) {
    if (skt < -1 || skt >= n) {
      throw InputError(std::string(what) + " " + std::to_string(skt) +
                       " is out of range: the cell model has " + std::to_string(n) +
                       " SKTs (0.." + std::to_string(n - 1) + "), -1 means none");
    }
  };
  check_skt(current_skt, "current_skt");
  check_skt(estimated_next_skt, "estimated_next_skt");
  check_skt(previous_skt, "previous_skt");
  if (work_time_class < -1) {
    throw InputError("work_time_class " + std::to_string(work_time_class) +
                     " is negative: pass a class >= 0, or -1 for none");
  }
  for (int k = 0; k < n; ++k) {
    if (skt_station[k] && (static_cast<int>(*skt_station[k]) < 0 ||
                           static_cast<int>(*skt_station[k]) >= kNumStations)) {
      throw InputError("skt_station[" + std::to_string(k) + "] = " +
                       std::to_string(static_cast<int>(*skt_station[k])) +
                       " is not a station; use 0..4 (WS1..Storage) or none");
    }
  }
  if (static_cast<int>(skt_access_count.size()) != n) {
    throw InputError("skt_access_count has " + std::to_string(skt_access_count.size()) +
                     " entries but skt_station has " + std::to_string(n) +
                     "; pass one access count per SKT");
  }
  for (int k = 0; k < n; ++k) {
    if (skt_access_count[k] < 0) {
      throw InputError("skt_access_count[" + std::to_string(k) + "] = " +
                       std::to_string(skt_access_count[k]) + " is negative");
    }
  }
  if (!task_executed_count.empty()) {
    if (task_executed_count.size() != static_cast<size_t>(kNumTasks)) {
      throw InputError("task_executed_count has " +
                       std::to_string(task_executed_count.size()) + " entries; pass " +
                       std::to_string(kNumTasks) +
                       " (tasks 1..4) or none to use the selector's own counts");
    }
    for (int t = 0; t < kNumTasks; ++t) {
      if (task_executed_count[t] < 0) {
        throw InputError("task_executed_count for task " + std::to_string(t + 1) +
                         " is negative");
      }
    }
  }
  if (!robot_can_run.empty() && robot_can_run.size() != static_cast<size_t>(kNumTasks)) {
    throw InputError("robot_can_run has " + std::to_string(robot_can_run.size()) +
                     " entries; pass " + std::to_string(kNumTasks) +
                     " (tasks 1..4) or none when every task can run");
  }
  if (!wrist_distance_m.empty()) {
    if (wrist_distance_m.size() != static_cast<size_t>(kNumStations)) {
      throw InputError("wrist_distance_m has " + std::to_string(wrist_distance_m.size()) +
                       " entries; pass one per station (" + std::to_string(kNumStations) +
                       ") or none");
    }
    for (int s = 0; s < kNumStations; ++s) {
      if (!std::isfinite(wrist_distance_m[s]) || wrist_distance_m[s] < 0.0) {
        throw InputError(std::string("wrist_distance_m to ") +
                         station_name(static_cast<Station>(s)) +
                         " is NaN, infinite or negative; pass a distance in metres");
      }
    }
  }
}

std::string SelectionInput::to_string() const {
  std::ostringstream os;
  os << "SelectionInput(utime=" << utime << ", current_skt=" << current_skt
     << ", estimated_next_skt=" << estimated_next_skt
     << ", human_error=" << (human_error ? "true" : "false") << ", skts=[";
  for (int k = 0; k < num_skts(); ++k) {
    os << (k ? ", " : "") << k << ":"
       << (skt_station[k] ? station_name(*skt_station[k]) : "-") << "x"
       << (k < static_cast<int>(skt_access_count.size()) ? skt_access_count[k] : 0);
  }
  os << "])";
  return os.str();
}

std::string Decision::to_string() const {
  std::ostringstream os;
  os << "Decision(#" << decision_id << " " << mode_name(mode) << " utime=" << utime
     << " task=" << static_cast<int>(task) << ":" << task_name(task)
     << " skt=" << current_skt << "->" << estimated_next_skt
     << (human_error ? " human_error" : "") << " [";
  for (int t = 0; t < kNumTasks; ++t) {
    os << (t ? " " : "") << (t + 1) << (executable[t] ? "+" : "-") << priority[t];
  }
  os << "] \"" << reason << "\")";
  return os.str();
}

std::string Feedback::to_string() const {
  std::ostringstream os;
  os << "Feedback(utime=" << utime << ", decision_id=" << decision_id
     << ", task=" << static_cast<int>(task) << ":" << task_name(task) << ")";
  return os.str();
}

}  // namespace hrc::selection
