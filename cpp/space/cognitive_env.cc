#include "space/cognitive_env.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>

#include "common/checks.h"
#include "common/error.h"
#include "robot/kinematics.h"

namespace hrc::space {

namespace {

// Corners of the component (link 3's box) relative to the tool point for direction α.
std::array<Eigen::Vector2d, 4> component_corners(const robot::ScaraParams& arm, double alpha) {
  const Eigen::Vector2d u(std::cos(alpha), std::sin(alpha)), n(-u.y(), u.x());
  const double l3 = arm.link_length(robot::kNumJoints - 1), w = 0.5 * arm.link_width;
  return {w * n, -w * n, -l3 * u + w * n, -l3 * u - w * n};
}

// Largest x and y of the component's corners relative to the tool point.
Eigen::Vector2d component_reach(const robot::ScaraParams& arm, double alpha) {
  Eigen::Vector2d hi(-INFINITY, -INFINITY);
  for (const auto& c : component_corners(arm, alpha)) hi = hi.cwiseMax(c);
  return hi;
}

}  // namespace

const char* state_variable_name(int variable) {
  static const char* names[kNumStateVariables] = {"x",  "y",  "alpha", "xd", "yd",
                                                  "alphad", "fx", "fy", "nz"};
  if (variable < 0 || variable >= kNumStateVariables) {
    throw InputError("state variable index " + std::to_string(variable) +
                     " must be in 0..8 (x, y, alpha, xd, yd, alphad, fx, fy, nz)");
  }
  return names[variable];
}

void PegInCornerParams::validate() const {
  arm.validate();
  gains.validate();
  auto positive = [](double v, const char* name, const char* hint) {
    if (!std::isfinite(v) || v <= 0.0) {
      throw ModelError(std::string("PegInCornerParams.") + name + " = " + std::to_string(v) +
                       " must be finite and > 0 " + hint);
    }
  };
  positive(wall_thickness_m, "wall_thickness_m", "[m]");
  positive(wall_length_m, "wall_length_m", "[m]");
  positive(step_xy_m, "step_xy_m", "[m]");
  positive(step_alpha_rad, "step_alpha_rad", "[rad]");
  positive(target_force_n, "target_force_n", "[N]");
  positive(velocity_tol_mps, "velocity_tol_mps", "[m/s]");
  positive(angular_velocity_tol_rps, "angular_velocity_tol_rps", "[rad/s]");
  positive(alpha_tol_rad, "alpha_tol_rad", "[rad]");
  positive(force_tol_n, "force_tol_n", "[N]");
  positive(moment_tol_nm, "moment_tol_nm", "[N m]");
  positive(settled_sampling_s, "settled_sampling_s", "[s]");
  positive(full_sampling_s, "full_sampling_s", "[s]");
  if (!corner_offset.allFinite() || !std::isfinite(target_alpha_rad)) {
    throw ModelError("PegInCornerParams.corner_offset and target_alpha_rad must be finite");
  }
  if (free_cells < 3 || press_cells < 1 || alpha_cells < 0) {
    throw ModelError("PegInCornerParams grid: free_cells >= 3 (the starts stand off the "
                     "walls), press_cells >= 1 and alpha_cells >= 0; got " +
                     std::to_string(free_cells) + ", " + std::to_string(press_cells) + ", " +
                     std::to_string(alpha_cells));
  }
  const double k = gains.k_p(0, 0) * step_xy_m;
  if (target_force_n > k * press_cells + 0.5 * k) {
    throw ModelError("PegInCornerParams.target_force_n " + std::to_string(target_force_n) +
                     " N cannot be reached with press_cells = " + std::to_string(press_cells) +
                     " steps of " + std::to_string(k) + " N: raise press_cells");
  }
}

std::string PegInCornerParams::to_string() const {
  std::ostringstream os;
  os << "PegInCornerParams(corner_offset=(" << corner_offset.transpose()
     << ") m, step_xy_m=" << step_xy_m << ", step_alpha_rad=" << step_alpha_rad
     << ", target_alpha_rad=" << target_alpha_rad << ", target_force_n=" << target_force_n
     << ", grid=(" << free_cells << ", " << press_cells << ", " << alpha_cells
     << "), settled_sampling_s=" << settled_sampling_s << ", full_sampling_s=" << full_sampling_s
     << ")";
  return os.str();
}

PegInCorner::PegInCorner(const PegInCornerParams& params) : params_(params) {
  params_.validate();
  const Eigen::Vector3d& base = params_.arm.base_position;
  corner_ = base.head<2>() + params_.corner_offset;
  const Eigen::Vector2d reach = component_reach(params_.arm, params_.target_alpha_rad);
  contact_pose_ << corner_ - reach, params_.target_alpha_rad;
  // The elbow branch whose elbow lies farther from the corner keeps links 1 and 2 clear.
  double best = -1.0;
  for (int sign : {1, -1}) {
    Eigen::Vector3d q;
    try {
      q = robot::inverse_kinematics(params_.arm, contact_pose_, sign);
    } catch (const InputError&) {
      throw ModelError("the corner at offset (" + std::to_string(params_.corner_offset.x()) +
                       ", " + std::to_string(params_.corner_offset.y()) +
                       ") m from the base is out of the arm's reach: move it closer");
    }
    const double d = (robot::joint_points(params_.arm, q)[1].head<2>() - corner_).norm();
    if (d > best) {
      best = d;
      q_home_ = q;
    }
  }
  world_ = std::make_unique<robot::ScaraWorld>(params_.arm, q_home_);
  const double t = params_.wall_thickness_m, L = params_.wall_length_m;
  const double z = base.z(), hz = 0.1;
  // Wall X: face x = corner.x, spanning y ∈ [corner.y − L, corner.y + t].
  world_->add_wall(Eigen::Vector3d(corner_.x() + 0.5 * t, corner_.y() + 0.5 * (t - L), z),
                   Eigen::Vector3d(0.5 * t, 0.5 * (L + t), hz));
  // Wall Y: face y = corner.y, spanning x ∈ [corner.x − L, corner.x + t].
  world_->add_wall(Eigen::Vector3d(corner_.x() + 0.5 * (t - L), corner_.y() + 0.5 * t, z),
                   Eigen::Vector3d(0.5 * (L + t), 0.5 * t, hz));
  controller_ = std::make_unique<robot::TaskSpaceController>(params_.arm, params_.gains);
  reset(start_cells().front());
}

PegInCorner::~PegInCorner() = default;

Eigen::Vector3d PegInCorner::cell_reference(const Eigen::Vector3i& cell) const {
  const PegInCornerParams& p = params_;
  for (int d = 0; d < 2; ++d) {
    if (cell(d) < -p.free_cells || cell(d) > p.press_cells) {
      throw InputError("cell (" + std::to_string(cell(0)) + ", " + std::to_string(cell(1)) +
                       ", " + std::to_string(cell(2)) + ") is off the grid: i, j must be in [" +
                       std::to_string(-p.free_cells) + ", " + std::to_string(p.press_cells) +
                       "]");
    }
  }
  if (std::abs(cell(2)) > p.alpha_cells) {
    throw InputError("cell alpha index " + std::to_string(cell(2)) + " must be within ±" +
                     std::to_string(p.alpha_cells));
  }
  return contact_pose_ + Eigen::Vector3d(cell(0) * p.step_xy_m, cell(1) * p.step_xy_m,
                                         cell(2) * p.step_alpha_rad);
}

Eigen::Vector3d PegInCorner::action_increment(int action) const {
  if (action < 0 || action >= kNumPegActions) {
    throw InputError("action " + std::to_string(action) +
                     " must be in 0..5 (+x, -x, +y, -y, +alpha, -alpha)");
  }
  Eigen::Vector3d d = Eigen::Vector3d::Zero();
  const double size = action < 4 ? params_.step_xy_m : params_.step_alpha_rad;
  d(action / 2) = action % 2 == 0 ? size : -size;
  return d;
}

Eigen::Vector3i PegInCorner::next_cell(const Eigen::Vector3i& cell, int action) const {
  action_increment(action);  // range check
  Eigen::Vector3i next = cell;
  next(action / 2) += action % 2 == 0 ? 1 : -1;
  const PegInCornerParams& p = params_;
  const bool on_grid = next(0) >= -p.free_cells && next(0) <= p.press_cells &&
                       next(1) >= -p.free_cells && next(1) <= p.press_cells &&
                       std::abs(next(2)) <= p.alpha_cells;
  return on_grid ? next : cell;
}

std::vector<Eigen::Vector3i> PegInCorner::start_cells() const {
  std::vector<Eigen::Vector3i> out;
  const int f = params_.free_cells, a = params_.alpha_cells;
  for (int i : {-f, -f + 2})
    for (int j : {-f, -f + 2})
      for (int k : {-a, 0, a}) {
        if (a == 0 && k != 0) continue;
        if (k == 0 && a != 0 && (i != j)) continue;  // 4 + 4 + 2 starts: both ends of α
        out.emplace_back(i, j, k);
      }
  return out;
}

Eigen::Vector3i PegInCorner::goal_cell() const {
  const int n = static_cast<int>(
      std::lround(params_.target_force_n / (params_.gains.k_p(0, 0) * params_.step_xy_m)));
  return {n, n, 0};
}

void PegInCorner::reset(const Eigen::Vector3i& cell) {
  const Eigen::Vector3d y_r = cell_reference(cell);
  const Eigen::Vector2d gaps = wall_gaps(y_r);
  if (gaps.minCoeff() <= 0.0) {
    throw InputError("reset cell (" + std::to_string(cell(0)) + ", " + std::to_string(cell(1)) +
                     ", " + std::to_string(cell(2)) +
                     ") touches a wall: start from a cell free of both walls");
  }
  world_->set_joint_torque(Eigen::Vector3d::Zero());
  world_->set_joint_state(robot::inverse_kinematics_near(params_.arm, y_r, q_home_),
                          Eigen::Vector3d::Zero());
  controller_->set_reference(y_r);
  cell_ = cell;
  recent_wrench_.setZero();
  recent_count_ = 0;
}

void PegInCorner::reset_settled(const Eigen::Vector3i& cell, double settle_s) {
  cell_reference(cell);  // range check
  // Two cells back from the contact is free of both walls for every α of the grid.
  const Eigen::Vector3i free(std::min(cell(0), -2), std::min(cell(1), -2), cell(2));
  reset(free);
  if (free != cell) {
    controller_->set_reference(cell_reference(cell));
    cell_ = cell;
    hold(settle_s);
  }
}

PegState PegInCorner::step(int action, double sampling_s,
                           std::vector<robot::RobotState>* trace) {
  const Eigen::Vector3i next = next_cell(cell_, action);
  if (next != cell_) controller_->apply_increment(action_increment(action));
  cell_ = next;
  return run(sampling_s, trace);
}

PegState PegInCorner::hold(double sampling_s, std::vector<robot::RobotState>* trace) {
  return run(sampling_s, trace);
}

PegState PegInCorner::run(double sampling_s, std::vector<robot::RobotState>* trace) {
  if (!std::isfinite(sampling_s) || sampling_s <= 0.0 || sampling_s > 10.0) {
    throw InputError("sampling time " + std::to_string(sampling_s) + " s must be in (0, 10] s");
  }
  const int periods = std::max(1, static_cast<int>(std::lround(sampling_s / world_->dt())));
  for (int k = 0; k < periods; ++k) {
    controller_->step(*world_);
    recent_wrench_.col(recent_count_ % recent_wrench_.cols()) = world_->wrench();
    ++recent_count_;
    if (trace) trace->push_back(robot_state());
  }
  return observe();
}

PegState PegInCorner::observe() const {
  PegState s;
  const Eigen::Vector3d q = world_->q(), qd = world_->qd();
  s.segment<3>(kX) = robot::forward_kinematics(params_.arm, q);
  s.segment<3>(kXd) = robot::jacobian(params_.arm, q) * qd;
  const int n = std::min<int>(recent_count_, static_cast<int>(recent_wrench_.cols()));
  s.segment<3>(kFx) = n > 0 ? Eigen::Vector3d(recent_wrench_.leftCols(n).rowwise().mean())
                            : Eigen::Vector3d::Zero();
  return s;
}

// paper 001 §V.B: at the target all velocities and n_z are zero and α, f_x, f_y take
// their specified values.
bool PegInCorner::at_goal(const PegState& s) const {
  const PegInCornerParams& p = params_;
  return std::abs(s(kXd)) < p.velocity_tol_mps && std::abs(s(kYd)) < p.velocity_tol_mps &&
         std::abs(s(kAlphad)) < p.angular_velocity_tol_rps &&
         std::abs(s(kNz)) < p.moment_tol_nm &&
         std::abs(s(kAlpha) - p.target_alpha_rad) < p.alpha_tol_rad &&
         std::abs(s(kFx) + p.target_force_n) < p.force_tol_n &&
         std::abs(s(kFy) + p.target_force_n) < p.force_tol_n;
}

Eigen::Vector2d component_wall_gaps(const robot::ScaraParams& arm, const Eigen::Vector2d& corner,
                                    const Eigen::Vector3d& y) {
  require_finite(y, "tool pose y (x [m], y [m], alpha [rad])");
  return corner - y.head<2>() - component_reach(arm, y(2));
}

Eigen::Vector2d PegInCorner::wall_gaps(const Eigen::Vector3d& y) const {
  return component_wall_gaps(params_.arm, corner_, y);
}

robot::RobotState PegInCorner::robot_state() const {
  robot::RobotState r;
  r.utime = world_->utime();
  r.q = world_->q();
  r.qd = world_->qd();
  r.tau = world_->tau();
  r.y = world_->y();
  r.y_ref = controller_->y_ref();
  r.wrench = world_->wrench();
  r.holding = true;
  return r;
}

}  // namespace hrc::space
