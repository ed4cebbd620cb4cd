#pragma once
/// @file Parameters of the SCARA arm and of its task-space controller
/// (paper 001 §V.B: a 3-link SCARA arm driven by eq. (2)).

#include <Eigen/Core>
#include <array>
#include <string>

namespace hrc::robot {

/// Number of joints (and links) of the planar SCARA arm.
inline constexpr int kNumJoints = 3;

/// Physical description of the 3-link SCARA arm. Link i starts at joint i (a revolute
/// joint about the cell z axis) and points along its local x axis; its centre of mass is
/// at half its length. The defaults reach every station of `hrc::CellLayout` from the
/// robot base with the tool pointing radially outwards.
struct ScaraParams {
  /// Link lengths l1, l2, l3 [m]; l3 ends at the tool point.
  Eigen::Vector3d link_length{0.40, 0.35, 0.10};
  /// Link masses [kg].
  Eigen::Vector3d link_mass{4.0, 2.5, 0.8};
  /// Principal moments of inertia of each link about its centre of mass, in the link
  /// frame (rows: links; columns: Ixx, Iyy, Izz) [kg m^2]. Defaults: solid boxes of the
  /// link's length, width and height.
  Eigen::Matrix3d link_inertia = box_inertia(link_length, link_mass, 0.06, 0.05);
  /// Viscous joint damping b_i (plant friction, τ_friction = −b q̇) [N m s/rad].
  Eigen::Vector3d joint_damping{0.5, 0.3, 0.05};
  /// Position of joint 1's axis at the height of the arm plane, cell frame [m]. The
  /// default stands on `CellLayout::robot_base`, 0.15 m above the table top.
  Eigen::Vector3d base_position{0.0, 0.60, 0.95};
  /// Collision box width (across the link) [m].
  double link_width = 0.06;
  /// Collision box height (along z) [m].
  double link_height = 0.05;

  /// Throws ModelError naming the first invalid field and what to change.
  void validate() const;
  /// One-line description of every field.
  std::string to_string() const;

  /// Reach limits of the tool point from the base [m]: (min, max) over all α.
  double max_reach() const { return link_length.sum(); }

  /// Inertia of solid boxes (length l_i, width w, height h) of mass m_i about their
  /// centres [kg m^2]; one row per link.
  static Eigen::Matrix3d box_inertia(const Eigen::Vector3d& length, const Eigen::Vector3d& mass,
                                     double width, double height);
};

/// Gains of the Jacobian-transpose PD law τ = −Jᵀ K_P (y − y_r) − K_D q̇
/// (paper 001 §V.B eq. (2)).
struct ControllerParams {
  /// Task-space stiffness K_P, symmetric positive definite; rows/columns (x, y, α)
  /// [N/m for x, y; N m/rad for α].
  Eigen::Matrix3d k_p = Eigen::Vector3d(2000.0, 2000.0, 60.0).asDiagonal();
  /// Joint-space damping K_D, symmetric positive semi-definite [N m s/rad].
  Eigen::Matrix3d k_d = Eigen::Vector3d(10.0, 5.0, 0.5).asDiagonal();
  /// Control (and physics) rate [Hz]; the paper's controller runs at 1 kHz.
  double control_rate_hz = 1000.0;

  /// Control period [s].
  double dt() const { return 1.0 / control_rate_hz; }
  /// Throws ModelError naming the first invalid field and what to change.
  void validate() const;
  /// One-line description of every field.
  std::string to_string() const;
};

}  // namespace hrc::robot
