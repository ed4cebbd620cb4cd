#include <pybind11/pybind11.h>

namespace py = pybind11;

namespace hrc::py_bindings {

void init_sim(py::module_ m) { (void)m; }

}  // namespace hrc::py_bindings
