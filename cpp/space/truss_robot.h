#pragma once
/// @file The free-flying space robot of paper 001 §II–III in Bullet: a satellite base
/// floating in the plane (no gravity, no friction: the air-bearing table) carrying two
/// 3-DOF SCARA arms, each driven by controller (2) in the world frame. The right arm
/// berths on the worksite; the left installs a truss member into a node's notch under
/// position/force control; the member latches.

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "robot/params.h"

namespace hrc::space {

/// The arms of the robot.
enum TrussArm : int { kRightArm = 0, kLeftArm = 1 };

/// Masses, geometry and gains of the free-flying robot (paper 001 §II: two 3-DOF SCARA
/// arms on a satellite vehicle, ≈ 1.7 m from hand to hand, ≈ 70 kg).
struct FreeFlyerParams {
  double base_mass_kg = 55.0;                             ///< satellite vehicle [kg]
  Eigen::Vector3d base_half_extents{0.20, 0.20, 0.10};    ///< [m]
  /// Each arm; base_position is ignored (the mounts below place the arms).
  robot::ScaraParams arm = default_arm();
  /// Joint 1 of the right and left arms in the base frame (x forward) [m].
  Eigen::Vector2d mount_right{0.20, -0.15};
  Eigen::Vector2d mount_left{0.20, 0.15};
  /// K_P, K_D of controller (2) for each arm.
  robot::ControllerParams gains;
  double dt = 1e-3;  ///< physics and control step [s]
  /// Joint stiffness of a berthed arm, which holds its joints where they were when it
  /// berthed [N m/rad].
  double berth_joint_stiffness = 2000.0;

  /// Links 0.30, 0.25, 0.10 m of 3.0, 2.0, 0.8 kg.
  static robot::ScaraParams default_arm();
  /// Throws ModelError naming the first invalid field.
  void validate() const;
  std::string to_string() const;
};

/// The free-flying dual-arm robot as one floating-base btMultiBody (base + 2 × 3 revolute
/// links about z) in a btMultiBodyDynamicsWorld without gravity. The arms carry no
/// collision shapes; a held member collides with the worksite's static boxes.
/// Non-copyable; parts are destroyed in reverse creation order.
class FreeFlyingRobot {
 public:
  /// The base at `base_pose` (x [m], y [m], ψ [rad]) at rest, arms at joint angles
  /// q_right, q_left [rad]. Throws ModelError for invalid parameters, InputError for
  /// non-finite poses.
  FreeFlyingRobot(const FreeFlyerParams& params, const Eigen::Vector3d& base_pose,
                  const Eigen::Vector3d& q_right, const Eigen::Vector3d& q_left);
  ~FreeFlyingRobot();
  FreeFlyingRobot(const FreeFlyingRobot&) = delete;
  FreeFlyingRobot& operator=(const FreeFlyingRobot&) = delete;

  /// Base pose (x [m], y [m], ψ [rad]) and velocity [m/s, m/s, rad/s], world frame.
  Eigen::Vector3d base_pose() const;
  Eigen::Vector3d base_velocity() const;
  /// Joint angles [rad] and rates [rad/s] of an arm.
  Eigen::Vector3d q(int arm) const;
  Eigen::Vector3d qd(int arm) const;
  /// Tool pose of an arm in the world frame (x [m], y [m], α [rad]) by kinematics.
  Eigen::Vector3d tool_pose(int arm) const;
  /// The tool point from Bullet's link transform [m] (for checks against kinematics).
  Eigen::Vector2d tool_point_bullet(int arm) const;
  /// ∂(tool pose)/∂q of an arm in the world frame with the base held still.
  Eigen::Matrix3d tool_jacobian(int arm) const;
  /// Centre of mass of base, arms and held members (x, y) [m].
  Eigen::Vector2d center_of_mass() const;

  /// Controller (2) of an arm in the world frame: τ = −Jᵀ K_P (y − y_r) − K_D q̇
  /// (paper 001 §V.B eq. (2)); enabled with the reference at the current tool pose.
  void set_reference(int arm, const Eigen::Vector3d& y_ref);
  const Eigen::Vector3d& reference(int arm) const;
  /// Replaces an arm's controller by constant joint torques [N m] (nullopt-like: call
  /// set_reference to return to control).
  void set_joint_torque(int arm, const Eigen::Vector3d& tau);

  /// Advances n steps: each arm's torque, then one Bullet step.
  void step(int n = 1);
  double time_s() const;

  /// A static box of the worksite (truss, handle, notch walls); returns its index.
  int add_static_box(const Eigen::Vector2d& center, const Eigen::Vector2d& half_extents,
                     double yaw = 0.0);
  /// A truss member (a box of `mass` [kg]) held by `arm`: its centre `offset` [m] ahead of
  /// the tool point along the tool's direction. Returns its index.
  int add_held_member(int arm, const Eigen::Vector2d& half_extents, double mass, double offset);
  /// Pose of a member (x, y, yaw) [m, m, rad].
  Eigen::Vector3d member_pose(int member) const;
  /// Contact wrench of the static boxes on a member (fx [N], fy [N], nz [N m] about its
  /// centre) over the last step.
  Eigen::Vector3d member_wrench(int member) const;

  /// Berths `arm` on static box `box`: the hand grips it (a fixed constraint at the
  /// current relative pose; paper 001 §III: the robot holds on to the worksite) and the
  /// arm holds its joints from then on. Throws InputError if the tool
  /// point is farther than `max_gap` [m] from the box's surface or already berthed.
  void berth(int arm, int box, double max_gap = 0.01);
  bool berthed(int arm) const;
  /// Latches a member to static box `box` (the connector's latch, paper 001 §III) and
  /// releases it from the arm holding it.
  void latch(int member, int box);
  /// True while `arm` holds a member.
  bool holding(int arm) const;

  const FreeFlyerParams& params() const { return params_; }

 private:
  struct Impl;
  void check_arm(int arm) const;
  robot::ScaraParams arm_in_base(int arm) const;
  FreeFlyerParams params_;
  std::unique_ptr<Impl> impl_;
};

/// Where things are in the assembly scenario (world frame, base starting at the origin).
struct TrussLayout {
  /// Start poses of the tools in the base frame (x [m], y [m], α [rad]).
  Eigen::Vector3d right_start{0.50, -0.15, 0.0};
  Eigen::Vector3d left_start{0.45, 0.25, 1.5707963267948966};
  /// The worksite handle the right hand berths on: centre and half extents [m].
  Eigen::Vector2d handle_center{0.75, -0.15};
  Eigen::Vector2d handle_half{0.03, 0.03};
  /// The node's notch: along x at y = notch_y, its bottom face at x = notch_bottom [m].
  double notch_y = 0.15;
  double notch_bottom = 0.90;
  double wall = 0.01;        ///< half thickness of the notch's walls [m]
  double clearance = 0.002;  ///< between the member and each wall [m]
  Eigen::Vector2d member_half{0.10, 0.015};  ///< [m]
  double member_mass_kg = 0.5;
};

/// The robot at the assembly's start: base at the origin at rest, tools at the layout's
/// start poses (elbow branch +1).
std::unique_ptr<FreeFlyingRobot> make_assembly_robot(const FreeFlyerParams& params,
                                                     const TrussLayout& layout = TrussLayout{});

/// One sample of the assembly, every 10 ms.
struct TrussSample {
  double t = 0.0;                                   ///< [s]
  int phase = 0;                                    ///< TrussPhase
  Eigen::Vector3d base = Eigen::Vector3d::Zero();   ///< base pose (x, y, ψ)
  Eigen::Vector3d base_velocity = Eigen::Vector3d::Zero();
  Eigen::Vector2d com = Eigen::Vector2d::Zero();    ///< centre of mass [m]
  Eigen::Vector3d tool_right = Eigen::Vector3d::Zero(), tool_left = Eigen::Vector3d::Zero();
  Eigen::Vector3d ref_right = Eigen::Vector3d::Zero(), ref_left = Eigen::Vector3d::Zero();
  Eigen::Vector3d q_right = Eigen::Vector3d::Zero(), q_left = Eigen::Vector3d::Zero();
  Eigen::Vector3d member = Eigen::Vector3d::Zero();         ///< member pose
  Eigen::Vector3d member_wrench = Eigen::Vector3d::Zero();  ///< (fx, fy, nz)
};

/// Phases of the assembly (paper 001 §III, Fig. 3 scenes i–iii).
enum TrussPhase : int {
  kReach = 0,    ///< free-floating: the right hand reaches for the worksite's handle
  kBerthed = 1,  ///< the right hand holds the worksite
  kCarry = 2,    ///< the left arm brings the member to the node's notch
  kInsert = 3,   ///< insertion and pressing under position/force control
  kLatched = 4,  ///< the member is latched; the left arm retracts
};

/// Result of the assembly.
struct TrussResult {
  bool berthed = false;
  bool installed = false;  ///< the member latched with its tip at the notch bottom
  /// Base displacement while free-floating (the reaction to the reach) [m].
  double base_drift_m = 0.0;
  /// Largest centre-of-mass drift before berthing [m] (momentum is conserved).
  double com_drift_m = 0.0;
  /// Press force measured on the member at rest in the notch, and K_P (y − y_r) [N].
  double press_force_n = 0.0;
  double press_force_expected_n = 0.0;
  std::vector<TrussSample> samples;
  std::vector<Eigen::Vector4d> boxes;  ///< worksite boxes (cx, cy, hx, hy) [m]
  Eigen::Vector2d member_half_extents = Eigen::Vector2d::Zero();
};

/// The assembly scenario: reach and berth with the right arm, carry the member with the
/// left, insert it along the notch and press it with `press_force_n` [N] into its
/// bottom, latch, retract.
TrussResult run_truss_assembly(const FreeFlyerParams& params = FreeFlyerParams{},
                               double press_force_n = 10.0);

}  // namespace hrc::space
