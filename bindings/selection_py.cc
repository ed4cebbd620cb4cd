// hrc_cpp._core.selection: the robot's task choice (paper 000 §IV, §V). Tasks cross as
// their numbers (0 wait, 1..4), stations as their indices (0 WS1 .. 4 Storage).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/typing.h>

#include <optional>
#include <string>
#include <vector>

#include "common/cell.h"
#include "common/error.h"
#include "selection/decision.h"
#include "selection/learning.h"
#include "selection/rule_based.h"
#include "selection/selector.h"

namespace py = pybind11;

namespace hrc::py_bindings {

namespace {

using selection::Decision;
using selection::Feedback;
using selection::Mode;
using selection::RuleBasedParams;
using selection::RuleBasedSelector;
using selection::SelectionInput;
using selection::Selector;

Station station_from_number(int s) {
  if (s < 0 || s >= kNumStations) {
    throw InputError("invalid station " + std::to_string(s) +
                     ": use 0 (WS1), 1 (WS2), 2 (WS3), 3 (WS4), 4 (Storage) or None");
  }
  return static_cast<Station>(s);
}

template <typename T>
py::array_t<T> to_array(const T* data, size_t n) {
  py::array_t<T> out(static_cast<py::ssize_t>(n));
  std::copy(data, data + n, out.mutable_data());
  return out;
}

/// Lets Python classes implement the Selector interface.
class PySelector : public Selector {
 public:
  Decision decide(const SelectionInput& input) override {
    PYBIND11_OVERRIDE_PURE(Decision, Selector, decide, input);
  }
  void on_task_started(Task task, int64_t utime) override {
    py::gil_scoped_acquire gil;
    py::function f = py::get_override(static_cast<const Selector*>(this), "on_task_started");
    if (!f) throw Error("Selector subclass must implement on_task_started");
    f(static_cast<int>(task), utime);
  }
  void on_task_done(Task task, int64_t utime, bool completed) override {
    py::gil_scoped_acquire gil;
    py::function f = py::get_override(static_cast<const Selector*>(this), "on_task_done");
    if (!f) throw Error("Selector subclass must implement on_task_done");
    f(static_cast<int>(task), utime, completed);
  }
  void on_feedback(const Feedback& feedback) override {
    PYBIND11_OVERRIDE(void, Selector, on_feedback, feedback);
  }
  Mode mode() const override { PYBIND11_OVERRIDE_PURE(Mode, Selector, mode, ); }
};

}  // namespace

void init_selection(py::module_ m) {
  // paper 000 §V.B: the worker corrects the robot by typing a task number.
  m.def(
      "task_names",
      [] {
        std::vector<std::string> names;
        for (int t = 0; t <= kNumTasks; ++t) names.emplace_back(task_name(static_cast<Task>(t)));
        return names;
      },
      "The robot's task names by number: [0] wait, [1] .. [4] the tasks.");
  m.def(
      "task_from_number", [](int number) { return static_cast<int>(task_from_number(number)); },
      py::arg("number"), "The task number itself if valid (0 wait, 1..4); InputError otherwise.");

  py::enum_<Mode>(m, "Mode", "How a decision was made (selection_decision_t constants).")
      .value("RULE_BASED", Mode::kRuleBased)
      .value("TRAINING", Mode::kTraining)
      .value("AFTER_LEARNING", Mode::kAfterLearning)
      .value("OPERATOR", Mode::kOperator);
  py::tuple run_modes(selection::kRunModes.size());
  py::list learning_modes;
  for (size_t i = 0; i < selection::kRunModes.size(); ++i) {
    run_modes[i] = selection::mode_name(selection::kRunModes[i]);
    if (selection::is_learning(selection::kRunModes[i])) {
      learning_modes.append(selection::mode_name(selection::kRunModes[i]));
    }
  }
  m.attr("RUN_MODES") = run_modes;  // the names a run's mode goes by, in study order
  m.attr("LEARNING_MODES") = py::tuple(learning_modes);
  m.def("mode_name", &selection::mode_name, py::arg("mode"));
  m.def("mode_from_name", &selection::mode_from_name, py::arg("name"));

  py::class_<SelectionInput>(m, "SelectionInput",
                             "What a selector sees for one decision (plain values).")
      .def(py::init<>())
      .def_readwrite("utime", &SelectionInput::utime, "[us]")
      .def_readwrite("current_skt", &SelectionInput::current_skt, "-1 if none")
      .def_readwrite("estimated_next_skt", &SelectionInput::estimated_next_skt,
                     "-1 if unknown")
      .def_readwrite("human_error", &SelectionInput::human_error)
      .def_readwrite("previous_skt", &SelectionInput::previous_skt)
      .def_readwrite("work_time_class", &SelectionInput::work_time_class)
      .def_property(
          "skt_station",
          [](const SelectionInput& in) {
            py::typing::List<py::typing::Optional<py::int_>> out;
            for (const auto& s : in.skt_station) {
              if (s) {
                out.append(static_cast<int>(*s));
              } else {
                out.append(py::none());
              }
            }
            return out;
          },
          [](SelectionInput& in, const std::vector<std::optional<int>>& stations) {
            std::vector<std::optional<Station>> out;
            for (const auto& s : stations) {
              out.push_back(s ? std::optional<Station>(station_from_number(*s))
                              : std::nullopt);
            }
            in.skt_station = std::move(out);
          },
          "Station index (0 WS1 .. 4 Storage) or None per SKT.")
      .def_readwrite("skt_access_count", &SelectionInput::skt_access_count)
      .def_readwrite("task_executed_count", &SelectionInput::task_executed_count,
                     "Tasks 1..4, or empty to use the selector's own counts.")
      .def_readwrite("robot_can_run", &SelectionInput::robot_can_run,
                     "Tasks 1..4, or empty when all can run.")
      .def_readwrite("wrist_distance_m", &SelectionInput::wrist_distance_m,
                     "Per station [m], or empty.")
      .def_property_readonly("num_skts", &SelectionInput::num_skts)
      .def("validate", &SelectionInput::validate)
      .def("__repr__", &SelectionInput::to_string);

  py::class_<Decision>(m, "Decision", "One task choice with its reasons.")
      .def(py::init<>())
      .def_readwrite("utime", &Decision::utime)
      .def_readwrite("decision_id", &Decision::decision_id)
      .def_readwrite("mode", &Decision::mode)
      .def_property(
          "task", [](const Decision& d) { return static_cast<int>(d.task); },
          [](Decision& d, int t) { d.task = task_from_number(t); }, "0 = wait, 1..4")
      .def_readwrite("current_skt", &Decision::current_skt)
      .def_readwrite("estimated_next_skt", &Decision::estimated_next_skt)
      .def_readwrite("human_error", &Decision::human_error)
      .def_readwrite("asking", &Decision::asking)
      .def_readwrite("state", &Decision::state)
      .def_property_readonly(
          "executable",
          [](const Decision& d) { return to_array(d.executable.data(), kNumTasks); },
          "bool array, task t at index t - 1")
      .def_property_readonly(
          "priority",
          [](const Decision& d) { return to_array(d.priority.data(), kNumTasks); },
          "float array, task t at index t - 1")
      .def_readwrite("reason", &Decision::reason)
      .def_property_readonly("task_name",
                             [](const Decision& d) { return std::string(task_name(d.task)); })
      .def("__repr__", &Decision::to_string);

  py::class_<Feedback>(m, "Feedback", "The worker's correction: the right task number.")
      .def(py::init([](int64_t utime, int64_t decision_id, int task) {
             return Feedback{utime, decision_id, task_from_number(task)};
           }),
           py::arg("utime"), py::arg("decision_id"), py::arg("task"))
      .def_readwrite("utime", &Feedback::utime)
      .def_readwrite("decision_id", &Feedback::decision_id)
      .def_property(
          "task", [](const Feedback& f) { return static_cast<int>(f.task); },
          [](Feedback& f, int t) { f.task = task_from_number(t); })
      .def("__repr__", &Feedback::to_string);

  py::class_<Selector, PySelector>(m, "Selector", "Interface of every task selector.")
      .def(py::init<>())
      .def("decide", &Selector::decide, py::arg("input"))
      .def(
          "on_task_started",
          [](Selector& s, int task, int64_t utime) {
            s.on_task_started(task_from_number(task), utime);
          },
          py::arg("task"), py::arg("utime"))
      .def(
          "on_task_done",
          [](Selector& s, int task, int64_t utime, bool completed) {
            s.on_task_done(task_from_number(task), utime, completed);
          },
          py::arg("task"), py::arg("utime"), py::arg("completed") = true)
      .def("on_feedback", &Selector::on_feedback, py::arg("feedback"))
      .def_property_readonly("mode", &Selector::mode);

  py::class_<RuleBasedParams>(m, "RuleBasedParams")
      .def(py::init([](double min_clearance_m, const std::array<int, kNumTasks>& tie_order) {
             RuleBasedParams p;
             p.min_clearance_m = min_clearance_m;
             p.tie_order = tie_order;
             return p;
           }),
           py::arg("min_clearance_m") = 0.0,
           py::arg("tie_order") = std::array<int, kNumTasks>{1, 2, 3, 4})
      .def_readwrite("min_clearance_m", &RuleBasedParams::min_clearance_m, "[m], 0 = off")
      .def_readwrite("tie_order", &RuleBasedParams::tie_order)
      .def("validate", &RuleBasedParams::validate)
      .def("__repr__", &RuleBasedParams::to_string);

  py::class_<RuleBasedSelector, Selector>(m, "RuleBasedSelector",
                                          "Rule-based task selection, paper 000 §IV.")
      .def(py::init<const RuleBasedParams&>(), py::arg("params") = RuleBasedParams{})
      .def_property_readonly("executed_counts",
                             [](const RuleBasedSelector& s) {
                               const auto c = s.executed_counts();
                               return to_array(c.data(), c.size());
                             })
      .def_property_readonly("running",
                             [](const RuleBasedSelector& s) -> std::optional<int> {
                               if (!s.running()) return std::nullopt;
                               return static_cast<int>(*s.running());
                             })
      .def_property_readonly("num_decisions", &RuleBasedSelector::num_decisions)
      .def_property_readonly("params", &RuleBasedSelector::params)
      .def_static(
          "apply_rule",
          [](const SelectionInput& in, const std::vector<int64_t>& executed,
             const RuleBasedParams& params) {
            if (executed.size() != static_cast<size_t>(kNumTasks)) {
              throw InputError("executed must hold 4 counts (tasks 1..4)");
            }
            in.validate();
            params.validate();
            std::array<int64_t, kNumTasks> e{};
            std::copy(executed.begin(), executed.end(), e.begin());
            return RuleBasedSelector::apply_rule(in, e, params);
          },
          py::arg("input"), py::arg("executed"), py::arg("params") = RuleBasedParams{});

  using selection::LearningStates;
  py::class_<LearningStates>(m, "LearningStates",
                             "Learning states (current SKT, previous SKT, work-time class).")
      .def(py::init<int, int>(), py::arg("num_skts"), py::arg("num_classes"))
      .def_property_readonly("num_states", &LearningStates::num_states)
      .def_property_readonly_static("num_actions",
                                    [](py::object) { return LearningStates::num_actions(); })
      .def("state", &LearningStates::state, py::arg("input"))
      .def("describe", &LearningStates::describe, py::arg("state"));
}

}  // namespace hrc::py_bindings
