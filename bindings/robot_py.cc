// hrc_cpp._core.robot: the Bullet SCARA arm, its task-space PD controller (paper 001
// §V.B eq. (2)), grasping, the robot's tasks (paper 000 §VI.A) and speed and separation
// monitoring (paper 000 §IV). Tasks and stations cross as ints (common/cell.h numbers).
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/typing.h>

#include <memory>
#include <optional>
#include <sstream>
#include <string>

#include "common/cell.h"
#include "common/error.h"
#include "numpy_arrays.h"
#include "robot/controller.h"
#include "robot/kinematics.h"
#include "robot/params.h"
#include "robot/robot_state.h"
#include "robot/safety.h"
#include "robot/scara_world.h"
#include "robot/task_executor.h"

namespace py = pybind11;

namespace hrc::py_bindings {
namespace {

using namespace hrc::robot;

Eigen::Vector2d vec2(const DoubleArray& a, const char* name) {
  if (a.ndim() != 1 || a.shape(0) != 2) {
    throw InputError(std::string(name) + " must have shape (2,), got " + shape_of(a));
  }
  return Eigen::Vector2d(a.data()[0], a.data()[1]);
}

Station station_from_int(int s) {
  if (s < 0 || s >= kNumStations) {
    throw InputError("station " + std::to_string(s) +
                     " must be 0 (WS1), 1 (WS2), 2 (WS3), 3 (WS4) or 4 (Storage)");
  }
  return static_cast<Station>(s);
}

CellLayout layout_from(const std::optional<DoubleArray>& stations) {
  CellLayout cell;
  if (!stations) return cell;
  const DoubleArray& a = *stations;
  if (a.ndim() != 2 || a.shape(0) != kNumStations || a.shape(1) != 3) {
    throw InputError("stations must be a (5, 3) array of station positions [m] (WS1, WS2, "
                     "WS3, WS4, Storage), got shape " + shape_of(a));
  }
  for (int s = 0; s < kNumStations; ++s) {
    cell.station[s] = Eigen::Vector3d(a.data()[3 * s], a.data()[3 * s + 1], a.data()[3 * s + 2]);
  }
  return cell;
}

// A world and wrist passed from Python: None means no worker is seen in the cell.
std::optional<Eigen::Vector3d> wrist_from(const std::optional<DoubleArray>& wrist) {
  if (!wrist) return std::nullopt;
  return as_vector3(*wrist, "wrist");
}

}  // namespace

void init_robot(py::module_ m) {
  m.attr("NUM_JOINTS") = kNumJoints;

  py::class_<ScaraParams>(m, "ScaraParams", "The 3-link SCARA arm (paper 001 §V.B).")
      .def(py::init<>())
      .def_property(
          "link_length", [](const ScaraParams& p) { return p.link_length; },
          [](ScaraParams& p, const DoubleArray& v) { p.link_length = as_vector3(v, "link_length"); },
          "Link lengths l1, l2, l3 [m].")
      .def_property(
          "link_mass", [](const ScaraParams& p) { return p.link_mass; },
          [](ScaraParams& p, const DoubleArray& v) { p.link_mass = as_vector3(v, "link_mass"); },
          "Link masses [kg].")
      .def_property(
          "link_inertia", [](const ScaraParams& p) { return p.link_inertia; },
          [](ScaraParams& p, const DoubleArray& v) { p.link_inertia = as_matrix3(v, "link_inertia"); },
          "Principal moments per link (rows: links; Ixx, Iyy, Izz) [kg m^2].")
      .def_property(
          "joint_damping", [](const ScaraParams& p) { return p.joint_damping; },
          [](ScaraParams& p, const DoubleArray& v) { p.joint_damping = as_vector3(v, "joint_damping"); },
          "Viscous joint damping [N m s/rad].")
      .def_property(
          "base_position", [](const ScaraParams& p) { return p.base_position; },
          [](ScaraParams& p, const DoubleArray& v) { p.base_position = as_vector3(v, "base_position"); },
          "Joint 1 axis at the arm plane's height, cell frame [m].")
      .def_readwrite("link_width", &ScaraParams::link_width, "[m]")
      .def_readwrite("link_height", &ScaraParams::link_height, "[m]")
      .def("validate", &ScaraParams::validate, "Raises ModelError naming what to fix.")
      .def("max_reach", &ScaraParams::max_reach, "l1 + l2 + l3 [m].")
      .def("__repr__", &ScaraParams::to_string);

  py::class_<ControllerParams>(m, "ControllerParams",
                               "Gains of τ = −Jᵀ K_P (y − y_r) − K_D q̇ (paper 001 eq. (2)).")
      .def(py::init<>())
      .def_property(
          "k_p", [](const ControllerParams& p) { return p.k_p; },
          [](ControllerParams& p, const DoubleArray& v) { p.k_p = as_matrix3(v, "k_p"); },
          "Task-space stiffness (x, y, α) [N/m, N/m, N m/rad].")
      .def_property(
          "k_d", [](const ControllerParams& p) { return p.k_d; },
          [](ControllerParams& p, const DoubleArray& v) { p.k_d = as_matrix3(v, "k_d"); },
          "Joint damping gain [N m s/rad].")
      .def_readwrite("control_rate_hz", &ControllerParams::control_rate_hz, "[Hz]")
      .def("dt", &ControllerParams::dt, "Control period [s].")
      .def("validate", &ControllerParams::validate)
      .def("__repr__", &ControllerParams::to_string);

  py::class_<SafetyParams>(m, "SafetyParams", "Speed and separation monitoring (ISO/TS 15066).")
      .def(py::init<>())
      .def_readwrite("separation_m", &SafetyParams::separation_m, "[m]")
      .def_readwrite("slowdown_band_m", &SafetyParams::slowdown_band_m, "[m]")
      .def_readwrite("human_speed_mps", &SafetyParams::human_speed_mps, "[m/s]")
      .def_readwrite("human_uncertainty_m", &SafetyParams::human_uncertainty_m, "Z_d [m]")
      .def_readwrite("robot_uncertainty_m", &SafetyParams::robot_uncertainty_m, "Z_r [m]")
      .def_readwrite("camera_period_s", &SafetyParams::camera_period_s, "[s]")
      .def_readwrite("transport_s", &SafetyParams::transport_s, "[s]")
      .def_readwrite("payload_kg", &SafetyParams::payload_kg, "[kg]")
      .def_readwrite("hand_radius_m", &SafetyParams::hand_radius_m, "[m]")
      .def_readwrite("forearm_radius_m", &SafetyParams::forearm_radius_m, "[m]")
      .def_readwrite("hand_mass_kg", &SafetyParams::hand_mass_kg, "[kg]")
      .def_readwrite("hand_stiffness_n_per_m", &SafetyParams::hand_stiffness_n_per_m, "[N/m]")
      .def_readwrite("hand_quasi_static_force_n", &SafetyParams::hand_quasi_static_force_n, "[N]")
      .def_readwrite("hand_transient_force_n", &SafetyParams::hand_transient_force_n, "[N]")
      .def_readwrite("pfl_margin", &SafetyParams::pfl_margin, "[-]")
      .def_readwrite("min_confidence", &SafetyParams::min_confidence, "[-]")
      .def_readwrite("plausible_hand_speed_mps", &SafetyParams::plausible_hand_speed_mps, "[m/s]")
      .def_readwrite("cell_min", &SafetyParams::cell_min, "The cell's box, low corner [m].")
      .def_readwrite("cell_max", &SafetyParams::cell_max, "The cell's box, high corner [m].")
      .def("reaction_time_s", &SafetyParams::reaction_time_s, py::arg("dt"),
           "T_r = camera period + transport + dt [s].")
      .def("pfl_speed_limit_mps", &SafetyParams::pfl_speed_limit_mps, py::arg("arm"),
           "v_max = F_max / sqrt(mu k) [m/s] (ISO/TS 15066 Annex A).")
      .def("protective_distance_m", &SafetyParams::protective_distance_m, py::arg("v_r"),
           py::arg("dt"), "S_p [m] (ISO/TS 15066 5.5.4).")
      .def_readwrite("stopping_time_s", &SafetyParams::stopping_time_s, "[s]")
      .def_readwrite("link_radius_m", &SafetyParams::link_radius_m, "[m]")
      .def_readwrite("held_object_radius_m", &SafetyParams::held_object_radius_m, "[m]")
      .def_readwrite("resume_rate_per_s", &SafetyParams::resume_rate_per_s, "[1/s]")
      .def("validate", &SafetyParams::validate)
      .def("__repr__", &SafetyParams::to_string);

  py::class_<ExecutorParams>(m, "ExecutorParams", "Timing and tolerances of the task motions.")
      .def(py::init<>())
      .def_readwrite("cruise_speed_mps", &ExecutorParams::cruise_speed_mps, "[m/s]")
      .def_readwrite("min_motion_s", &ExecutorParams::min_motion_s, "[s]")
      .def_readwrite("stroke_s", &ExecutorParams::stroke_s, "[s]")
      .def_readwrite("lift_m", &ExecutorParams::lift_m, "[m]")
      .def_readwrite("settle_s", &ExecutorParams::settle_s, "[s]")
      .def_readwrite("arrive_tol_m", &ExecutorParams::arrive_tol_m, "[m]")
      .def_readwrite("arrive_timeout_s", &ExecutorParams::arrive_timeout_s, "[s]")
      .def_readwrite("stop_distance_m", &ExecutorParams::stop_distance_m, "[m]")
      .def_readwrite("max_replans", &ExecutorParams::max_replans, "per motion")
      .def_readwrite("detour_speed_mps", &ExecutorParams::detour_speed_mps, "[m/s]")
      .def_readwrite("safety", &ExecutorParams::safety)
      .def("validate", &ExecutorParams::validate)
      .def("__repr__", &ExecutorParams::to_string);

  py::enum_<ObjectKind>(m, "ObjectKind")
      .value("BLOCKS", ObjectKind::kBlocks)
      .value("CONTAINER", ObjectKind::kContainer)
      .value("PRODUCT7", ObjectKind::kProduct7)
      .value("PRODUCT13", ObjectKind::kProduct13)
      .value("OTHER", ObjectKind::kOther);
  py::enum_<PathShape>(m, "PathShape").value("LINEAR", PathShape::kLinear).value("POLAR", PathShape::kPolar);
  py::enum_<ExecStatus>(m, "ExecStatus")
      .value("IDLE", ExecStatus::kIdle)
      .value("RUNNING", ExecStatus::kRunning)
      .value("DONE", ExecStatus::kDone)
      .value("FAILED", ExecStatus::kFailed);
  py::enum_<ObjectEvent>(m, "ObjectEvent")
      .value("PICKED", ObjectEvent::kPicked)
      .value("PLACED", ObjectEvent::kPlaced);

  py::class_<ObjectInfo>(m, "ObjectInfo", "A movable object as the world sees it now.")
      .def_readonly("id", &ObjectInfo::id)
      .def_readonly("kind", &ObjectInfo::kind)
      .def_readonly("position", &ObjectInfo::position, "Centre, cell frame [m].")
      .def_readonly("yaw", &ObjectInfo::yaw, "[rad]")
      .def_readonly("half_extents", &ObjectInfo::half_extents, "[m]")
      .def_readonly("held", &ObjectInfo::held)
      .def_readonly("resting", &ObjectInfo::resting)
      .def("__repr__", [](const ObjectInfo& o) {
        std::ostringstream s;
        s << "ObjectInfo(id=" << o.id << ", kind=" << object_kind_name(o.kind) << ", position=["
          << o.position.transpose() << "], held=" << (o.held ? "True" : "False") << ")";
        return s.str();
      });

  py::class_<RobotState>(m, "RobotState", "Fields of lcmtypes/hrc/robot_state_t.lcm.")
      .def(py::init<>())
      .def_readwrite("utime", &RobotState::utime, "[us]")
      .def_readwrite("q", &RobotState::q, "[rad]")
      .def_readwrite("qd", &RobotState::qd, "[rad/s]")
      .def_readwrite("tau", &RobotState::tau, "[N m]")
      .def_readwrite("y", &RobotState::y, "(x [m], y [m], α [rad])")
      .def_readwrite("y_ref", &RobotState::y_ref, "y_r")
      .def_readwrite("wrench", &RobotState::wrench, "(fx [N], fy [N], nz [N m])")
      .def_readwrite("task", &RobotState::task)
      .def_readwrite("motion", &RobotState::motion)
      .def_readwrite("holding", &RobotState::holding)
      .def_readwrite("speed_scale", &RobotState::speed_scale)
      .def_readwrite("separation_m", &RobotState::separation_m, "[m]");

  py::class_<TaskProgress>(m, "TaskProgress")
      .def_property_readonly("task", [](const TaskProgress& p) { return static_cast<int>(p.task); })
      .def_readonly("motion", &TaskProgress::motion)
      .def_readonly("status", &TaskProgress::status)
      .def_readonly("message", &TaskProgress::message)
      .def_readonly("started_s", &TaskProgress::started_s)
      .def_readonly("elapsed_s", &TaskProgress::elapsed_s)
      .def_readonly("replans", &TaskProgress::replans)
      .def_readonly("replan_episodes", &TaskProgress::replan_episodes)
      .def_readonly("replan_seconds", &TaskProgress::replan_seconds, "wall clock [s]");

  py::class_<Delivery>(m, "Delivery", "An object picked from or placed at a station.")
      .def_readonly("utime", &Delivery::utime, "[us]")
      .def_property_readonly("task", [](const Delivery& d) { return static_cast<int>(d.task); })
      .def_readonly("event", &Delivery::event)
      .def_property_readonly("station", [](const Delivery& d) { return static_cast<int>(d.station); })
      .def_readonly("kind", &Delivery::kind)
      .def_readonly("object_id", &Delivery::object_id)
      .def("__repr__", [](const Delivery& d) {
        std::ostringstream s;
        s << "Delivery(utime=" << d.utime << ", task=" << task_name(d.task) << ", event="
          << (d.event == ObjectEvent::kPicked ? "picked" : "placed") << ", station="
          << station_name(d.station) << ", kind=" << object_kind_name(d.kind)
          << ", object_id=" << d.object_id << ")";
        return s.str();
      });

  m.def("forward_kinematics",
        [](const ScaraParams& arm, const DoubleArray& q) { return forward_kinematics(arm, as_vector3(q, "q")); },
        py::arg("arm"), py::arg("q"), "Tool pose (x [m], y [m], α [rad]) for joint angles q [rad].");
  m.def("jacobian", [](const ScaraParams& arm, const DoubleArray& q) { return jacobian(arm, as_vector3(q, "q")); },
        py::arg("arm"), py::arg("q"), "J = ∂y/∂qᵀ.");
  m.def("inverse_kinematics",
        [](const ScaraParams& arm, const DoubleArray& y, int elbow_sign) {
          return inverse_kinematics(arm, as_vector3(y, "y"), elbow_sign);
        },
        py::arg("arm"), py::arg("y"), py::arg("elbow_sign") = 1, "Joint angles [rad] for a tool pose.");
  m.def("joint_points",
        [](const ScaraParams& arm, const DoubleArray& q) {
          const auto p = joint_points(arm, as_vector3(q, "q"));
          Eigen::Matrix<double, kNumJoints + 1, 3, Eigen::RowMajor> out;
          for (int i = 0; i <= kNumJoints; ++i) out.row(i) = p[i].transpose();
          return out;
        },
        py::arg("arm"), py::arg("q"),
        "(4, 3) joint 1, joint 2, joint 3 and tool point in the cell frame [m].");
  m.def("cell_layout",
        [] {
          const CellLayout cell;
          Eigen::Matrix<double, kNumStations, 3, Eigen::RowMajor> stations;
          py::tuple names(kNumStations);
          for (int s = 0; s < kNumStations; ++s) {
            stations.row(s) = cell.station[s].transpose();
            names[s] = station_name(static_cast<Station>(s));
          }
          return py::typing::Dict<py::str, py::object>(
              py::dict(py::arg("names") = names, py::arg("stations") = stations,
                       py::arg("robot_base") = cell.robot_base,
                       py::arg("table_height") = cell.table_height));
        },
        "The default hrc::CellLayout: names (WS1, WS2, WS3, WS4, Storage), stations (5, 3) "
        "in that order, robot_base (3,) [m], table_height [m].");
  m.def("home_pose", &home_pose, py::arg("arm"));
  m.def("home_joint_angles", &home_joint_angles, py::arg("arm"));
  m.def("minimum_jerk", &minimum_jerk, py::arg("phase"), "(s, ds/dτ) of the minimum-jerk profile.");

  py::class_<ScaraWorld>(m, "ScaraWorld", "The Bullet world: table, walls, objects, SCARA arm.")
      .def(py::init([](const ScaraParams& arm, const std::optional<DoubleArray>& q0, double dt,
                       double table_height) {
             std::optional<Eigen::Vector3d> q;
             if (q0) q = as_vector3(*q0, "q0");
             return std::make_unique<ScaraWorld>(arm, q, dt, table_height);
           }),
           py::arg("arm") = ScaraParams{}, py::arg("q0") = py::none(), py::arg("dt") = 1e-3,
           py::arg("table_height") = 0.80)
      .def("add_wall",
           [](ScaraWorld& w, const DoubleArray& center, const DoubleArray& half_extents, double yaw) {
             return w.add_wall(as_vector3(center, "center"), as_vector3(half_extents, "half_extents"), yaw);
           },
           py::arg("center"), py::arg("half_extents"), py::arg("yaw") = 0.0,
           "Static box [m]; returns its wall index.")
      .def("walls_touched",
           [](const ScaraWorld& w, const DoubleArray& q, double margin) {
             return w.walls_touched(as_vector3(q, "q"), margin);
           },
           py::arg("q"), py::arg("margin") = 0.0,
           "Indices of the walls the arm's links at q [rad], grown by margin [m], touch.")
      .def("add_box",
           [](ScaraWorld& w, ObjectKind kind, const DoubleArray& center, const DoubleArray& half_extents,
              double mass, double yaw) {
             return w.add_box(kind, as_vector3(center, "center"), as_vector3(half_extents, "half_extents"), mass, yaw);
           },
           py::arg("kind"), py::arg("center"), py::arg("half_extents"), py::arg("mass"),
           py::arg("yaw") = 0.0, "Movable box [m, kg]; returns its object id.")
      .def("add_object",
           [](ScaraWorld& w, ObjectKind kind, const DoubleArray& xy, double yaw) {
             return w.add_object(kind, vec2(xy, "xy"), yaw);
           },
           py::arg("kind"), py::arg("xy"), py::arg("yaw") = 0.0,
           "An object of the kind's size resting on the table at xy [m].")
      .def("remove_object", &ScaraWorld::remove_object, py::arg("id"))
      .def("objects", &ScaraWorld::objects)
      .def("object", &ScaraWorld::object, py::arg("id"))
      .def("set_joint_torque",
           [](ScaraWorld& w, const DoubleArray& tau) { w.set_joint_torque(as_vector3(tau, "tau")); },
           py::arg("tau"), "Joint torques [N m] held over the following steps.")
      .def("step", &ScaraWorld::step, py::arg("n") = 1, py::call_guard<py::gil_scoped_release>(),
           "Advances the physics n steps of dt.")
      .def("set_joint_state",
           [](ScaraWorld& w, const DoubleArray& q, const DoubleArray& qd) {
             w.set_joint_state(as_vector3(q, "q"), as_vector3(qd, "qd"));
           },
           py::arg("q"), py::arg("qd"))
      .def_property_readonly("q", &ScaraWorld::q, "Joint angles [rad].")
      .def_property_readonly("qd", &ScaraWorld::qd, "Joint rates [rad/s].")
      .def_property_readonly("y", &ScaraWorld::y, "Tool pose (x [m], y [m], α [rad]).")
      .def_property_readonly("tau", &ScaraWorld::tau, "Applied joint torques [N m].")
      .def_property_readonly("wrench", &ScaraWorld::wrench,
                             "Contact wrench on the end effector (fx [N], fy [N], nz [N m]).")
      .def("end_effector_contacts", &ScaraWorld::end_effector_contacts)
      .def("link_transform", [](const ScaraWorld& w, int i) { return Eigen::Matrix4d(w.link_transform(i).matrix()); },
           py::arg("i"), "4×4 pose of link i's centre of mass from Bullet [m].")
      .def("tool_point_bullet", &ScaraWorld::tool_point_bullet)
      .def("grasp", &ScaraWorld::grasp, py::arg("id"), py::arg("max_offset") = 0.02)
      .def("set_grasp_lift", &ScaraWorld::set_grasp_lift, py::arg("dz"))
      .def("release", &ScaraWorld::release)
      .def_property_readonly("held_object", &ScaraWorld::held_object)
      .def_property("fast_path", &ScaraWorld::fast_path, &ScaraWorld::set_fast_path)
      .def_property_readonly("dt", &ScaraWorld::dt, "[s]")
      .def_property_readonly("time_s", &ScaraWorld::time_s, "[s]")
      .def_property_readonly("utime", &ScaraWorld::utime, "[us]")
      .def_property_readonly("step_count", &ScaraWorld::step_count)
      .def_property_readonly("physics_step_count", &ScaraWorld::physics_step_count)
      .def_property_readonly("fast_step_count", &ScaraWorld::fast_step_count)
      .def_property_readonly("params", &ScaraWorld::params);

  py::class_<TaskSpaceController>(m, "TaskSpaceController",
                                  "τ = −Jᵀ K_P (y − y_r) − K_D q̇ with a minimum-jerk y_r.")
      .def(py::init<const ScaraParams&, const ControllerParams&>(), py::arg("arm"), py::arg("params"))
      .def("torque",
           [](const TaskSpaceController& c, const DoubleArray& q, const DoubleArray& qd) {
             return c.torque(as_vector3(q, "q"), as_vector3(qd, "qd"));
           },
           py::arg("q"), py::arg("qd"))
      .def("set_reference",
           [](TaskSpaceController& c, const DoubleArray& y) { c.set_reference(as_vector3(y, "y_ref")); },
           py::arg("y_ref"))
      .def("apply_increment",
           [](TaskSpaceController& c, const DoubleArray& dy) { c.apply_increment(as_vector3(dy, "dy_ref")); },
           py::arg("dy_ref"), "y_r += δy_r (paper 001 §V.B).")
      .def("move_to",
           [](TaskSpaceController& c, const DoubleArray& goal, double duration_s, PathShape shape) {
             c.move_to(as_vector3(goal, "goal"), duration_s, shape);
           },
           py::arg("goal"), py::arg("duration_s"),
           py::arg_v("shape", PathShape::kPolar, "PathShape.POLAR"))
      .def("stop_motion", &TaskSpaceController::stop_motion)
      .def_property_readonly("motion_active", &TaskSpaceController::motion_active)
      .def_property_readonly("motion_phase", &TaskSpaceController::motion_phase)
      // The world is borrowed for the call only.
      .def("step", &TaskSpaceController::step, py::arg("world"), py::arg("speed_scale") = 1.0,
           py::call_guard<py::gil_scoped_release>())
      .def("run", &TaskSpaceController::run, py::arg("world"), py::arg("n"),
           py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("y_ref", &TaskSpaceController::y_ref)
      .def_property_readonly("tau", &TaskSpaceController::tau)
      .def_property_readonly("last_increment", &TaskSpaceController::last_increment)
      .def_property("idle_skip", &TaskSpaceController::idle_skip, &TaskSpaceController::set_idle_skip)
      .def_property_readonly("skipped_steps", &TaskSpaceController::skipped_steps);

  py::class_<RobotTaskExecutor>(m, "RobotTaskExecutor",
                                "The robot's tasks (paper 000 §VI.A) as motions of the arm.")
      .def(py::init([](ScaraWorld& world, TaskSpaceController& controller,
                       const ExecutorParams& params, const std::optional<DoubleArray>& stations) {
             return std::make_unique<RobotTaskExecutor>(world, controller, params, layout_from(stations));
           }),
           py::arg("world"), py::arg("controller"), py::arg("params") = ExecutorParams{},
           py::arg("stations") = py::none(),
           // The executor holds references to the world and the controller.
           py::keep_alive<1, 2>(), py::keep_alive<1, 3>())
      .def("start", [](RobotTaskExecutor& e, int task) { e.start(task_from_number(task)); },
           py::arg("task"), "Starts task 1..4 (0 waits). Raises InputError while busy.")
      .def("step",
           [](RobotTaskExecutor& e, const std::optional<DoubleArray>& wrist) {
             const auto w = wrist_from(wrist);
             py::gil_scoped_release release;
             e.step(w ? &*w : nullptr);
           },
           py::arg("wrist") = py::none(), "One control period; wrist [m] or None.")
      .def("run",
           [](RobotTaskExecutor& e, int n, const std::optional<DoubleArray>& wrist) {
             const auto w = wrist_from(wrist);
             py::gil_scoped_release release;
             e.run(n, w ? &*w : nullptr);
           },
           py::arg("n"), py::arg("wrist") = py::none())
      .def("run_to_completion",
           [](RobotTaskExecutor& e, double timeout_s, const std::optional<DoubleArray>& wrist) {
             const auto w = wrist_from(wrist);
             py::gil_scoped_release release;
             return e.run_to_completion(timeout_s, w ? &*w : nullptr);
           },
           py::arg("timeout_s") = 60.0, py::arg("wrist") = py::none())
      .def_property_readonly("busy", &RobotTaskExecutor::busy)
      .def_property_readonly("progress", &RobotTaskExecutor::progress)
      .def("take_events", &RobotTaskExecutor::take_events)
      .def("set_event_callback",
           [](RobotTaskExecutor& e,
              std::optional<py::typing::Callable<void(const Delivery&)>> callback) {
             if (!callback) {
               e.set_event_callback(nullptr);
               return;
             }
             // Steps run with the GIL released: take it back to call into Python.
             auto shared = std::make_shared<py::function>(std::move(*callback));
             e.set_event_callback([shared](const Delivery& d) {
               py::gil_scoped_acquire gil;
               (*shared)(d);
             });
           },
           py::arg("callback"), "callback(Delivery) for every pick and place; None clears it.")
      .def("state", &RobotTaskExecutor::state)
      .def_property_readonly(
          "detour",
          [](const RobotTaskExecutor& e) {
            std::vector<Eigen::Vector3d> d = e.detour();
            return d;
          },
          "Waypoints (x, y, α) of the detour the current motion follows (empty: none).")
      .def("place_slots",
           [](const RobotTaskExecutor& e, int station, ObjectKind kind) {
             return e.place_slots(station_from_int(station), kind);
           },
           py::arg("station"), py::arg("kind"))
      .def_property_readonly("speed_scale", [](const RobotTaskExecutor& e) { return e.monitor().speed_scale(); })
      .def_property_readonly("separation_m", [](const RobotTaskExecutor& e) { return e.monitor().separation_m(); });
}

}  // namespace hrc::py_bindings
