#include "sim/skeleton.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "common/error.h"

namespace hrc::sim {
namespace {

using Eigen::Vector3d;

/// The torso's axes for yaw psi (0 faces +y, positive turns to +x) and forward lean phi.
struct TorsoFrame {
  Vector3d right, forward, up;
};

TorsoFrame torso_frame(double psi, double phi) {
  const Vector3d f(std::sin(psi), std::cos(psi), 0.0);
  const Vector3d r(std::cos(psi), -std::sin(psi), 0.0);
  const Vector3d z(0.0, 0.0, 1.0);
  return {r, std::cos(phi) * f - std::sin(phi) * z, std::cos(phi) * z + std::sin(phi) * f};
}

Vector3d local(const Vector3d& origin, const TorsoFrame& t, double x, double y, double z) {
  return origin + x * t.right + y * t.forward + z * t.up;
}

Vector3d right_shoulder(const BodyModel& b, const Vector3d& hip, double psi, double phi) {
  return local(hip, torso_frame(psi, phi), b.shoulder_half_width, 0.0, b.torso);
}

}  // namespace

const char* joint_name(int index) {
  static constexpr const char* kNames[kNumSkeletonJoints] = {
      "nose",    "neck",    "r_shoulder", "r_elbow", "r_wrist", "l_shoulder",
      "l_elbow", "l_wrist", "r_hip",      "r_knee",  "r_ankle", "l_hip",
      "l_knee",  "l_ankle", "r_eye",      "l_eye",   "r_ear",   "l_ear"};
  if (index < 0 || index >= kNumSkeletonJoints) {
    throw InputError("joint index " + std::to_string(index) + " is not a COCO-18 joint: use 0..17");
  }
  return kNames[index];
}

const std::array<std::array<int, 2>, 17>& skeleton_bones() {
  static constexpr std::array<std::array<int, 2>, 17> kBones = {{{1, 0},
                                                                 {1, 2},
                                                                 {2, 3},
                                                                 {3, 4},
                                                                 {1, 5},
                                                                 {5, 6},
                                                                 {6, 7},
                                                                 {8, 11},
                                                                 {8, 9},
                                                                 {9, 10},
                                                                 {11, 12},
                                                                 {12, 13},
                                                                 {0, 14},
                                                                 {0, 15},
                                                                 {14, 16},
                                                                 {15, 17},
                                                                 {1, 8}}};
  return kBones;
}

void BodyModel::validate() const {
  const std::pair<const char*, double> lengths[] = {
      {"upper_arm", upper_arm}, {"forearm", forearm}, {"hip_height", hip_height},
      {"thigh", thigh},         {"shin", shin},       {"torso", torso},
      {"shoulder_half_width", shoulder_half_width},   {"hip_half_width", hip_half_width},
      {"max_lean", max_lean}};
  for (const auto& [key, v] : lengths) {
    if (!(v > 0.0) || !std::isfinite(v)) {
      std::ostringstream os;
      os << "body model: " << key << " = " << v << " is invalid: use a positive length [m]";
      throw ModelError(os.str());
    }
  }
  if (!std::isfinite(stand_y) || !std::isfinite(step_follow) || step_follow < 0.0 ||
      step_follow > 1.0) {
    throw ModelError("body model: stand_y must be finite and step_follow in [0, 1]");
  }
}

JointPositions pose_body(const BodyModel& b, const Vector3d& wrist) {
  if (!wrist.allFinite()) {
    throw InputError("pose_body: wrist position is not finite; pass a position in metres");
  }
  const double reach = b.upper_arm + b.forearm;
  const double target = 0.95 * reach;
  Vector3d hip(b.step_follow * wrist.x(), b.stand_y, b.hip_height);
  auto yaw_for = [&](const Vector3d& h) {
    return std::clamp(std::atan2(wrist.x() - h.x(), std::max(0.05, wrist.y() - h.y())), -0.8,
                      0.8);
  };
  double psi = yaw_for(hip);
  double phi = 0.0;
  auto gap = [&](double lean) {
    return (wrist - right_shoulder(b, hip, psi, lean)).norm() - target;
  };
  for (int step = 0; step < 20 && gap(b.max_lean) > 0.0; ++step) {
    // Leaning fully is not enough: step towards the hand.
    Vector3d towards = wrist - hip;
    towards.z() = 0.0;
    if (towards.norm() < 1e-9) break;
    hip += towards.normalized() * (gap(b.max_lean) + 1e-3);
    psi = yaw_for(hip);
  }
  if (gap(0.0) > 0.0) {
    double lo = 0.0, hi = b.max_lean;
    for (int i = 0; i < 60; ++i) {
      const double mid = 0.5 * (lo + hi);
      (gap(mid) > 0.0 ? lo : hi) = mid;
    }
    phi = hi;
  }

  const TorsoFrame t = torso_frame(psi, phi);
  const TorsoFrame legs = torso_frame(psi, 0.0);
  JointPositions p;
  auto set = [&](Joint j, const Vector3d& v) { p.row(static_cast<int>(j)) = v.transpose(); };

  const Vector3d neck = local(hip, t, 0.0, 0.0, b.torso);
  set(Joint::kNeck, neck);
  set(Joint::kNose, local(neck, t, 0.0, 0.10, 0.12));
  set(Joint::kRightEye, local(neck, t, 0.035, 0.08, 0.15));
  set(Joint::kLeftEye, local(neck, t, -0.035, 0.08, 0.15));
  set(Joint::kRightEar, local(neck, t, 0.075, 0.0, 0.13));
  set(Joint::kLeftEar, local(neck, t, -0.075, 0.0, 0.13));

  const Vector3d down(0.0, 0.0, -1.0);
  for (int side : {+1, -1}) {
    const Vector3d h = hip + side * b.hip_half_width * legs.right;
    const Vector3d knee = h + b.thigh * down;
    set(side > 0 ? Joint::kRightHip : Joint::kLeftHip, h);
    set(side > 0 ? Joint::kRightKnee : Joint::kLeftKnee, knee);
    set(side > 0 ? Joint::kRightAnkle : Joint::kLeftAnkle, knee + b.shin * down);
  }

  // The left arm rests in a fixed pose in the torso frame.
  const Vector3d ls = local(hip, t, -b.shoulder_half_width, 0.0, b.torso);
  const Vector3d le =
      ls + b.upper_arm * (-0.1 * t.right + 0.3 * t.forward - 1.0 * t.up).normalized();
  const Vector3d lw =
      le + b.forearm * (0.3 * t.right + 1.0 * t.forward - 0.2 * t.up).normalized();
  set(Joint::kLeftShoulder, ls);
  set(Joint::kLeftElbow, le);
  set(Joint::kLeftWrist, lw);

  // Right arm: 2-link inverse kinematics, elbow out and down.
  const Vector3d rs = local(hip, t, b.shoulder_half_width, 0.0, b.torso);
  const Vector3d sw = wrist - rs;
  const double d = std::clamp(sw.norm(), std::abs(b.upper_arm - b.forearm) + 1e-6,
                              reach - 1e-6);
  const Vector3d u = sw.norm() > 1e-9 ? Vector3d(sw / sw.norm()) : Vector3d(t.forward);
  const double a = (b.upper_arm * b.upper_arm - b.forearm * b.forearm + d * d) / (2.0 * d);
  const double h = std::sqrt(std::max(0.0, b.upper_arm * b.upper_arm - a * a));
  Vector3d pole = 0.6 * t.right + down;
  pole -= pole.dot(u) * u;
  if (pole.norm() < 1e-9) pole = t.right - t.right.dot(u) * u;
  const Vector3d elbow = rs + a * u + h * pole.normalized();
  set(Joint::kRightShoulder, rs);
  set(Joint::kRightElbow, elbow);
  set(Joint::kRightWrist, elbow + b.forearm * (wrist - elbow).normalized());
  return p;
}

}  // namespace hrc::sim
