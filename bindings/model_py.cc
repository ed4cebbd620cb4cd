// hrc_cpp._core.model: the one validator of the cell-model bundle (docs/cell_model.md).
#include <pybind11/pybind11.h>

#include "model/cell_model.h"

namespace py = pybind11;

namespace hrc::py_bindings {

void init_model(py::module_ m) {
  m.attr("SCHEMA_VERSION") = model::kCellModelSchemaVersion;
  m.def("validate_cell_model", &model::validate_cell_model, py::arg("json_text"),
        "Check the text of a cell_model.json: types, shapes and plausibility bounds.\n\n"
        "Raises hrc_cpp.ModelError naming the field path and what to do.");
  m.def(
      "load_cell_model",
      [](const std::string& dir) { return model::load_cell_model(dir).to_string(); },
      py::arg("directory"),
      "Read and check DIR/cell_model.json as the C++ runtime does; returns its one-line "
      "summary.\n\nRaises hrc_cpp.ModelError (invalid field) or InputError (unreadable).");
}

}  // namespace hrc::py_bindings
