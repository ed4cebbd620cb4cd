// hrc_cpp._core.space: re-planning cases 1-3 of paper 001 §IV.B on the Bullet SCARA arm.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>

#include "common/error.h"
#include "robot/kinematics.h"
#include "robot/task_executor.h"
#include "planning/detour.h"
#include "space/replan.h"

namespace py = pybind11;

namespace hrc::py_bindings {

namespace {

using space::ReplanScene;
using space::ReplanTable;

py::array_t<bool> bool_array(const std::vector<bool>& v) {
  py::array_t<bool> out(static_cast<py::ssize_t>(v.size()));
  auto w = out.mutable_unchecked<1>();
  for (size_t i = 0; i < v.size(); ++i) w(i) = v[i];
  return out;
}

py::array_t<double> rows3(const std::vector<Eigen::Vector3d>& v) {
  py::array_t<double> out({static_cast<py::ssize_t>(v.size()), py::ssize_t{3}});
  auto w = out.mutable_unchecked<2>();
  for (size_t i = 0; i < v.size(); ++i)
    for (int k = 0; k < 3; ++k) w(i, k) = v[i](k);
  return out;
}

py::array_t<int64_t> ints(const std::vector<int>& v) {
  py::array_t<int64_t> out(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

}  // namespace

void init_space(py::module_ m) {
  py::class_<space::SceneBox>(m, "SceneBox", "A static box of a scene (arm-plane height).")
      .def_readonly("center", &space::SceneBox::center)
      .def_readonly("half_extents", &space::SceneBox::half_extents)
      .def_readonly("yaw", &space::SceneBox::yaw)
      .def_readonly("role", &space::SceneBox::role);

  py::class_<ReplanScene>(m, "ReplanScene", "One re-planning case: lattice, bodies, component.")
      .def_readonly("case_number", &ReplanScene::case_number)
      .def_readonly("shape", &ReplanScene::shape)
      .def_readonly("center", &ReplanScene::center)
      .def_readonly("spacing", &ReplanScene::spacing)
      .def_readonly("boxes", &ReplanScene::boxes)
      .def_property_readonly(
          "component_half_extents",
          [](const ReplanScene& s) { return Eigen::Vector3d(s.component.half_extents); })
      .def_property_readonly(
          "component_offset", [](const ReplanScene& s) { return Eigen::Vector3d(s.component.offset); })
      .def_readonly("true_node", &ReplanScene::true_node)
      .def_readonly("measured_node", &ReplanScene::measured_node)
      .def_readonly("start_cell", &ReplanScene::start_cell)
      .def_readonly("goal_reward", &ReplanScene::goal_reward)
      .def_property_readonly("num_states", &ReplanScene::num_states)
      .def("pose", &ReplanScene::pose, py::arg("cell"))
      .def("__repr__", &ReplanScene::to_string);
  m.def("make_scene", &space::make_scene, py::arg("case_number"), py::arg("seed") = 0,
        py::arg("measurement_error_m") = 0.002,
        "The paper's re-planning case 1, 2 or 3 (paper 001 §IV.B).");

  py::class_<ReplanTable>(m, "ReplanTable", "Per-state table of a scene, built with Bullet.")
      .def_readonly("shape", &ReplanTable::shape)
      .def_property_readonly("blocked", [](const ReplanTable& t) { return bool_array(t.blocked); })
      .def_property_readonly("unreachable",
                             [](const ReplanTable& t) { return bool_array(t.unreachable); })
      .def_property_readonly("goal", [](const ReplanTable& t) { return bool_array(t.goal); })
      .def_property_readonly(
          "blocked_moves",
          [](const ReplanTable& t) {
            py::array_t<bool> a = bool_array(t.blocked_moves);
            return a.reshape({static_cast<py::ssize_t>(t.blocked.size()), py::ssize_t{6}});
          },
          "(states, 6): the straight move to that neighbour passes through a body.")
      .def_property_readonly("pose", [](const ReplanTable& t) { return rows3(t.pose); })
      .def_property_readonly("joints", [](const ReplanTable& t) { return rows3(t.joints); })
      .def_readonly("seconds", &ReplanTable::seconds);
  m.def("build_table", &space::build_table, py::arg("scene"),
        py::arg("arm") = robot::ScaraParams{}, py::call_guard<py::gil_scoped_release>(),
        "Blocked / goal per lattice state from Bullet contact tests, computed once.");

  py::class_<space::ReplanResult>(m, "ReplanResult")
      .def_readonly("scene", &space::ReplanResult::scene)
      .def_readonly("table", &space::ReplanResult::table)
      .def_readonly("run", &space::ReplanResult::run)
      .def_readonly("q", &space::ReplanResult::q)
      .def_property_readonly("path", [](const space::ReplanResult& r) { return ints(r.path); })
      .def("__repr__", [](const space::ReplanResult& r) {
        return "ReplanResult(case=" + std::to_string(r.scene.case_number) +
               ", states=" + std::to_string(r.scene.num_states()) +
               ", path_cells=" + std::to_string(r.path.size()) + ", run=" + r.run.to_string() +
               ")";
      });
  m.def(
      "run_replan",
      [](const ReplanScene& scene, const learning::QLearningParams& q_params,
         const learning::EpisodeRunnerParams& runner, uint64_t seed,
         const std::optional<std::function<void(const learning::LearningRun&)>>& progress) {
        learning::ProgressCallback cb;
        if (progress) {
          cb = [&progress](const learning::LearningRun& r) {
            py::gil_scoped_acquire gil;
            (*progress)(r);
          };
        }
        py::gil_scoped_release release;
        return space::run_replan(scene, q_params, runner, seed, cb);
      },
      py::arg("scene"), py::arg("q_params") = learning::QLearningParams{},
      py::arg("runner") = learning::EpisodeRunnerParams{}, py::arg("seed") = 0,
      py::arg("progress") = py::none(),
      "Build the scene's table and learn it by Q-learning (paper 001 §IV.A eq. (1)).");

  py::class_<space::Execution>(m, "Execution", "The learned motion executed by the arm.")
      .def_property_readonly("utime",
                             [](const space::Execution& e) {
                               py::array_t<int64_t> out(e.samples.size());
                               for (size_t i = 0; i < e.samples.size(); ++i)
                                 out.mutable_data()[i] = e.samples[i].utime;
                               return out;
                             })
      .def_property_readonly("waypoint",
                             [](const space::Execution& e) {
                               std::vector<int> w;
                               for (const auto& s : e.samples) w.push_back(s.waypoint);
                               return ints(w);
                             })
      .def(
          "series",
          [](const space::Execution& e, const std::string& name) {
            std::vector<Eigen::Vector3d> v;
            for (const auto& s : e.samples) {
              if (name == "q") v.push_back(s.q);
              else if (name == "qd") v.push_back(s.qd);
              else if (name == "tau") v.push_back(s.tau);
              else if (name == "y") v.push_back(s.y);
              else if (name == "y_ref") v.push_back(s.y_ref);
              else if (name == "wrench") v.push_back(s.wrench);
              else
                throw InputError("no series '" + name +
                                 "': use q, qd, tau, y, y_ref or wrench");
            }
            return rows3(v);
          },
          py::arg("name"), "One (samples, 3) series: q, qd, tau, y, y_ref or wrench.")
      .def_readonly("final_pose_error", &space::Execution::final_pose_error)
      .def_readonly("in_notch", &space::Execution::in_notch);
  m.def(
      "execute_path",
      [](const ReplanScene& scene, const ReplanTable& table, const std::vector<int>& path,
         double seconds_per_step, double sample_period_s) {
        return space::execute_path(scene, table, path, robot::ScaraParams{}, seconds_per_step,
                                   sample_period_s);
      },
      py::arg("scene"), py::arg("table"), py::arg("path"), py::arg("seconds_per_step") = 0.25,
      py::arg("sample_period_s") = 0.01, py::call_guard<py::gil_scoped_release>(),
      "Drive the Bullet arm along a lattice path with the eq. (2) controller.");

  m.def(
      "arm_points",
      [](const Eigen::Vector3d& q) {
        const auto pts = robot::joint_points(robot::ScaraParams{}, q);
        return rows3(std::vector<Eigen::Vector3d>(pts.begin(), pts.end()));
      },
      py::arg("q"), "Base, elbow, wrist and tool points (4, 3) [m] of the arm at q [rad].");

  py::class_<space::PaperRow>(m, "PaperRow")
      .def_readonly("states", &space::PaperRow::states)
      .def_readonly("steps", &space::PaperRow::steps)
      .def_readonly("episodes", &space::PaperRow::episodes)
      .def_readonly("seconds", &space::PaperRow::seconds);
  m.def("paper_table1", &space::paper_table1, py::arg("case_number"),
        "Paper 001 Table 1 (Pentium II 266 MHz) for case 1, 2 or 3.");

  py::class_<planning::DetourParams>(
      m, "DetourParams", "Lattice and learning budget of a detour in the cell (paper 001 §IV).")
      .def(py::init<>())
      .def_readwrite("spacing_m", &planning::DetourParams::spacing_m, "x, y spacing [m]")
      .def_readwrite("spacing_rad", &planning::DetourParams::spacing_rad, "θ spacing [rad]")
      .def_readwrite("theta_cells", &planning::DetourParams::theta_cells, "odd")
      .def_readwrite("margin_m", &planning::DetourParams::margin_m, "[m]")
      .def_readwrite("clearance_m", &planning::DetourParams::clearance_m, "[m]")
      .def_readwrite("max_states", &planning::DetourParams::max_states)
      .def_readwrite("goal_reward", &planning::DetourParams::goal_reward)
      .def_readwrite("q", &planning::DetourParams::q)
      .def_readwrite("runner", &planning::DetourParams::runner)
      .def_readwrite("seed", &planning::DetourParams::seed)
      .def("validate", &planning::DetourParams::validate)
      .def("__repr__", &planning::DetourParams::to_string);
  m.def(
      "set_detour_planner",
      [](robot::RobotTaskExecutor& executor, const planning::DetourParams& params) {
        executor.set_detour_planner(planning::detour_planner(params));
      },
      py::arg("executor"), py::arg("params") = planning::DetourParams{},
      "Makes a blocked motion of `executor` re-plan around the obstacle (planning::plan_detour) "
      "before its task fails.");
}

}  // namespace hrc::py_bindings
