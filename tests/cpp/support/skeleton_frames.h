#pragma once
// A skeleton frame for the runtime tests: the body at rest, the right wrist (COCO-18
// joint 4) where the test puts it, every joint seen.
#include <Eigen/Core>
#include <cstdint>
#include <hrc/skeleton_t.hpp>
#include <vector>

namespace hrc {

inline hrc::skeleton_t frame(int64_t utime, const Eigen::Vector3d& wrist) {
  hrc::skeleton_t s{};
  s.utime = utime;
  s.num_joints = 18;
  s.position.assign(18, std::vector<double>{0.0, -0.5, 1.2});
  s.position[4] = {wrist.x(), wrist.y(), wrist.z()};
  s.confidence.assign(18, 1.0f);
  return s;
}

}  // namespace hrc
