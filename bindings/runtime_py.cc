// hrc_cpp._core.runtime: the run configuration, EmbeddedRun and its summary, and the
// cell-model reader (see cpp/runs/run.h for the API this mirrors).
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>
#include <sstream>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>

#include "model/bundle.h"
#include "runs/process_run.h"
#include "runs/run.h"
#include "runs/run_fields.h"

namespace py = pybind11;

namespace hrc::py_bindings {

void init_runtime(py::module_ m) {
  using namespace hrc::bus;
  using namespace hrc::model;
  using namespace hrc::cell;
  using namespace hrc::world;
  using namespace hrc::runs;

  py::class_<ChannelStats>(m, "ChannelStats", "Per-channel traffic counters of one bus.")
      .def(py::init<>())
      .def_readonly("published", &ChannelStats::published)
      .def_readonly("received", &ChannelStats::received)
      .def_readonly("decode_errors", &ChannelStats::decode_errors)
      .def_readonly("rejected", &ChannelStats::rejected,
                    "decoded but refused: stamped beyond the clock, another run's clock")
      .def("__repr__", [](const ChannelStats& s) {
        return "ChannelStats(published=" + std::to_string(s.published) +
               ", received=" + std::to_string(s.received) +
               ", decode_errors=" + std::to_string(s.decode_errors) +
               ", rejected=" + std::to_string(s.rejected) + ")";
      });

  py::class_<RunConfig> run_config(m, "RunConfig",
                                   "What one run of the cell does (cpp/runs/run.h).");
  run_config.def(py::init<>());
  // One property per entry of the field table (runs/run_fields.h), which hrc_runtime's
  // flags and the TOML keys of `hrc run` come from too.
  for (const auto& f : run_config_fields()) {
    std::visit(
        [&](auto member) {
          using T = std::decay_t<decltype(std::declval<RunConfig&>().*member)>;
          if constexpr (std::is_same_v<T, selection::Mode>) {
            // The run's selection.Mode, read as its name (selection.RUN_MODES); set by
            // name or Mode.
            run_config.def_property(
                f.name,
                py::cpp_function(
                    [member](const RunConfig& c) { return selection::mode_name(c.*member); }),
                py::cpp_function(
                    [member](RunConfig& c, const py::object& mode) {
                      c.*member = py::isinstance<py::str>(mode)
                                      ? selection::mode_from_name(mode.cast<std::string>())
                                      : mode.cast<selection::Mode>();
                    },
                    py::is_method(run_config)),
                f.doc);
          } else {
            run_config.def_property(
                f.name, py::cpp_function([member](const RunConfig& c) { return c.*member; }),
                py::cpp_function([member](RunConfig& c, const T& v) { c.*member = v; },
                                 py::is_method(run_config)),
                f.doc);
          }
        },
        f.member);
  }
  run_config
      .def_static(
          "fields",
          [] {
            py::dict out;
            const RunConfig defaults;
            for (const auto& f : run_config_fields()) {
              py::dict d;
              d["type"] = f.type();
              d["flag"] = f.flag;
              d["doc"] = f.doc;
              std::visit(
                  [&](auto member) {
                    using T = std::decay_t<decltype(defaults.*member)>;
                    if constexpr (std::is_same_v<T, selection::Mode>) {
                      d["default"] = selection::mode_name(defaults.*member);
                    } else {
                      d["default"] = py::cast(defaults.*member);
                    }
                  },
                  f.member);
              out[f.name] = d;
            }
            return out;
          },
          "Every field: name -> {type ('str', 'bool', 'int', 'float', 'map'), flag (its "
          "hrc_runtime option), doc, default}, in cpp/runs/run.h's order.")
      .def("validate", &RunConfig::validate)
      .def("__repr__", &RunConfig::to_string);

  py::class_<AccessAccuracy>(m, "AccessAccuracy",
                             "True visits and how many were recognized (paper 000 §VI.C).")
      .def_readonly("visits", &AccessAccuracy::visits)
      .def_readonly("recognized", &AccessAccuracy::recognized)
      .def_readonly("accesses", &AccessAccuracy::accesses)
      .def_readonly("false_accesses", &AccessAccuracy::false_accesses)
      .def_property_readonly("rate", &AccessAccuracy::rate)
      .def("__repr__", [](const AccessAccuracy& a) {
        std::ostringstream os;
        os << "AccessAccuracy(rate=" << a.rate() << ", recognized=" << a.recognized
           << ", visits=" << a.visits << ", accesses=" << a.accesses
           << ", false_accesses=" << a.false_accesses << ")";
        return os.str();
      });

  py::class_<RecognizerCounts>(m, "RecognizerCounts", "Skeleton frames by what became of them.")
      .def_readonly("frames", &RecognizerCounts::frames)
      .def_readonly("nan_wrist", &RecognizerCounts::nan_wrist)
      .def_readonly("backwards_time", &RecognizerCounts::backwards_time)
      .def_readonly("future_time", &RecognizerCounts::future_time)
      .def_readonly("malformed", &RecognizerCounts::malformed)
      .def_readonly("events", &RecognizerCounts::events)
      .def("__repr__", [](const RecognizerCounts& c) {
        std::ostringstream os;
        os << "RecognizerCounts(frames=" << c.frames << ", nan_wrist=" << c.nan_wrist
           << ", backwards_time=" << c.backwards_time << ", future_time=" << c.future_time
           << ", malformed=" << c.malformed << ", events=" << c.events << ")";
        return os.str();
      });

  py::class_<TaskSummary>(m, "TaskSummary", "What one task of a run produced.")
      .def_property_readonly("mode",
                             [](const TaskSummary& s) { return selection::mode_name(s.mode); })
      .def_readonly("seed", &TaskSummary::seed)
      .def_readonly("sim_duration_s", &TaskSummary::sim_duration_s)
      .def_readonly("wall_s", &TaskSummary::wall_s)
      .def_readonly("cpu_s", &TaskSummary::cpu_s)
      .def_readonly("achievement_rate", &TaskSummary::achievement_rate)
      .def_readonly("assemblies_made", &TaskSummary::assemblies_made)
      .def_readonly("stored", &TaskSummary::stored)
      .def_readonly("finished", &TaskSummary::finished)
      .def_readonly("access", &TaskSummary::access)
      .def_readonly("decisions", &TaskSummary::decisions)
      .def_readonly("decisions_per_task", &TaskSummary::decisions_per_task)
      .def_readonly("wrong_decisions", &TaskSummary::wrong_decisions)
      .def_readonly("feedback", &TaskSummary::feedback)
      .def_readonly("feedback_received", &TaskSummary::feedback_received)
      .def_readonly("feedback_refused", &TaskSummary::feedback_refused)
      .def_readonly("feedback_should", &TaskSummary::feedback_should,
                    "robot actions the worker should have corrected (paper 000 Table I)")
      .def_readonly("feedback_given", &TaskSummary::feedback_given,
                    "corrections the worker entered (Table I)")
      .def_readonly("revisions", &TaskSummary::revisions,
                    "late corrections of what was taught (Table I)")
      .def_readonly("actions_judged", &TaskSummary::actions_judged)
      .def_readonly("asks", &TaskSummary::asks)
      .def_readonly("taught", &TaskSummary::taught)
      .def_readonly("journal_steps", &TaskSummary::journal_steps)
      .def_readonly("robot_tasks_done", &TaskSummary::robot_tasks_done)
      .def_readonly("robot_tasks_failed", &TaskSummary::robot_tasks_failed)
      .def_readonly("max_hand_force_n", &TaskSummary::max_hand_force_n, "[N]")
      .def_readonly("max_hand_force_by_arm_n", &TaskSummary::max_hand_force_by_arm_n,
                    "the arm's share of the largest hand contact: what its own motion "
                    "pressed into the hand (ISO/TS 15066 Annex A, docs/safety.md) [N]")
      .def_readonly("max_contact_approach_mps", &TaskSummary::max_contact_approach_mps,
                    "the arm's fastest approach toward the hand at a contact's onset [m/s]")
      .def_readonly("robot_tasks_refused", &TaskSummary::robot_tasks_refused)
      .def_readonly("commands_lost", &TaskSummary::commands_lost)
      .def_readonly("recognizer", &TaskSummary::recognizer)
      .def_readonly("estimator_rejected", &TaskSummary::estimator_rejected)
      .def_readonly("physics_steps", &TaskSummary::physics_steps)
      .def_readonly("control_steps", &TaskSummary::control_steps)
      .def_readonly("messages", &TaskSummary::messages)
      .def_readonly("decode_errors", &TaskSummary::decode_errors)
      .def_readonly("rejected", &TaskSummary::rejected)
      .def_readonly("logged_events", &TaskSummary::logged_events)
      .def("to_json", &summary_json,
           "The summary as the JSON hrc_runtime --summary writes (the field names, once).")
      .def("__repr__", &TaskSummary::to_string);

  py::class_<EmbeddedRun>(m, "EmbeddedRun",
                          "Every component in one process on memq:// with the simulated "
                          "clock; deterministic for a seed.")
      .def(py::init<RunConfig>(), py::arg("config"))
      .def_property_readonly("config", &EmbeddedRun::config)
      // The run is long and touches no Python object: release the GIL.
      .def("run", &EmbeddedRun::run, py::call_guard<py::gil_scoped_release>());

  py::class_<SktModel>(m, "SktModel", "One SKT of a cell model.")
      .def_readonly("mean", &SktModel::mean)
      .def_readonly("covariance", &SktModel::covariance)
      .def_readonly("access_radius", &SktModel::access_radius)
      .def_property_readonly("station",
                             [](const SktModel& s) -> std::optional<std::string> {
                               if (!s.station) return std::nullopt;
                               return std::string(station_name(*s.station));
                             })
      .def_readonly("weight", &SktModel::weight)
      .def("__repr__", [](const SktModel& s) {
        // The mean and the standard deviations [m]; the covariance itself is an attribute.
        const Eigen::Vector3d sd = s.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
        std::ostringstream os;
        os.precision(3);
        os << std::fixed << "SktModel(station="
           << (s.station ? "'" + std::string(station_name(*s.station)) + "'" : "None")
           << ", mean=[" << s.mean.x() << ", " << s.mean.y() << ", " << s.mean.z()
           << "] m, sd=[" << sd.x() << ", " << sd.y() << ", " << sd.z()
           << "] m, access_radius=" << s.access_radius << ", weight=" << s.weight << ")";
        return os.str();
      });

  py::class_<CellModel>(m, "CellModel", "cell_model.json as the C++ runtime reads it.")
      .def_readonly("schema_version", &CellModel::schema_version)
      .def_readonly("hrc_version", &CellModel::hrc_version)
      .def_readonly("skts", &CellModel::skts)
      .def_property_readonly("hysteresis", [](const CellModel& c) { return c.tracker.hysteresis; })
      .def_property_readonly("min_dwell_s",
                             [](const CellModel& c) { return c.tracker.min_dwell_s; })
      .def_property_readonly("max_gap_s", [](const CellModel& c) { return c.tracker.max_gap_s; })
      .def_readonly("work_time_edges", &CellModel::work_time_edges)
      .def_readonly("markov_num_classes", &CellModel::markov_num_classes)
      .def_readonly("markov_smoothing", &CellModel::markov_smoothing)
      .def_readonly("markov_counts", &CellModel::markov_counts)
      .def_property_readonly("num_skts", &CellModel::num_skts)
      .def("count", &CellModel::count, py::arg("prev"), py::arg("cur"), py::arg("cls"),
           py::arg("next"))
      .def("__repr__", &CellModel::to_string);

  m.attr("CELL_MODEL_SCHEMA_VERSION") = kSchemaVersion;
  // The bus's channel names (cpp/bus/bus.h), the one list Python reads them from.
  m.attr("CHANNEL_SKELETON") = kChannelSkeleton;
  m.attr("CHANNEL_ACCESS") = kChannelAccess;
  m.attr("CHANNEL_TASK_ESTIMATE") = kChannelTaskEstimate;
  m.attr("CHANNEL_DECISION") = kChannelDecision;
  m.attr("CHANNEL_ROBOT_CMD") = kChannelRobotCmd;
  m.attr("CHANNEL_ROBOT_STATE") = kChannelRobotState;
  m.attr("CHANNEL_CELL") = kChannelCell;
  m.attr("CHANNEL_FEEDBACK") = kChannelFeedback;
  m.attr("CHANNEL_SIM_CLOCK") = kChannelSimClock;
  m.attr("CHANNEL_SIM_ACK") = kChannelSimAck;
  m.def("load_cell_model", &load_cell_model, py::arg("dir"),
        "Read DIR/cell_model.json; ModelError names a bad field.");
  m.def("parse_cell_model", &parse_cell_model, py::arg("json_text"));
  m.def("summary_json", &summary_json, py::arg("summary"),
        "TaskSummary -> the JSON text hrc_runtime --summary writes.");
  m.def("component_names", &component_names, "Components hrc_runtime --component accepts.");
  m.def(
      "access_accuracy",
      [](const std::vector<std::tuple<std::string, double, double>>& truth,
         const std::vector<std::tuple<int, double, double>>& recognized,
         const std::vector<std::optional<std::string>>& skt_station) {
        auto station = [](const std::string& name) {
          for (int s = 0; s < kNumStations; ++s) {
            if (name == station_name(static_cast<Station>(s))) return static_cast<Station>(s);
          }
          throw InputError("unknown station '" + name + "': use WS1, WS2, WS3, WS4 or Storage");
        };
        auto us = [](double t) { return static_cast<int64_t>(std::llround(t * 1e6)); };
        std::vector<sim::WorkInterval> visits;
        for (const auto& [name, a, b] : truth) {
          sim::WorkInterval v;
          v.station = station(name);
          v.start_utime = us(a);
          v.end_utime = us(b);
          visits.push_back(v);
        }
        std::vector<skt::AccessInterval> log;
        for (const auto& [k, a, b] : recognized) log.push_back({k, us(a), us(b)});
        std::vector<std::optional<Station>> stations;
        for (const auto& n : skt_station) {
          stations.push_back(n ? std::optional<Station>(station(*n)) : std::nullopt);
        }
        return access_accuracy(visits, log, stations);
      },
      py::arg("truth"), py::arg("recognized"), py::arg("skt_station"),
      "The one access-accuracy rule (paper 000 §VI): truth (station, start_s, end_s), "
      "recognized (skt, start_s, end_s), the station of each SKT (None for none).");
}

}  // namespace hrc::py_bindings
