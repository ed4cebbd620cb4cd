// hrc_cpp._core.sim: simulated worker, cell inventory, worker profiles and the skilled
// operator (paper 000 §VI.A, §VI.B). Stations and robot tasks cross as ints (the numbers
// of common/cell.h), so no enum is registered twice across submodules.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/typing.h>

#include <cmath>
#include <cstdint>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "common/cell.h"
#include "common/error.h"
#include "sim/inventory.h"
#include "sim/oracle.h"
#include "sim/profile.h"
#include "sim/skeleton.h"
#include "sim/worker.h"

namespace py = pybind11;

namespace hrc::py_bindings {
namespace {

using sim::CellState;
using sim::Feedback;
using sim::Inventory;
using sim::InventoryParams;
using sim::Lognormal;
using sim::Oracle;
using sim::Phase;
using sim::SimulatedWorker;
using sim::WorkerProfile;
using sim::WorkerTruth;
using sim::WorkInterval;

Station station_from_int(int s) {
  if (s < 0 || s >= kNumStations) {
    throw InputError("invalid station " + std::to_string(s) +
                     ": use 0 (WS1), 1 (WS2), 2 (WS3), 3 (WS4) or 4 (Storage)");
  }
  return static_cast<Station>(s);
}

std::optional<int> opt_station(const std::optional<Station>& s) {
  return s ? std::optional<int>(static_cast<int>(*s)) : std::nullopt;
}

std::vector<int> task_numbers(const std::vector<Task>& tasks) {
  std::vector<int> out;
  for (Task t : tasks) out.push_back(static_cast<int>(t));
  return out;
}

/// A profile from a dict of key -> value (numbers or strings), as parse_profile() takes.
WorkerProfile profile_from_dict(const py::typing::Dict<py::str, py::object>& d) {
  std::map<std::string, std::string> kv;
  for (const auto& item : d) {
    const std::string key = py::str(item.first);
    if (py::isinstance<py::float_>(item.second)) {
      std::ostringstream os;
      os.precision(17);
      os << item.second.cast<double>();
      kv[key] = os.str();
    } else {
      kv[key] = py::str(item.second);
    }
  }
  return sim::parse_profile(kv);
}

py::typing::Tuple<py::array_t<double>, py::array_t<float>> frame_arrays(
    const sim::SkeletonFrame& f) {
  py::array_t<double> pos({kNumSkeletonJoints, 3});
  py::array_t<float> conf(kNumSkeletonJoints);
  std::copy(f.position.data(), f.position.data() + f.position.size(), pos.mutable_data());
  std::copy(f.confidence.data(), f.confidence.data() + f.confidence.size(),
            conf.mutable_data());
  return py::make_tuple(pos, conf);
}

}  // namespace

void init_sim(py::module_ m) {
  m.attr("NUM_JOINTS") = kNumSkeletonJoints;
  m.attr("RIGHT_WRIST") = kRightWristIndex;
  m.attr("RIGHT_ELBOW") = kRightElbowIndex;
  m.attr("RIGHT_SHOULDER") = kRightShoulderIndex;
  {
    py::list names;
    for (int j = 0; j < kNumSkeletonJoints; ++j) names.append(sim::joint_name(j));
    m.attr("JOINT_NAMES") = names;
    py::list bones;
    for (const auto& b : sim::skeleton_bones()) bones.append(py::make_tuple(b[0], b[1]));
    m.attr("BONES") = bones;
  }

  py::class_<Lognormal>(m, "Lognormal", "Lognormal distribution: median and sd of ln(x).")
      .def(py::init<>())
      .def(py::init([](double median, double spread) { return Lognormal{median, spread}; }),
           py::arg("median"), py::arg("spread"))
      .def_readwrite("median", &Lognormal::median, "Median (unit of the field) [s] or [-].")
      .def_readwrite("spread", &Lognormal::spread, "Standard deviation of ln(x) [-].")
      .def("__repr__", [](const Lognormal& l) {
        std::ostringstream os;
        os << "Lognormal(median=" << l.median << ", spread=" << l.spread << ")";
        return os.str();
      });

  py::class_<WorkerProfile> wp(m, "WorkerProfile",
                               "How a simulated worker behaves (paper 000 §VI.A, §VI.B).");
  wp.def(py::init<>())
      .def_readwrite("name", &WorkerProfile::name)
      .def_readwrite("hand_speed", &WorkerProfile::hand_speed, "Mean reach speed [m/s].")
      .def_readwrite("reach_time_min", &WorkerProfile::reach_time_min, "[s]")
      .def_readwrite("reach_jitter", &WorkerProfile::reach_jitter, "sd of ln(duration) [-]")
      .def_readwrite("lift_height", &WorkerProfile::lift_height, "[m]")
      .def_readwrite("tremor", &WorkerProfile::tremor, "[m]")
      .def_readwrite("dwell_ws1", &WorkerProfile::dwell_ws1, "Collecting at WS1 [s].")
      .def_readwrite("dwell_ws2_small", &WorkerProfile::dwell_ws2_small,
                     "Assembling 7 blocks [s].")
      .def_readwrite("dwell_ws2_large", &WorkerProfile::dwell_ws2_large,
                     "Assembling 13 blocks [s].")
      .def_readwrite("dwell_place", &WorkerProfile::dwell_place, "Placing at WS3/WS4 [s].")
      .def_readwrite("wrist_noise", &WorkerProfile::wrist_noise, "Camera noise sd [m].")
      .def_readwrite("dropout_rate", &WorkerProfile::dropout_rate, "[-]")
      .def_readwrite("station_offset", &WorkerProfile::station_offset, "[m]")
      .def_readwrite("visit_scatter", &WorkerProfile::visit_scatter, "[m]")
      .def_readwrite("demo_tasks", &WorkerProfile::demo_tasks)
      .def_readwrite("drift_per_task", &WorkerProfile::drift_per_task, "[m]")
      .def_readwrite("drift_max", &WorkerProfile::drift_max, "[m]")
      .def_readwrite("scatter_after_demo", &WorkerProfile::scatter_after_demo, "[-]")
      .def_readwrite("error_rate", &WorkerProfile::error_rate, "[-]")
      .def_readwrite("error_dwell_fraction", &WorkerProfile::error_dwell_fraction, "[-]")
      .def_readwrite("error_leave_distance", &WorkerProfile::error_leave_distance, "[m]")
      .def_readwrite("pass_over_prob", &WorkerProfile::pass_over_prob, "[-]")
      .def_readwrite("pass_over_radius", &WorkerProfile::pass_over_radius, "[m]")
      .def_readwrite("pass_over_linger", &WorkerProfile::pass_over_linger, "[s]")
      .def_readwrite("neighbour_rest_prob", &WorkerProfile::neighbour_rest_prob, "[-]")
      .def_readwrite("neighbour_rest", &WorkerProfile::neighbour_rest, "[s]")
      .def_readwrite("notice_prob", &WorkerProfile::notice_prob, "[-]")
      .def_readwrite("notice_delay", &WorkerProfile::notice_delay, "[s]")
      .def_readwrite("wait_patience_s", &WorkerProfile::wait_patience_s, "[s]")
      .def_readwrite("idle_patience_s", &WorkerProfile::idle_patience_s, "[s]")
      .def_readwrite("mistype_prob", &WorkerProfile::mistype_prob, "[-]")
      .def_readwrite("revise_prob", &WorkerProfile::revise_prob, "[-]")
      .def_readwrite("revise_delay", &WorkerProfile::revise_delay, "[s]")
      .def_readwrite("answer_prob", &WorkerProfile::answer_prob, "[-]")
      .def("validate", &WorkerProfile::validate)
      .def("to_map", &WorkerProfile::to_map,
           "Numeric fields by key, as parse_profile() takes them.")
      .def("to_dict", &WorkerProfile::to_map, "Same as to_map().")
      .def_static("from_dict", &profile_from_dict, py::arg("kv"),
                  "A profile from {key: value}; key 'base' names the shipped profile.")
      .def("__repr__", &WorkerProfile::to_string);

  m.def("profiles", &sim::profiles, "The shipped profiles by name.");
  m.def("profile", &sim::profile, py::arg("name"), "The shipped profile `name`.");
  m.def("parse_profile", &profile_from_dict, py::arg("kv"),
        "A profile from {key: value}; raises InputError / ModelError naming the key.");

  py::class_<InventoryParams>(m, "InventoryParams",
                              "Stock, capacities and goal of one task (§VI.A).")
      .def(py::init<>())
      .def_readwrite("small_size", &InventoryParams::small_size)
      .def_readwrite("large_size", &InventoryParams::large_size)
      .def_readwrite("small_count", &InventoryParams::small_count)
      .def_readwrite("large_count", &InventoryParams::large_count)
      .def_readwrite("initial_blocks", &InventoryParams::initial_blocks)
      .def_readwrite("initial_containers", &InventoryParams::initial_containers)
      .def_readwrite("block_capacity", &InventoryParams::block_capacity)
      .def_readwrite("container_capacity", &InventoryParams::container_capacity)
      .def_readwrite("refill_size", &InventoryParams::refill_size)
      .def_readwrite("container_supply", &InventoryParams::container_supply)
      .def_readwrite("product_capacity", &InventoryParams::product_capacity)
      .def_readwrite("time_limit", &InventoryParams::time_limit, "[s]")
      .def("validate", &InventoryParams::validate)
      .def("__repr__", &InventoryParams::to_string);

  py::class_<CellState>(m, "CellState", "Fields of cell_state_t.")
      .def(py::init<>())
      .def_readwrite("utime", &CellState::utime, "[us]")
      .def_readwrite("blocks_ws1", &CellState::blocks_ws1)
      .def_readwrite("containers_ws1", &CellState::containers_ws1)
      .def_readwrite("products_ws3", &CellState::products_ws3)
      .def_readwrite("products_ws4", &CellState::products_ws4)
      .def_readwrite("stored", &CellState::stored)
      .def_readwrite("assemblies_made", &CellState::assemblies_made)
      .def_readwrite("assemblies_total", &CellState::assemblies_total)
      .def_readwrite("achievement_rate", &CellState::achievement_rate)
      .def_readwrite("finished", &CellState::finished)
      .def("__repr__", &CellState::to_string);

  m.def("achievement_rate", &sim::achievement_rate, py::arg("assemblies_made"),
        py::arg("stored"), py::arg("assemblies_total") = 4,
        "(made + stored) / (2 * total), paper 000 §VI.A.");

  py::class_<Inventory>(m, "Inventory",
                        "The cell inventory of one assembly task (paper 000 §VI.A).")
      .def(py::init<const InventoryParams&, int64_t>(), py::arg("params") = InventoryParams(),
           py::arg("start_utime") = 0)
      .def_property_readonly("params", &Inventory::params)
      .def_property_readonly("start_utime", &Inventory::start_utime)
      .def("state", &Inventory::state, py::arg("utime"))
      .def("timed_out", &Inventory::timed_out, py::arg("utime"))
      .def("complete", &Inventory::complete)
      .def(
          "possible",
          [](const Inventory& c, int task) { return c.possible(task_from_number(task)); },
          py::arg("task"))
      .def(
          "useful", [](const Inventory& c, int task) { return c.useful(task_from_number(task)); },
          py::arg("task"))
      .def("useful_tasks", [](const Inventory& c) { return task_numbers(c.useful_tasks()); })
      .def(
          "apply", [](Inventory& c, int task) { return c.apply(task_from_number(task)); },
          py::arg("task"), "Effect of robot task `task` when it completes; False if impossible.")
      .def("can_collect", &Inventory::can_collect, py::arg("size"))
      .def("collect", &Inventory::collect, py::arg("size"))
      .def("finish_assembly", &Inventory::finish_assembly, py::arg("size"))
      .def("can_place", &Inventory::can_place, py::arg("size"))
      .def("place", &Inventory::place, py::arg("size"))
      .def(
          "product_station",
          [](const Inventory& c, int size) { return static_cast<int>(c.product_station(size)); },
          py::arg("size"))
      .def_property_readonly("blocks_ws1", &Inventory::blocks_ws1)
      .def_property_readonly("containers_ws1", &Inventory::containers_ws1)
      .def(
          "products", [](const Inventory& c, int s) { return c.products(station_from_int(s)); },
          py::arg("station"))
      .def_property_readonly("stored", &Inventory::stored)
      .def_property_readonly("assemblies_made", &Inventory::assemblies_made)
      .def_property_readonly("storage_blocks", &Inventory::storage_blocks)
      .def_property_readonly("storage_containers", &Inventory::storage_containers)
      .def_property_readonly("blocks_still_needed", &Inventory::blocks_still_needed)
      .def_property_readonly("containers_still_needed", &Inventory::containers_still_needed)
      .def("__repr__",
           [](const Inventory& c) { return "Cell(" + c.state(c.start_utime()).to_string() + ")"; });

  py::enum_<Phase>(m, "Phase", "What the simulated worker is doing.")
      .value("IDLE", Phase::kIdle)
      .value("MOVING", Phase::kMoving)
      .value("WORKING", Phase::kWorking)
      .value("REDOING", Phase::kRedoing)
      .value("WAITING", Phase::kWaiting)
      .value("RESTING", Phase::kResting)
      .value("DONE", Phase::kDone);

  py::class_<WorkInterval>(m, "WorkInterval", "A true visit of a station (ground truth).")
      .def_property_readonly("station",
                             [](const WorkInterval& w) { return static_cast<int>(w.station); })
      .def_readonly("start_utime", &WorkInterval::start_utime, "[us]")
      .def_readonly("end_utime", &WorkInterval::end_utime, "[us]")
      .def_readonly("was_error", &WorkInterval::was_error)
      .def_readonly("assembly_size", &WorkInterval::assembly_size)
      .def("__repr__", [](const WorkInterval& w) {
        std::ostringstream os;
        os << "WorkInterval(station=" << station_name(w.station) << ", start_utime="
           << w.start_utime << ", end_utime=" << w.end_utime
           << ", was_error=" << (w.was_error ? "True" : "False")
           << ", assembly_size=" << w.assembly_size << ")";
        return os.str();
      });

  py::class_<Feedback>(m, "Feedback", "A task number the worker types (paper 000 §V.B).")
      .def_readonly("utime", &Feedback::utime, "[us]")
      .def_property_readonly("task", [](const Feedback& f) { return static_cast<int>(f.task); })
      .def("__repr__", [](const Feedback& f) {
        return "Feedback(utime=" + std::to_string(f.utime) +
               ", task=" + std::to_string(static_cast<int>(f.task)) + ")";
      });

  py::class_<WorkerTruth>(m, "WorkerTruth", "The worker's true state.")
      .def(py::init<>())
      .def_readwrite("utime", &WorkerTruth::utime, "[us]")
      .def_readwrite("phase", &WorkerTruth::phase)
      .def_property(
          "current_station", [](const WorkerTruth& w) { return opt_station(w.current_station); },
          [](WorkerTruth& w, std::optional<int> s) {
            w.current_station = s ? std::optional<Station>(station_from_int(*s)) : std::nullopt;
          })
      .def_property(
          "next_station", [](const WorkerTruth& w) { return opt_station(w.next_station); },
          [](WorkerTruth& w, std::optional<int> s) {
            w.next_station = s ? std::optional<Station>(station_from_int(*s)) : std::nullopt;
          })
      .def_property(
          "waiting_for", [](const WorkerTruth& w) { return static_cast<int>(w.waiting_for); },
          [](WorkerTruth& w, int t) { w.waiting_for = task_from_number(t); })
      .def_readwrite("assembly_index", &WorkerTruth::assembly_index)
      .def_readwrite("assembly_size", &WorkerTruth::assembly_size)
      .def_readwrite("products_placed", &WorkerTruth::products_placed)
      .def_readwrite("wrist", &WorkerTruth::wrist, "True right wrist [m].")
      .def("__repr__", [](const WorkerTruth& w) {
        std::ostringstream os;
        os << "WorkerTruth(utime=" << w.utime << ", phase=" << sim::phase_name(w.phase)
           << ", current_station="
           << (w.current_station ? station_name(*w.current_station) : "None")
           << ", next_station=" << (w.next_station ? station_name(*w.next_station) : "None")
           << ", waiting_for=" << task_name(w.waiting_for) << ")";
        return os.str();
      });

  py::class_<SimulatedWorker>(m, "SimulatedWorker",
                              "A simulated worker doing the assembly task; seeded.")
      .def(py::init([](const WorkerProfile& p, uint64_t seed) { return SimulatedWorker(p, seed); }),
           py::arg("profile"), py::arg("seed"))
      .def("begin_task", &SimulatedWorker::begin_task, py::arg("task_index"), py::arg("cell"),
           py::arg("start_utime"))
      .def("step", &SimulatedWorker::step, py::arg("dt"), py::arg("cell"),
           "Advance by dt [s], doing the worker's steps on `cell`.")
      .def_property_readonly("rest_position", &SimulatedWorker::rest_position,
                             "Where the wrist waits between reaches [m], shape (3,).")
      .def(
          "record",
          [](SimulatedWorker& w, Inventory& cell, int frames, double dt) {
            if (frames < 0) throw InputError("record: frames must be >= 0");
            py::array_t<int64_t> ut(frames);
            py::array_t<double> pos({frames, kNumSkeletonJoints, 3});
            py::array_t<float> conf({frames, kNumSkeletonJoints});
            int64_t* u = ut.mutable_data();
            double* p = pos.mutable_data();
            float* c = conf.mutable_data();
            {
              py::gil_scoped_release release;
              for (int i = 0; i < frames; ++i) {
                w.step(dt, cell);
                const sim::SkeletonFrame f = w.skeleton(w.utime());
                u[i] = f.utime;
                std::copy(f.position.data(), f.position.data() + f.position.size(),
                          p + static_cast<ptrdiff_t>(i) * f.position.size());
                std::copy(f.confidence.data(), f.confidence.data() + f.confidence.size(),
                          c + static_cast<ptrdiff_t>(i) * f.confidence.size());
              }
            }
            return py::make_tuple(ut, pos, conf);
          },
          py::arg("cell"), py::arg("frames"), py::arg("dt") = 1.0 / 30.0,
          "Step `frames` times by dt [s]; returns (utime (N,), position (N, 18, 3) [m], "
          "confidence (N, 18)). No robot acts meanwhile.")
      .def_property_readonly("utime", &SimulatedWorker::utime, "[us]")
      .def(
          "skeleton",
          [](const SimulatedWorker& w, int64_t utime) { return frame_arrays(w.skeleton(utime)); },
          py::arg("utime"), "(position (18, 3) [m], confidence (18,)) stamped utime [us].")
      .def_property_readonly("wrist", &SimulatedWorker::wrist, "True right wrist [m].")
      .def("truth", &SimulatedWorker::truth)
      .def_property_readonly("work_log", &SimulatedWorker::work_log)
      .def("done", &SimulatedWorker::done)
      .def_property_readonly("assembly_order", &SimulatedWorker::assembly_order)
      .def(
          "notice",
          [](SimulatedWorker& w, int64_t decision_utime, int robot_task, int right_task) {
            return w.notice(decision_utime, task_from_number(robot_task),
                            task_from_number(right_task));
          },
          py::arg("decision_utime"), py::arg("robot_task"), py::arg("right_task"),
          "Feedback if the worker notices a wrong robot task, else None.")
      .def(
          "work_position",
          [](const SimulatedWorker& w, int s) {
            return Eigen::Vector3d(w.work_position(station_from_int(s)));
          },
          py::arg("station"), "This task's work position of `station` [m].")
      .def_property_readonly("profile", &SimulatedWorker::profile);

  py::class_<Oracle>(m, "Oracle", "The skilled operator of paper 000 §VI.B step (1).")
      .def(py::init<>())
      .def(
          "decide",
          [](const Oracle& o, const Inventory& c, const WorkerTruth& w) {
            return static_cast<int>(o.decide(c, w));
          },
          py::arg("cell"), py::arg("worker"), "The robot task to run now (0 = wait).")
      .def(
          "allowed",
          [](const Oracle& o, const Inventory& c, const WorkerTruth& w) {
            return task_numbers(o.allowed(c, w));
          },
          py::arg("cell"), py::arg("worker"))
      .def(
          "acceptable",
          [](const Oracle& o, int task, const Inventory& c, const WorkerTruth& w) {
            return o.acceptable(task_from_number(task), c, w);
          },
          py::arg("robot_task"), py::arg("cell"), py::arg("worker"));

  m.def(
      "pose_body",
      [](const Eigen::Vector3d& wrist) {
        return Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>(
            sim::pose_body(sim::BodyModel(), wrist));
      },
      py::arg("wrist"), "The default body posed around a right-wrist position: (18, 3) [m].");
}

}  // namespace hrc::py_bindings
