#pragma once
/// @file The COCO-18 joint order skeleton_t carries, as the RealSense skeleton SDK reports
/// it (paper 000 §III.A). Shared by the simulated worker, the recognizer and the robot's
/// separation monitor; bound to Python as hrc_cpp._core.sim (NUM_JOINTS, RIGHT_WRIST, ...).

namespace hrc {

/// COCO-18 joints, in the order skeleton_t carries them.
enum class Joint : int {
  kNose = 0, kNeck, kRightShoulder, kRightElbow, kRightWrist, kLeftShoulder, kLeftElbow,
  kLeftWrist, kRightHip, kRightKnee, kRightAnkle, kLeftHip, kLeftKnee, kLeftAnkle,
  kRightEye, kLeftEye, kRightEar, kLeftEar
};
inline constexpr int kNumSkeletonJoints = 18;
/// The arm the worker reaches with (paper 000 §III.A tracks its wrist).
inline constexpr int kRightShoulderIndex = static_cast<int>(Joint::kRightShoulder);  ///< 2
inline constexpr int kRightElbowIndex = static_cast<int>(Joint::kRightElbow);        ///< 3
inline constexpr int kRightWristIndex = static_cast<int>(Joint::kRightWrist);        ///< 4

}  // namespace hrc
