#include "robot/params.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <sstream>

#include "common/error.h"

namespace hrc::robot {
namespace {

std::string vec_str(const Eigen::Vector3d& v) {
  std::ostringstream os;
  os << "[" << v(0) << ", " << v(1) << ", " << v(2) << "]";
  return os.str();
}

std::string mat_str(const Eigen::Matrix3d& m) {
  std::ostringstream os;
  os << "[" << vec_str(m.row(0).transpose()) << ", " << vec_str(m.row(1).transpose()) << ", "
     << vec_str(m.row(2).transpose()) << "]";
  return os.str();
}

void require(bool ok, const std::string& what) {
  if (!ok) throw ModelError(what);
}

bool symmetric(const Eigen::Matrix3d& m) {
  return (m - m.transpose()).cwiseAbs().maxCoeff() <= 1e-9 * (1.0 + m.cwiseAbs().maxCoeff());
}

}  // namespace

Eigen::Matrix3d ScaraParams::box_inertia(const Eigen::Vector3d& length,
                                         const Eigen::Vector3d& mass, double width,
                                         double height) {
  Eigen::Matrix3d inertia;
  for (int i = 0; i < kNumJoints; ++i) {
    const double m = mass(i) / 12.0;
    const double l = length(i);
    inertia.row(i) << m * (width * width + height * height), m * (l * l + height * height),
        m * (l * l + width * width);
  }
  return inertia;
}

void ScaraParams::validate() const {
  require(link_length.allFinite() && (link_length.array() > 0.0).all(),
          "ScaraParams.link_length " + vec_str(link_length) +
              " must be three finite lengths > 0 m");
  require(link_length.maxCoeff() <= 5.0,
          "ScaraParams.link_length " + vec_str(link_length) + " is longer than 5 m per link: "
          "give lengths in metres");
  require(link_mass.allFinite() && (link_mass.array() > 0.0).all(),
          "ScaraParams.link_mass " + vec_str(link_mass) + " must be three finite masses > 0 kg");
  require(link_inertia.allFinite() && (link_inertia.array() > 0.0).all(),
          "ScaraParams.link_inertia " + mat_str(link_inertia) +
              " must hold finite principal moments > 0 kg m^2 (rows: links)");
  for (int i = 0; i < kNumJoints; ++i) {
    const Eigen::Vector3d I = link_inertia.row(i).transpose();
    require(I(0) + I(1) >= I(2) * (1 - 1e-9) && I(1) + I(2) >= I(0) * (1 - 1e-9) &&
                I(0) + I(2) >= I(1) * (1 - 1e-9),
            "ScaraParams.link_inertia row " + std::to_string(i) + " " + vec_str(I) +
                " violates the triangle inequality of principal moments: no rigid body has it");
  }
  require(joint_damping.allFinite() && (joint_damping.array() >= 0.0).all(),
          "ScaraParams.joint_damping " + vec_str(joint_damping) +
              " must be finite and >= 0 N m s/rad");
  require(base_position.allFinite(),
          "ScaraParams.base_position " + vec_str(base_position) + " must be finite [m]");
  require(std::isfinite(link_width) && link_width > 0.0 && link_width < link_length.minCoeff(),
          "ScaraParams.link_width " + std::to_string(link_width) +
              " must be > 0 m and shorter than the shortest link");
  require(std::isfinite(link_height) && link_height > 0.0 && link_height < 1.0,
          "ScaraParams.link_height " + std::to_string(link_height) + " must be in (0, 1) m");
}

std::string ScaraParams::to_string() const {
  std::ostringstream os;
  os << "ScaraParams(link_length=" << vec_str(link_length) << ", link_mass=" << vec_str(link_mass)
     << ", link_inertia=" << mat_str(link_inertia) << ", joint_damping=" << vec_str(joint_damping)
     << ", base_position=" << vec_str(base_position) << ", link_width=" << link_width
     << ", link_height=" << link_height << ")";
  return os.str();
}

void ControllerParams::validate() const {
  require(k_p.allFinite() && symmetric(k_p),
          "ControllerParams.k_p " + mat_str(k_p) + " must be finite and symmetric");
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> kp_eig(k_p);
  require(kp_eig.eigenvalues().minCoeff() > 0.0,
          "ControllerParams.k_p " + mat_str(k_p) +
              " must be positive definite (all eigenvalues > 0) or the arm cannot hold a pose");
  require(k_d.allFinite() && symmetric(k_d),
          "ControllerParams.k_d " + mat_str(k_d) + " must be finite and symmetric");
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> kd_eig(k_d);
  require(kd_eig.eigenvalues().minCoeff() >= 0.0,
          "ControllerParams.k_d " + mat_str(k_d) +
              " must be positive semi-definite: negative damping adds energy");
  require(std::isfinite(control_rate_hz) && control_rate_hz >= 100.0 &&
              control_rate_hz <= 10000.0,
          "ControllerParams.control_rate_hz " + std::to_string(control_rate_hz) +
              " must be in [100, 10000] Hz (the paper's controller runs at 1000 Hz)");
}

std::string ControllerParams::to_string() const {
  std::ostringstream os;
  os << "ControllerParams(k_p=" << mat_str(k_p) << ", k_d=" << mat_str(k_d)
     << ", control_rate_hz=" << control_rate_hz << ")";
  return os.str();
}

}  // namespace hrc::robot
