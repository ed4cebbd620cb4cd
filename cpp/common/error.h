#pragma once
/// @file Project exception types. Each is registered with the Python module
/// (hrc_cpp.HrcError, hrc_cpp.InputError, hrc_cpp.ModelError).

#include <stdexcept>
#include <string>

namespace hrc {

/// Base of every error hrc raises on purpose.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Input data that cannot be used as given: wrong shape, NaN, out-of-order time, bad
/// task number. The message says what was wrong and what to do.
class InputError : public Error {
 public:
  using Error::Error;
};

/// A model or its parameters are invalid: non-positive-definite covariance, rows that
/// do not sum to one, a corrupt or newer-version file, a bad configuration.
class ModelError : public Error {
 public:
  using Error::Error;
};

}  // namespace hrc
