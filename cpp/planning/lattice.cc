#include "planning/lattice.h"

#include <chrono>
#include <cmath>
#include <string>

#include "common/error.h"
#include "learning/environment.h"
#include "robot/kinematics.h"

namespace hrc::planning {
namespace {

constexpr double kSingularMargin = 0.15;  ///< wrist this far from the folded arm [m]
constexpr double kMaxJointStep = 0.5;  ///< largest θ1, θ2 change of one lattice move [rad]

}  // namespace

bool well_conditioned(const robot::ScaraParams& arm, const Eigen::Vector3d& pose) {
  const Eigen::Vector2d wrist =
      pose.head<2>() - arm.link_length(2) * Eigen::Vector2d(std::cos(pose.z()), std::sin(pose.z()));
  const double d = (wrist - arm.base_position.head<2>()).norm();
  const double l1 = arm.link_length(0), l2 = arm.link_length(1);
  return d >= std::abs(l1 - l2) + kSingularMargin && d <= l1 + l2 - 0.02;
}

ReplanTable build_lattice_table(
    const std::array<int, 3>& shape,
    const std::function<Eigen::Vector3d(const std::array<int, 3>&)>& pose_of,
    const robot::ScaraParams& arm, const StateClassifier& classify, int elbow_sign) {
  const auto t0 = std::chrono::steady_clock::now();
  // θ1 + θ2 + θ3 = θ exactly, not modulo 2π.
  const auto joints = [&](const Eigen::Vector3d& p) {
    Eigen::Vector3d q = robot::inverse_kinematics(arm, p, elbow_sign);
    q(2) = p.z() - q(0) - q(1);
    return q;
  };
  ReplanTable t;
  t.shape = shape;
  const int n = shape[0] * shape[1] * shape[2];
  t.blocked.assign(n, false);
  t.unreachable.assign(n, false);
  t.goal.assign(n, false);
  t.pose.resize(n);
  t.joints.assign(n, Eigen::Vector3d::Constant(std::nan("")));
  for (int ix = 0; ix < shape[0]; ++ix) {
    for (int iy = 0; iy < shape[1]; ++iy) {
      for (int it = 0; it < shape[2]; ++it) {
        const int s = (ix * shape[1] + iy) * shape[2] + it;
        t.pose[s] = pose_of({ix, iy, it});
        if (!well_conditioned(arm, t.pose[s])) {
          t.unreachable[s] = t.blocked[s] = true;
          continue;
        }
        try {
          t.joints[s] = joints(t.pose[s]);
        } catch (const InputError&) {
          t.unreachable[s] = t.blocked[s] = true;
          continue;
        }
        const auto [blocked, goal] = classify(t.joints[s], t.pose[s]);
        t.blocked[s] = blocked;
        t.goal[s] = goal;
      }
    }
  }
  // Moves between free neighbours, tested once per pair (moves are symmetric).
  t.blocked_moves.assign(static_cast<size_t>(n) * learning::LatticeEnvironment::kNumActions,
                         false);
  const std::array<int, 3> stride{shape[1] * shape[2], shape[2], 1};
  for (int s = 0; s < n; ++s) {
    if (t.blocked[s]) continue;
    const std::array<int, 3> c{s / stride[0], (s / stride[1]) % shape[1], s % shape[2]};
    for (int axis = 0; axis < 3; ++axis) {
      if (c[axis] + 1 >= shape[axis]) continue;
      const int next = s + stride[axis];
      if (t.blocked[next]) continue;
      // Near the folded arm (wrist over the base) one lattice step can swing the elbow
      // to the other side: a jump the controller cannot follow along a straight line.
      const Eigen::Vector3d dq = t.joints[next] - t.joints[s];
      bool hit = std::abs(robot::wrap_angle(dq(0))) > kMaxJointStep ||
                 std::abs(robot::wrap_angle(dq(1))) > kMaxJointStep;
      for (const double f : {0.25, 0.5, 0.75}) {
        if (hit) break;
        const Eigen::Vector3d p = t.pose[s] + f * (t.pose[next] - t.pose[s]);
        try {
          hit = !well_conditioned(arm, p) || classify(joints(p), p).first;
        } catch (const InputError&) {
          hit = true;
        }
      }
      t.blocked_moves[static_cast<size_t>(s) * 6 + 2 * axis + 1] = hit;
      t.blocked_moves[static_cast<size_t>(next) * 6 + 2 * axis] = hit;
    }
  }
  t.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return t;
}

}  // namespace hrc::planning
