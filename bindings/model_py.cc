// hrc_cpp._core.model: the one validator of the cell-model bundle (docs/cell_model.md).
// The parsed model itself is hrc_cpp._core.runtime.load_cell_model / parse_cell_model.
#include <pybind11/pybind11.h>

#include "model/bundle.h"

namespace py = pybind11;

namespace hrc::py_bindings {

void init_model(py::module_ m) {
  m.attr("SCHEMA_VERSION") = model::kSchemaVersion;
  m.def("validate_cell_model", &model::validate_cell_model, py::arg("json_text"),
        "Check the text of a cell_model.json: types, shapes and plausibility bounds.\n\n"
        "Raises hrc_cpp.ModelError naming the field path and what to do.");
  m.attr("MIN_SKT_SD_M") = model::kMinSktSdM;
  m.attr("MAX_SKT_SD_M") = model::kMaxSktSdM;
}

}  // namespace hrc::py_bindings
