#pragma once
/// @file State representations for learning the peg-into-corner task (paper 001 §V.B–D):
/// the full state (1) discretised, any subset of its variables (the reduced state (3)
/// [x, y, α, f_x, f_y], or the one a state-variable finder chose), and the categorised
/// contact subspaces SS1…SS9 (Figs 9–10).

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "space/cognitive_env.h"

namespace hrc::space {

/// Bins of one variable: bin = clamp(floor((v − lo) / width), 0, count − 1). A negative
/// width counts from the other side (forces pressing into a wall are negative).
struct VariableBins {
  double lo = 0.0;
  double width = 1.0;
  int count = 1;

  int bin(double v) const;
  /// Throws ModelError for a zero or non-finite width, a non-finite lo or count < 1.
  void validate() const;
};

/// The bins of the nine variables of (1) for an environment: x, y in reference steps
/// around the contact pose (free cells, the contact and 2 past it, which a turned
/// component reaches), α in α steps, velocities and n_z in three classes (−, ≈ 0, +),
/// f_x, f_y in steps of K_P Δx from no force to press_cells + 1 steps.
std::array<VariableBins, kNumStateVariables> peg_state_bins(const PegInCorner& env);

/// Per-axis contact class of the component with wall X and wall Y.
enum class ContactClass : int { kFree = 0, kTouching = 1, kPressing = 2 };

/// Contact subspace SSn, n = 1…9 (paper 001 Fig. 9), from the contact classes (cx, cy)
/// of wall X and wall Y: SS1 free; SS2 touching Y; SS3 touching X; SS4 touching both
/// (the borders); SS5 pressing Y ("contact with the upper wall"); SS6 pressing X;
/// SS7 pressing Y, touching X; SS8 pressing X, touching Y; SS9 pressing both.
int subspace_of(ContactClass cx, ContactClass cy);

/// Categorises a measured state (1) into SS1…SS9: an axis is pressing when the wall's
/// force exceeds half a reference step's force (K_P Δx / 2), touching when the
/// component's gap to the wall is at most `touch_tol_m` [m], free otherwise.
class ContactCategorizer {
 public:
  explicit ContactCategorizer(const PegInCorner& env, double touch_tol_m = 0.002);
  /// The contact classes of wall X and wall Y.
  std::array<ContactClass, 2> classes(const PegState& s) const;
  /// The subspace SS1…SS9 (1…9).
  int subspace(const PegState& s) const;

 private:
  robot::ScaraParams arm_;
  Eigen::Vector2d corner_;
  double force_threshold_n_;
  double touch_tol_m_;
};

/// Maps a measured state (1) to a discrete learning state, with the sampling time for
/// learning that goes with the representation.
class StateEncoder {
 public:
  /// The listed variables of (1), each binned by peg_state_bins (paper 001 §V.B–C).
  /// Throws InputError for an empty list, a repeated or unknown index, or a bad
  /// sampling time.
  static StateEncoder from_variables(const PegInCorner& env, const std::vector<int>& variables,
                                     double sampling_s, const std::string& name);
  /// The full state (1), sampled at full_sampling_s (before the controller settles).
  static StateEncoder full(const PegInCorner& env);
  /// The reduced state (3) [x, y, α, f_x, f_y], sampled at settled_sampling_s.
  static StateEncoder reduced(const PegInCorner& env);
  /// The categorised state (paper 001 §V.D): the contact subspace SS1…SS9, α, and the
  /// forces of the walls being pressed (zero bin otherwise); x and y are left out
  /// because within a subspace the transitions do not depend on them. Sampled at
  /// settled_sampling_s.
  static StateEncoder categorized(const PegInCorner& env);

  /// The discrete state of `s` in [0, num_states).
  int encode(const PegState& s) const;
  int num_states() const { return num_states_; }
  double sampling_s() const { return sampling_s_; }
  const std::string& name() const { return name_; }
  /// The variables of (1) the encoder reads (the categorised one: α, f_x, f_y and,
  /// through the categoriser, x, y).
  const std::vector<int>& variables() const { return variables_; }
  /// The contact subspace of `s` (for every representation: what Fig. 10 counts).
  int subspace(const PegState& s) const { return categorizer_.subspace(s); }

 private:
  StateEncoder(const PegInCorner& env, std::string name, double sampling_s);

  std::string name_;
  double sampling_s_;
  bool categorized_ = false;
  std::vector<int> variables_;
  std::array<VariableBins, kNumStateVariables> bins_;
  ContactCategorizer categorizer_;
  int num_states_ = 1;
};

}  // namespace hrc::space
