#pragma once
// numpy arrays in the bindings: the array types that cross without copies, and the
// shape checks shared by every area's binding file.
#include <pybind11/numpy.h>

#include <Eigen/Core>
#include <sstream>
#include <string>

#include "common/error.h"

namespace hrc::py_bindings {

// C-contiguous float64 arrays pass through without a copy; anything else (strided views,
// other dtypes, lists) is converted to one first.
using DoubleArray = pybind11::array_t<double, pybind11::array::c_style | pybind11::array::forcecast>;
using Int64Array = pybind11::array_t<int64_t, pybind11::array::c_style | pybind11::array::forcecast>;

/// "(N, 3)" for messages.
inline std::string shape_of(const pybind11::array& a) {
  std::ostringstream s;
  s << "(";
  for (pybind11::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
  s << (a.ndim() == 1 ? ",)" : ")");
  return s.str();
}

/// A (3,) array as a vector; InputError naming `name` otherwise.
inline Eigen::Vector3d as_vector3(const DoubleArray& a, const char* name) {
  if (a.ndim() != 1 || a.shape(0) != 3) {
    throw InputError(std::string(name) + " must have shape (3,), got " + shape_of(a));
  }
  return Eigen::Vector3d(a.data()[0], a.data()[1], a.data()[2]);
}

/// A (3, 3) array as a matrix; InputError naming `name` otherwise.
inline Eigen::Matrix3d as_matrix3(const DoubleArray& a, const char* name) {
  if (a.ndim() != 2 || a.shape(0) != 3 || a.shape(1) != 3) {
    throw InputError(std::string(name) + " must have shape (3, 3), got " + shape_of(a));
  }
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(a.data());
}

}  // namespace hrc::py_bindings
