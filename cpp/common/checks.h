#pragma once
/// @file Input checks shared by the areas.

#include <Eigen/Core>
#include <sstream>
#include <string>

#include "common/error.h"

namespace hrc {

/// Throws InputError naming `what` unless every entry of `v` is finite.
inline void require_finite(const Eigen::Vector3d& v, const std::string& what) {
  if (!v.allFinite()) {
    std::ostringstream os;
    os << what << " (" << v.transpose() << ") is not finite: pass three finite numbers";
    throw InputError(os.str());
  }
}

}  // namespace hrc
