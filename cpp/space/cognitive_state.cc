#include "space/cognitive_state.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.h"

namespace hrc::space {

int VariableBins::bin(double v) const {
  const double b = std::floor((v - lo) / width);
  if (!(b > 0.0)) return 0;  // also NaN
  return b >= count - 1 ? count - 1 : static_cast<int>(b);
}

void VariableBins::validate() const {
  if (!std::isfinite(lo) || !std::isfinite(width) || width == 0.0 || count < 1) {
    throw ModelError("VariableBins(lo=" + std::to_string(lo) + ", width=" +
                     std::to_string(width) + ", count=" + std::to_string(count) +
                     "): lo and width must be finite, width non-zero, count >= 1");
  }
}

std::array<VariableBins, kNumStateVariables> peg_state_bins(const PegInCorner& env) {
  const PegInCornerParams& p = env.params();
  const Eigen::Vector3d c = env.contact_pose();
  const double dx = p.step_xy_m, da = p.step_alpha_rad;
  const int position_bins = p.free_cells + 3;  // free cells, contact, 2 past it
  const int alpha_bins = 2 * p.alpha_cells + 1;
  const int force_bins = p.press_cells + 2;
  const double unit_force = p.gains.k_p(0, 0) * dx;
  std::array<VariableBins, kNumStateVariables> b;
  b[kX] = {c.x() - (p.free_cells + 0.5) * dx, dx, position_bins};
  b[kY] = {c.y() - (p.free_cells + 0.5) * dx, dx, position_bins};
  b[kAlpha] = {c.z() - (p.alpha_cells + 0.5) * da, da, alpha_bins};
  // Velocities and the moment: −, ≈ 0, +, the middle class as wide as the goal's tolerance.
  const double v = 2.0 * p.velocity_tol_mps, w = 2.0 * p.angular_velocity_tol_rps;
  const double m = 2.0 * p.moment_tol_nm;
  b[kXd] = {-1.5 * v, v, 3};
  b[kYd] = {-1.5 * v, v, 3};
  b[kAlphad] = {-1.5 * w, w, 3};
  b[kFx] = {0.5 * unit_force, -unit_force, force_bins};
  b[kFy] = {0.5 * unit_force, -unit_force, force_bins};
  b[kNz] = {-1.5 * m, m, 3};
  return b;
}

int subspace_of(ContactClass cx, ContactClass cy) {
  // Rows: cx free, touching, pressing; columns: cy likewise (paper 001 Fig. 9).
  static constexpr int table[3][3] = {{1, 2, 5}, {3, 4, 7}, {6, 8, 9}};
  return table[static_cast<int>(cx)][static_cast<int>(cy)];
}

ContactCategorizer::ContactCategorizer(const PegInCorner& env, double touch_tol_m)
    : arm_(env.params().arm),
      corner_(env.corner()),
      force_threshold_n_(0.5 * env.params().gains.k_p(0, 0) * env.params().step_xy_m),
      touch_tol_m_(touch_tol_m) {
  if (!std::isfinite(touch_tol_m) || touch_tol_m < 0.0) {
    throw ModelError("ContactCategorizer touch_tol_m " + std::to_string(touch_tol_m) +
                     " must be finite and >= 0 [m]");
  }
}

std::array<ContactClass, 2> ContactCategorizer::classes(const PegState& s) const {
  const Eigen::Vector2d gaps = component_wall_gaps(arm_, corner_, s.segment<3>(kX));
  std::array<ContactClass, 2> out;
  for (int d = 0; d < 2; ++d) {
    const double pressing = -s(kFx + d);  // the wall pushes back along −x (−y)
    out[d] = pressing > force_threshold_n_ ? ContactClass::kPressing
             : gaps(d) <= touch_tol_m_     ? ContactClass::kTouching
                                           : ContactClass::kFree;
  }
  return out;
}

int ContactCategorizer::subspace(const PegState& s) const {
  const auto c = classes(s);
  return subspace_of(c[0], c[1]);
}

StateEncoder::StateEncoder(const PegInCorner& env, std::string name, double sampling_s)
    : name_(std::move(name)),
      sampling_s_(sampling_s),
      bins_(peg_state_bins(env)),
      categorizer_(env) {
  if (!std::isfinite(sampling_s) || sampling_s <= 0.0 || sampling_s > 10.0) {
    throw InputError("sampling time for learning " + std::to_string(sampling_s) +
                     " s must be in (0, 10] s");
  }
}

StateEncoder StateEncoder::from_variables(const PegInCorner& env,
                                          const std::vector<int>& variables, double sampling_s,
                                          const std::string& name) {
  if (variables.empty()) {
    throw InputError("a state representation needs at least one variable of (1) (0..8)");
  }
  StateEncoder e(env, name, sampling_s);
  std::array<bool, kNumStateVariables> seen{};
  double count = 1.0;
  for (int v : variables) {
    state_variable_name(v);  // range check
    if (seen[v]) {
      throw InputError(std::string("state variable ") + state_variable_name(v) +
                       " is listed twice: list each variable once");
    }
    seen[v] = true;
    count *= e.bins_[v].count;
  }
  if (count > 2.0e7) {
    throw InputError("the representation has " + std::to_string(count) +
                     " states, more than a Q table of 2e7 rows: use fewer variables");
  }
  e.variables_ = variables;
  e.num_states_ = static_cast<int>(count);
  return e;
}

StateEncoder StateEncoder::full(const PegInCorner& env) {
  return from_variables(env, {kX, kY, kAlpha, kXd, kYd, kAlphad, kFx, kFy, kNz},
                   env.params().full_sampling_s, "full");
}

StateEncoder StateEncoder::reduced(const PegInCorner& env) {
  return from_variables(env, {kX, kY, kAlpha, kFx, kFy}, env.params().settled_sampling_s,
                        "reduced");
}

StateEncoder StateEncoder::categorized(const PegInCorner& env) {
  StateEncoder e(env, "categorized", env.params().settled_sampling_s);
  e.categorized_ = true;
  e.variables_ = {kX, kY, kAlpha, kFx, kFy};
  e.num_states_ = 9 * e.bins_[kAlpha].count * e.bins_[kFx].count * e.bins_[kFy].count;
  return e;
}

int StateEncoder::encode(const PegState& s) const {
  if (categorized_) {
    const auto c = categorizer_.classes(s);
    const int ss = subspace_of(c[0], c[1]);
    const int fx = c[0] == ContactClass::kPressing ? bins_[kFx].bin(s(kFx)) : 0;
    const int fy = c[1] == ContactClass::kPressing ? bins_[kFy].bin(s(kFy)) : 0;
    return (((ss - 1) * bins_[kAlpha].count + bins_[kAlpha].bin(s(kAlpha))) * bins_[kFx].count +
            fx) * bins_[kFy].count + fy;
  }
  int index = 0;
  for (int v : variables_) index = index * bins_[v].count + bins_[v].bin(s(v));
  return index;
}

}  // namespace hrc::space
