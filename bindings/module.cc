// The private extension module hrc_cpp._core: one submodule per C++ area.
#include <pybind11/pybind11.h>

#include "common/error.h"

namespace py = pybind11;

namespace hrc::py_bindings {
void init_skt(py::module_ m);
void init_estimation(py::module_ m);
void init_learning(py::module_ m);
void init_selection(py::module_ m);
void init_robot(py::module_ m);
void init_sim(py::module_ m);
void init_runtime(py::module_ m);
void init_model(py::module_ m);
void init_space_cognitive(py::module_ m);
void init_space(py::module_ m);
}  // namespace hrc::py_bindings

PYBIND11_MODULE(_core, m) {
  using namespace hrc::py_bindings;
  m.doc() = "hrc C++ core (private; use the hrc_cpp package)";
  m.attr("__version__") = HRC_VERSION;
  static py::exception<hrc::Error> error(m, "HrcError", PyExc_RuntimeError);
  static py::exception<hrc::InputError> input_error(m, "InputError", PyExc_ValueError);
  static py::exception<hrc::ModelError> model_error(m, "ModelError", PyExc_ValueError);
  // Most-derived first: pybind11 tries translators in reverse registration order.
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const hrc::InputError& e) {
      py::set_error(input_error, e.what());
    } catch (const hrc::ModelError& e) {
      py::set_error(model_error, e.what());
    } catch (const hrc::Error& e) {
      py::set_error(error, e.what());
    }
  });
  init_skt(m.def_submodule("skt", "Spatial-Knowledge-Tags and access tracking"));
  init_estimation(m.def_submodule("estimation", "Task-process and work-time models"));
  init_learning(m.def_submodule("learning", "Q-learning, MDPs, value iteration"));
  init_selection(m.def_submodule("selection", "The robot's task selection"));
  init_robot(m.def_submodule("robot", "Bullet SCARA arm and controller"));
  init_sim(m.def_submodule("sim", "Simulated worker, cell and learning environments"));
  init_runtime(m.def_submodule("runtime", "Components, LCM bus, clocks"));
  init_model(m.def_submodule("model", "The cell-model bundle's validator"));
  {
    py::module_ space = m.def_submodule("space", "Paper 001: the learning space robot");
    init_space(space);
    init_space_cognitive(space);
  }
}
