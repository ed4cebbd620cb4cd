// hrc_cpp._core.space (cognitive part): the peg-into-corner task of paper 001 §V, its
// state representations, the C++ learning loop, greedy rollouts and experience; the
// free-flying truss assembly of §II–III.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/typing.h>

#include "common/error.h"
#include "space/cognitive_env.h"
#include "space/cognitive_learning.h"
#include "space/cognitive_state.h"
#include "space/truss_robot.h"

namespace py = pybind11;

namespace hrc::py_bindings {

namespace {

using space::CognitiveLearningParams;
using space::CognitiveLearningResult;
using space::PegInCorner;
using space::PegInCornerParams;
using space::Rollout;
using space::StateEncoder;

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// The robot states of a trace as a dict of arrays (utime (N,), q, qd, tau, y, y_ref,
/// wrench (N, 3)).
py::typing::Dict<py::str, py::object> trace_arrays(const std::vector<robot::RobotState>& trace) {
  const Eigen::Index n = static_cast<Eigen::Index>(trace.size());
  Eigen::Matrix<int64_t, Eigen::Dynamic, 1> utime(n);
  RowMatrix q(n, 3), qd(n, 3), tau(n, 3), y(n, 3), y_ref(n, 3), wrench(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    const robot::RobotState& s = trace[i];
    utime(i) = s.utime;
    q.row(i) = s.q.transpose();
    qd.row(i) = s.qd.transpose();
    tau.row(i) = s.tau.transpose();
    y.row(i) = s.y.transpose();
    y_ref.row(i) = s.y_ref.transpose();
    wrench.row(i) = s.wrench.transpose();
  }
  py::typing::Dict<py::str, py::object> d;
  d["utime"] = utime;
  d["q"] = q;
  d["qd"] = qd;
  d["tau"] = tau;
  d["y"] = y;
  d["y_ref"] = y_ref;
  d["wrench"] = wrench;
  return d;
}

}  // namespace

void init_space_cognitive(py::module_ m) {
  py::class_<PegInCornerParams>(m, "PegInCornerParams",
                                "Peg into corner (paper 001 §V.B): geometry, steps, goal.")
      .def(py::init<>())
      .def_readwrite("arm", &PegInCornerParams::arm)
      .def_readwrite("gains", &PegInCornerParams::gains)
      .def_readwrite("corner_offset", &PegInCornerParams::corner_offset, "[m]")
      .def_readwrite("wall_thickness_m", &PegInCornerParams::wall_thickness_m)
      .def_readwrite("wall_length_m", &PegInCornerParams::wall_length_m)
      .def_readwrite("step_xy_m", &PegInCornerParams::step_xy_m)
      .def_readwrite("step_alpha_rad", &PegInCornerParams::step_alpha_rad)
      .def_readwrite("target_alpha_rad", &PegInCornerParams::target_alpha_rad)
      .def_readwrite("target_force_n", &PegInCornerParams::target_force_n)
      .def_readwrite("velocity_tol_mps", &PegInCornerParams::velocity_tol_mps)
      .def_readwrite("angular_velocity_tol_rps", &PegInCornerParams::angular_velocity_tol_rps)
      .def_readwrite("alpha_tol_rad", &PegInCornerParams::alpha_tol_rad)
      .def_readwrite("force_tol_n", &PegInCornerParams::force_tol_n)
      .def_readwrite("moment_tol_nm", &PegInCornerParams::moment_tol_nm)
      .def_readwrite("free_cells", &PegInCornerParams::free_cells)
      .def_readwrite("press_cells", &PegInCornerParams::press_cells)
      .def_readwrite("alpha_cells", &PegInCornerParams::alpha_cells)
      .def_readwrite("settled_sampling_s", &PegInCornerParams::settled_sampling_s)
      .def_readwrite("full_sampling_s", &PegInCornerParams::full_sampling_s)
      .def("validate", &PegInCornerParams::validate)
      .def("__repr__", &PegInCornerParams::to_string);

  py::class_<PegInCorner>(m, "PegInCorner",
                          "The SCARA arm pressing a component into a corner (Bullet).")
      .def(py::init<const PegInCornerParams&>(),
           py::arg_v("params", PegInCornerParams{}, "PegInCornerParams()"))
      .def_property_readonly("params", &PegInCorner::params)
      .def_property_readonly("contact_pose", &PegInCorner::contact_pose)
      .def_property_readonly("corner", &PegInCorner::corner)
      .def_property_readonly("cell", &PegInCorner::cell)
      .def_property_readonly("start_cells", &PegInCorner::start_cells)
      .def_property_readonly("goal_cell", &PegInCorner::goal_cell)
      .def("cell_reference", &PegInCorner::cell_reference, py::arg("cell"))
      .def("action_increment", &PegInCorner::action_increment, py::arg("action"))
      .def("reset", &PegInCorner::reset, py::arg("cell"))
      .def(
          "step",
          [](PegInCorner& env, int action, double sampling_s) {
            return Eigen::VectorXd(env.step(action, sampling_s));
          },
          py::arg("action"), py::arg("sampling_s"), py::call_guard<py::gil_scoped_release>(),
          "Applies action (delta y_r), runs controller (2) for sampling_s [s]; returns (1).")
      .def("observe", [](const PegInCorner& env) { return Eigen::VectorXd(env.observe()); })
      .def(
          "at_goal",
          [](const PegInCorner& env, const Eigen::Matrix<double, 9, 1>& s) {
            return env.at_goal(s);
          },
          py::arg("state"))
      .def("wall_gaps", &PegInCorner::wall_gaps, py::arg("y"))
      .def("time_s", [](const PegInCorner& env) { return env.world().time_s(); })
      .def("__repr__", [](const PegInCorner& env) {
        return "PegInCorner(" + env.params().to_string() + ")";
      });

  py::class_<StateEncoder>(m, "StateEncoder", "A state representation for learning.")
      .def_static("from_variables", &StateEncoder::from_variables, py::arg("env"),
                  py::arg("variables"), py::arg("sampling_s"), py::arg("name"))
      .def_static("full", &StateEncoder::full, py::arg("env"))
      .def_static("reduced", &StateEncoder::reduced, py::arg("env"))
      .def_static("categorized", &StateEncoder::categorized, py::arg("env"))
      .def(
          "encode",
          [](const StateEncoder& e, const Eigen::Matrix<double, 9, 1>& s) { return e.encode(s); },
          py::arg("state"))
      .def(
          "subspace",
          [](const StateEncoder& e, const Eigen::Matrix<double, 9, 1>& s) {
            return e.subspace(s);
          },
          py::arg("state"), "Contact subspace SS1..SS9 (1..9) of a state (1).")
      .def_property_readonly("num_states", &StateEncoder::num_states)
      .def_property_readonly("sampling_s", &StateEncoder::sampling_s)
      .def_property_readonly("name", &StateEncoder::name)
      .def_property_readonly("variables", &StateEncoder::variables)
      .def("__repr__", [](const StateEncoder& e) {
        return "StateEncoder('" + e.name() + "', " + std::to_string(e.num_states()) +
               " states, sampling " + std::to_string(e.sampling_s()) + " s)";
      });

  py::class_<CognitiveLearningParams>(m, "CognitiveLearningParams")
      .def(py::init<>())
      .def_readwrite("q", &CognitiveLearningParams::q)
      .def_readwrite("reward", &CognitiveLearningParams::reward)
      .def_readwrite("max_steps_per_episode", &CognitiveLearningParams::max_steps_per_episode)
      .def_readwrite("check_every", &CognitiveLearningParams::check_every)
      .def_readwrite("check_max_steps", &CognitiveLearningParams::check_max_steps)
      .def_readwrite("max_episodes", &CognitiveLearningParams::max_episodes)
      .def_readwrite("max_seconds", &CognitiveLearningParams::max_seconds)
      .def_readwrite("seed", &CognitiveLearningParams::seed)
      .def("validate", &CognitiveLearningParams::validate)
      .def("__repr__", &CognitiveLearningParams::to_string);

  py::class_<CognitiveLearningResult>(m, "CognitiveLearningResult")
      .def_readonly("representation", &CognitiveLearningResult::representation)
      .def_readonly("num_states", &CognitiveLearningResult::num_states)
      .def_readonly("visited_states", &CognitiveLearningResult::visited_states)
      .def_readonly("converged", &CognitiveLearningResult::converged)
      .def_readonly("episodes", &CognitiveLearningResult::episodes)
      .def_readonly("steps", &CognitiveLearningResult::steps)
      .def_readonly("seconds", &CognitiveLearningResult::seconds)
      .def_readonly("cpu_seconds", &CognitiveLearningResult::cpu_seconds)
      .def_readonly("simulated_s", &CognitiveLearningResult::simulated_s)
      .def_readonly("check_steps", &CognitiveLearningResult::check_steps)
      .def_readonly("q", &CognitiveLearningResult::q)
      .def_readonly("subspace_transitions", &CognitiveLearningResult::subspace_transitions)
      .def_readonly("stop_reason", &CognitiveLearningResult::stop_reason)
      .def("__repr__", [](const CognitiveLearningResult& r) {
        return "CognitiveLearningResult(representation='" + r.representation +
               "', num_states=" + std::to_string(r.num_states) +
               ", converged=" + (r.converged ? "True" : "False") +
               ", episodes=" + std::to_string(r.episodes) + ", steps=" + std::to_string(r.steps) +
               ", seconds=" + std::to_string(r.seconds) + ", stop_reason='" + r.stop_reason +
               "')";
      });

  m.def("learn_peg_in_corner", &space::learn_peg_in_corner, py::arg("env"), py::arg("encoder"),
        py::arg("params"), py::call_guard<py::gil_scoped_release>(),
        "Q-learning episodes in C++ until the greedy policy reaches the goal from every "
        "start cell or the budget ends (paper 001 §V).");

  m.def(
      "greedy_rollout",
      [](PegInCorner& env, const StateEncoder& encoder, const Eigen::MatrixXd& q,
         const Eigen::Vector3i& start, int max_steps, bool record_trace) {
        Rollout r;
        {
          py::gil_scoped_release release;
          r = space::greedy_rollout(env, encoder, q, start, max_steps, record_trace);
        }
        RowMatrix states(static_cast<Eigen::Index>(r.states.size()), 9);
        for (size_t i = 0; i < r.states.size(); ++i) states.row(i) = r.states[i].transpose();
        py::typing::Dict<py::str, py::object> d;
        d["reached_goal"] = r.reached_goal;
        d["actions"] = r.actions;
        d["states"] = states;
        d["subspaces"] = r.subspaces;
        d["trace"] = trace_arrays(r.trace);
        return d;
      },
      py::arg("env"), py::arg("encoder"), py::arg("q"), py::arg("start"), py::arg("max_steps"),
      py::arg("record_trace") = true,
      "Greedy rollout: dict of reached_goal, actions, states (N, 9), subspaces, trace.");

  m.def(
      "collect_experience",
      [](PegInCorner& env, int episodes, int steps_per_episode, double sampling_s,
         double reward, uint64_t seed, int start_margin) {
        space::Experience e;
        {
          py::gil_scoped_release release;
          e = space::collect_experience(env, episodes, steps_per_episode, sampling_s, reward,
                                        seed, start_margin);
        }
        py::typing::Dict<py::str, py::object> d;
        d["state"] = RowMatrix(e.state);
        d["action"] = Eigen::VectorXi(e.action);
        d["reward"] = Eigen::VectorXd(e.reward);
        d["next_state"] = RowMatrix(e.next_state);
        return d;
      },
      py::arg("env"), py::arg("episodes"), py::arg("steps_per_episode"), py::arg("sampling_s"),
      py::arg("reward") = 10.0, py::arg("seed") = 0, py::arg("start_margin") = -1,
      "Random-action experience from random cells (i, j >= -start_margin): dict of state "
      "(N, 9), action, reward, next_state.");

  py::class_<space::TrussLayout>(m, "TrussLayout", "Where things are in the truss assembly.")
      .def(py::init<>())
      .def_readonly("right_start", &space::TrussLayout::right_start)
      .def_readonly("left_start", &space::TrussLayout::left_start)
      .def_readonly("handle_center", &space::TrussLayout::handle_center)
      .def_readonly("handle_half", &space::TrussLayout::handle_half)
      .def_readonly("notch_y", &space::TrussLayout::notch_y)
      .def_readonly("notch_bottom", &space::TrussLayout::notch_bottom)
      .def_readonly("member_half", &space::TrussLayout::member_half);

  py::class_<space::FreeFlyingRobot>(m, "FreeFlyingRobot",
                                     "Free-flying dual-arm robot (paper 001 §II), Bullet.")
      .def_static(
          "assembly_start",
          [] { return space::make_assembly_robot(space::FreeFlyerParams{}); },
          "The robot at the assembly's start: base at the origin, tools at the start poses.")
      .def("base_pose", &space::FreeFlyingRobot::base_pose)
      .def("base_velocity", &space::FreeFlyingRobot::base_velocity)
      .def("tool_pose", &space::FreeFlyingRobot::tool_pose, py::arg("arm"))
      .def("center_of_mass", &space::FreeFlyingRobot::center_of_mass)
      .def("reference", &space::FreeFlyingRobot::reference, py::arg("arm"))
      .def("set_reference", &space::FreeFlyingRobot::set_reference, py::arg("arm"),
           py::arg("y_ref"))
      .def("step", &space::FreeFlyingRobot::step, py::arg("n") = 1,
           py::call_guard<py::gil_scoped_release>())
      .def("time_s", &space::FreeFlyingRobot::time_s)
      .def("add_static_box", &space::FreeFlyingRobot::add_static_box, py::arg("center"),
           py::arg("half_extents"), py::arg("yaw") = 0.0)
      .def("berth", &space::FreeFlyingRobot::berth, py::arg("arm"), py::arg("box"),
           py::arg("max_gap") = 0.01)
      .def("berthed", &space::FreeFlyingRobot::berthed, py::arg("arm"));

  m.def(
      "run_truss_assembly",
      [](double press_force_n) {
        space::TrussResult r;
        {
          py::gil_scoped_release release;
          r = space::run_truss_assembly(space::FreeFlyerParams{}, press_force_n);
        }
        const Eigen::Index n = static_cast<Eigen::Index>(r.samples.size());
        Eigen::VectorXd t(n);
        Eigen::VectorXi phase(n);
        RowMatrix com(n, 2);
        std::vector<RowMatrix> cols(10, RowMatrix(n, 3));
        for (Eigen::Index i = 0; i < n; ++i) {
          const space::TrussSample& s = r.samples[i];
          t(i) = s.t;
          phase(i) = s.phase;
          com.row(i) = s.com.transpose();
          const Eigen::Vector3d* v[10] = {&s.base,      &s.base_velocity, &s.tool_right,
                                          &s.tool_left, &s.ref_right,     &s.ref_left,
                                          &s.q_right,   &s.q_left,        &s.member,
                                          &s.member_wrench};
          for (int c = 0; c < 10; ++c) cols[c].row(i) = v[c]->transpose();
        }
        const char* names[10] = {"base",     "base_velocity", "tool_right", "tool_left",
                                 "ref_right", "ref_left",     "q_right",    "q_left",
                                 "member",   "member_wrench"};
        py::typing::Dict<py::str, py::object> samples;
        samples["t"] = t;
        samples["phase"] = phase;
        samples["com"] = com;
        for (int c = 0; c < 10; ++c) samples[names[c]] = cols[c];
        RowMatrix boxes(static_cast<Eigen::Index>(r.boxes.size()), 4);
        for (size_t i = 0; i < r.boxes.size(); ++i) boxes.row(i) = r.boxes[i].transpose();
        py::typing::Dict<py::str, py::object> d;
        d["berthed"] = r.berthed;
        d["installed"] = r.installed;
        d["base_drift_m"] = r.base_drift_m;
        d["com_drift_m"] = r.com_drift_m;
        d["press_force_n"] = r.press_force_n;
        d["press_force_expected_n"] = r.press_force_expected_n;
        d["samples"] = samples;
        d["boxes"] = boxes;
        d["member_half_extents"] = r.member_half_extents;
        d["arm_link_length"] = space::FreeFlyerParams{}.arm.link_length;
        d["base_half_extents"] = space::FreeFlyerParams{}.base_half_extents;
        d["mounts"] = std::make_pair(space::FreeFlyerParams{}.mount_right,
                                     space::FreeFlyerParams{}.mount_left);
        return d;
      },
      py::arg("press_force_n") = 10.0,
      "The truss assembly of paper 001 §III on the free-flying dual-arm robot: dict of "
      "berthed, installed, base_drift_m, com_drift_m, press forces, samples (every 10 ms), "
      "boxes (cx, cy, hx, hy).");

  m.attr("STATE_VARIABLES") =
      py::make_tuple("x", "y", "alpha", "xd", "yd", "alphad", "fx", "fy", "nz");
}

}  // namespace hrc::py_bindings
