#include "src/python/native_call.h"

namespace colonray::python {

std::optional<pybind11::error_already_set> take_python_signal() {
  pybind11::gil_scoped_acquire gil;
  if (PyErr_CheckSignals() == 0) return std::nullopt;
  return pybind11::error_already_set();  // fetches (and clears) the raised exception
}

}  // namespace colonray::python
