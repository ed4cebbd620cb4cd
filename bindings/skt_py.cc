// hrc_cpp._core.skt: Spatial-Knowledge-Tags and access tracking (paper 000 §III.B).
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/typing.h>

#include <cstdint>
#include <sstream>
#include <string>

#include "common/error.h"
#include "numpy_arrays.h"
#include "skt/access_tracker.h"
#include "skt/skt.h"

namespace py = pybind11;

namespace hrc::py_bindings {
namespace {

using skt::AccessEvent;
using skt::AccessInterval;
using skt::AccessTracker;
using skt::RowMatrixX3d;
using skt::RowMatrixXd;
using skt::Skt;
using skt::SktSet;
using skt::TrackerParams;

static_assert(sizeof(int) == sizeof(int32_t), "access indices are returned as int32");

Eigen::Map<const RowMatrixX3d> as_points(const DoubleArray& a, const char* name) {
  if (a.ndim() != 2 || a.shape(1) != 3) {
    throw InputError(std::string(name) +
                     " must be an (N, 3) array of positions [m], got shape " +
                     shape_of(a) + "; use points.reshape(-1, 3) for a flat array");
  }
  return Eigen::Map<const RowMatrixX3d>(a.data(), a.shape(0), 3);
}

std::string event_repr(const AccessEvent& e) {
  std::ostringstream s;
  s << "AccessEvent(utime=" << e.utime << ", skt=" << e.skt
    << ", kind=" << (e.kind == AccessEvent::kEnter ? "ENTER" : "EXIT")
    << ", duration_s=" << e.duration_s << ", position=[" << e.position.x() << ", "
    << e.position.y() << ", " << e.position.z() << "], mahalanobis=" << e.mahalanobis
    << ")";
  return s.str();
}

}  // namespace

void init_skt(py::module_ m) {
  py::class_<Skt>(
      m, "Skt",
      "A Spatial-Knowledge-Tag: a 3D Gaussian ellipsoid N(mean, covariance) [m, "
      "m^2]; the wrist accesses it within access_radius (a Mahalanobis "
      "distance). Not validated on construction; SktSet validates.")
      .def(py::init([](const DoubleArray& mean, const DoubleArray& covariance,
                       double access_radius) {
             Skt s;
             s.mean = as_vector3(mean, "mean");
             s.covariance = as_matrix3(covariance, "covariance");
             s.access_radius = access_radius;
             return s;
           }),
           py::arg("mean"), py::arg("covariance"), py::arg("access_radius"))
      .def_property(
          "mean", [](const Skt& s) { return Eigen::Vector3d(s.mean); },
          [](Skt& s, const DoubleArray& v) { s.mean = as_vector3(v, "mean"); },
          "Centre [m], shape (3,) (a copy).")
      .def_property(
          "covariance", [](const Skt& s) { return Eigen::Matrix3d(s.covariance); },
          [](Skt& s, const DoubleArray& v) {
            s.covariance = as_matrix3(v, "covariance");
          },
          "Covariance [m^2], shape (3, 3) (a copy).")
      .def_readwrite("access_radius", &Skt::access_radius,
                     "Access radius as a Mahalanobis distance [-].")
      .def("validate", &Skt::validate,
           "Raise ModelError unless finite, covariance SPD, access_radius > 0.")
      .def(
          "mahalanobis",
          [](const Skt& s, const DoubleArray& p) {
            return s.mahalanobis(as_vector3(p, "p"));
          },
          py::arg("p"), "Mahalanobis distance [-] of point p [m], shape (3,).")
      .def(
          "contains",
          [](const Skt& s, const DoubleArray& p) {
            return s.contains(as_vector3(p, "p"));
          },
          py::arg("p"), "True when mahalanobis(p) <= access_radius.")
      .def("__repr__", &Skt::to_string);

  py::class_<SktSet>(m, "SktSet",
                     "A validated set of SKTs with precomputed inverse Cholesky factors.")
      .def(py::init<std::vector<Skt>>(), py::arg("skts"))
      .def("__len__", &SktSet::size)
      .def(
          "__getitem__",
          [](const SktSet& s, int k) {
            if (k < 0) k += s.size();
            if (k < 0 || k >= s.size()) throw py::index_error("SKT index out of range");
            return s[k];
          },
          py::arg("k"), "SKT k (a copy).")
      .def_property_readonly("skts", &SktSet::skts, "All SKTs (copies), in index order.")
      .def(
          "mahalanobis",
          [](const SktSet& s, const DoubleArray& points) {
            const auto in = as_points(points, "points");
            py::array_t<double> out({static_cast<py::ssize_t>(in.rows()),
                                     static_cast<py::ssize_t>(s.size())});
            Eigen::Map<RowMatrixXd> view(out.mutable_data(), in.rows(), s.size());
            {
              py::gil_scoped_release release;
              s.mahalanobis_into(in, view);
            }
            return out;
          },
          py::arg("points"),
          "(N, K) float64 Mahalanobis distances [-] of (N, 3) points [m] to each SKT.")
      .def(
          "access",
          [](const SktSet& s, const DoubleArray& points)
              -> py::typing::Union<py::int_, py::array_t<int32_t>> {
            if (points.ndim() == 1) {
              return py::int_(s.access(as_vector3(points, "points")));
            }
            const auto in = as_points(points, "points");
            py::array_t<int32_t> out(static_cast<py::ssize_t>(in.rows()));
            Eigen::Map<Eigen::VectorXi> view(out.mutable_data(), in.rows());
            {
              py::gil_scoped_release release;
              s.access_into(in, view);
            }
            return std::move(out);
          },
          py::arg("points"),
          "Accessed SKT index per point, -1 for none: (N, 3) points -> (N,) int32; a "
          "(3,) "
          "point -> int. Among SKTs containing the point, the nearest in Mahalanobis "
          "distance (ties to the lower index).");

  py::class_<TrackerParams>(m, "TrackerParams", "Parameters of the access tracker.")
      .def(py::init([](double hysteresis, double min_dwell_s, double max_gap_s,
                       double exit_speed_mps, double speed_window_s) {
             TrackerParams p;
             p.hysteresis = hysteresis;
             p.min_dwell_s = min_dwell_s;
             p.max_gap_s = max_gap_s;
             p.exit_speed_mps = exit_speed_mps;
             p.speed_window_s = speed_window_s;
             return p;
           }),
           py::arg("hysteresis") = TrackerParams().hysteresis,
           py::arg("min_dwell_s") = TrackerParams().min_dwell_s,
           py::arg("max_gap_s") = TrackerParams().max_gap_s,
           py::arg("exit_speed_mps") = TrackerParams().exit_speed_mps,
           py::arg("speed_window_s") = TrackerParams().speed_window_s)
      .def_readwrite("hysteresis", &TrackerParams::hysteresis,
                     "Exit beyond access_radius * (1 + hysteresis) [-].")
      .def_readwrite("min_dwell_s", &TrackerParams::min_dwell_s,
                     "Shorter accesses are discarded [s].")
      .def_readwrite("max_gap_s", &TrackerParams::max_gap_s,
                     "Longer runs of missing samples end an access [s].")
      .def_readwrite("exit_speed_mps", &TrackerParams::exit_speed_mps,
                     "No access while the windowed wrist speed exceeds it [m/s]; inf: off "
                     "(the paper's access by region alone).")
      .def_readwrite("speed_window_s", &TrackerParams::speed_window_s,
                     "Trailing window of that speed [s].")
      .def("validate", &TrackerParams::validate)
      .def("__repr__", &TrackerParams::to_string);

  m.def("wrist_speeds", &skt::wrist_speeds, py::arg("utimes"), py::arg("points"), py::arg("window_s") = TrackerParams().speed_window_s,
      py::arg("max_gap_s") = TrackerParams().max_gap_s,
      "The speeds the tracker's exit gate sees [m/s], (N,): two-frame differences averaged "
      "over a trailing window; NaN rows get NaN.");

  py::class_<AccessEvent> event(m, "AccessEvent",
                                "ENTER or EXIT of one SKT (read-only).");
  event.attr("ENTER") = static_cast<int>(AccessEvent::kEnter);
  event.attr("EXIT") = static_cast<int>(AccessEvent::kExit);
  event.def_readonly("utime", &AccessEvent::utime, "Event time [us].")
      .def_readonly("skt", &AccessEvent::skt, "SKT index.")
      .def_property_readonly(
          "kind", [](const AccessEvent& e) { return static_cast<int>(e.kind); },
          "AccessEvent.ENTER (1) or AccessEvent.EXIT (2).")
      .def_readonly("duration_s", &AccessEvent::duration_s, "On EXIT: exit - enter [s].")
      .def_property_readonly(
          "position", [](const AccessEvent& e) { return Eigen::Vector3d(e.position); },
          "Wrist position at the event [m], shape (3,).")
      .def_readonly("mahalanobis", &AccessEvent::mahalanobis,
                    "Mahalanobis distance of that position to the SKT [-].")
      .def("__repr__", &event_repr);

  py::class_<AccessInterval>(m, "AccessInterval",
                             "One completed access: a work-log entry.")
      .def(py::init([](int skt, int64_t start_utime, int64_t end_utime) {
             return AccessInterval{skt, start_utime, end_utime};
           }),
           py::arg("skt"), py::arg("start_utime"), py::arg("end_utime"))
      .def_readwrite("skt", &AccessInterval::skt, "SKT index.")
      .def_readwrite("start_utime", &AccessInterval::start_utime, "Entry time [us].")
      .def_readwrite("end_utime", &AccessInterval::end_utime, "Exit time [us].")
      .def_property_readonly("duration_s", &AccessInterval::duration_s,
                             "end_utime - start_utime [s].")
      .def("__repr__", [](const AccessInterval& a) {
        std::ostringstream s;
        s << "AccessInterval(skt=" << a.skt << ", start_utime=" << a.start_utime
          << ", end_utime=" << a.end_utime << ")";
        return s.str();
      });

  py::class_<AccessTracker>(m, "AccessTracker",
                            "Wrist samples -> ENTER/EXIT events and the work log, with "
                            "hysteresis, minimum dwell and gap handling.")
      .def(py::init<SktSet, TrackerParams>(), py::arg("skts"), py::arg("params"))
      .def(
          "update",
          [](AccessTracker& t, int64_t utime, const DoubleArray& wrist) {
            return t.update(utime, as_vector3(wrist, "wrist"));
          },
          py::arg("utime"), py::arg("wrist"),
          "Feed one sample (utime [us], wrist (3,) [m], NaN = missing); returns events.")
      .def("finish", &AccessTracker::finish, py::arg("utime"),
           "End the stream at utime [us]; returns the closing events.")
      .def_property_readonly("current", &AccessTracker::current,
                             "SKT of the confirmed access in progress, -1 when none.")
      .def_property_readonly("work_log", &AccessTracker::work_log,
                             "Completed accesses (a list of copies).")
      .def_property_readonly("skipped", &AccessTracker::skipped,
                             "Missing samples so far.")
      .def_property_readonly("skts", &AccessTracker::skts)
      .def_property_readonly("params", &AccessTracker::params);

  m.def(
      "track",
      [](const SktSet& skts, const TrackerParams& params, const Int64Array& utimes,
         const DoubleArray& points) {
        const auto in = as_points(points, "points");
        if (utimes.ndim() != 1 || utimes.shape(0) != in.rows()) {
          throw InputError("utimes must have shape (" + std::to_string(in.rows()) +
                           ",), one per point, got " + shape_of(utimes));
        }
        const Eigen::Map<const Eigen::VectorX<int64_t>> times(utimes.data(), in.rows());
        std::vector<AccessInterval> log;
        int64_t skipped = 0;
        {
          py::gil_scoped_release release;
          log = skt::track(skts, params, times, in, &skipped);
        }
        const auto n = static_cast<py::ssize_t>(log.size());
        py::array_t<int32_t> skt(n);
        py::array_t<int64_t> start(n);
        py::array_t<int64_t> end(n);
        for (py::ssize_t i = 0; i < n; ++i) {
          skt.mutable_data()[i] = log[i].skt;
          start.mutable_data()[i] = log[i].start_utime;
          end.mutable_data()[i] = log[i].end_utime;
        }
        py::typing::Dict<py::str, py::object> out;
        out["skt"] = skt;
        out["start_utime"] = start;
        out["end_utime"] = end;
        out["skipped"] = skipped;
        return out;
      },
      py::arg("skts"), py::arg("params"), py::arg("utimes"), py::arg("points"),
      "Batch tracking of a recording: utimes (N,) [us], points (N, 3) [m] (NaN rows are "
      "missing). Returns dict(skt=int32, start_utime=int64, end_utime=int64 arrays, "
      "skipped=int).");
}

}  // namespace hrc::py_bindings
