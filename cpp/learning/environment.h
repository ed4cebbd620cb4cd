#pragma once
/// @file The environment a Q-learning episode loop runs against (paper 001 §IV.A: the
/// robot takes action a in state s, observes s′ and r), and a deterministic 3-D lattice
/// environment with blocked cells and goal cells, the form of re-planning cases 1–3.

#include <array>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace hrc::learning {

/// What one step of an environment returns.
struct StepResult {
  int next_state = 0;
  double reward = 0.0;
  bool done = false;  ///< the episode ended (the goal was reached)
};

/// A finite environment with discrete states and actions. An episode starts at reset()
/// and ends when step() returns done.
class Environment {
 public:
  virtual ~Environment() = default;
  virtual int num_states() const = 0;
  virtual int num_actions() const = 0;
  /// Starts an episode from a start state drawn with `rng`; returns it.
  virtual int reset(std::mt19937_64& rng) = 0;
  /// Puts the environment in `state` (used to check the greedy policy from every start).
  virtual void set_state(int state) = 0;
  /// Takes `action` in the current state.
  virtual StepResult step(int action) = 0;
  /// The states an episode may start from; convergence asks the greedy policy to reach
  /// the goal from each of them.
  virtual const std::vector<int>& start_states() const = 0;
  /// True if step() is a function of (state, action) alone (no randomness).
  virtual bool deterministic() const = 0;
};

/// A lattice of nx × ny × nz cells, state s = (ix · ny + iy) · nz + iz, with 6 actions:
/// a = 2·axis + (0 for −1, 1 for +1) moves one cell along x (axis 0), y (1) or z (2)
/// (paper 001 §IV.B: "one-step movements of discrete coordinates to the neighbor"). A
/// move off the lattice or into a blocked cell leaves the state unchanged (the arm stops
/// on contact) with reward 0; entering a goal cell gives `goal_reward` and ends the
/// episode. Episodes start uniformly among the free cells (neither blocked nor goals)
/// from which a goal can be reached; pockets walled off from every goal are left out.
class LatticeEnvironment final : public Environment {
 public:
  static constexpr int kNumActions = 6;

  /// `blocked_moves`, if not empty, has num_states × 6 entries: move a from s is blocked
  /// (the state stays) where entry s · 6 + a is true, e.g. a move that sweeps the arm
  /// through a thin body between two free cells; it must be symmetric (blocking s → t
  /// blocks t → s). Throws InputError for non-positive sizes, masks of the wrong size, a
  /// non-finite reward, no goal cell, or no start cell.
  LatticeEnvironment(const std::array<int, 3>& shape, std::vector<bool> blocked,
                     std::vector<bool> goal, double goal_reward = 10.0,
                     std::vector<bool> blocked_moves = {});

  int num_states() const override { return static_cast<int>(blocked_.size()); }
  int num_actions() const override { return kNumActions; }
  int reset(std::mt19937_64& rng) override;
  void set_state(int state) override;
  StepResult step(int action) override {  // inline: the episode loop's every step
    if (action < 0 || action >= kNumActions) bad_action(action);
    state_ = next_[static_cast<size_t>(state_) * kNumActions + action];  // state_ is valid
    const bool done = goal_[state_];
    return {state_, done ? goal_reward_ : 0.0, done};
  }
  const std::vector<int>& start_states() const override { return starts_; }
  bool deterministic() const override { return true; }

  /// The state `action` leads to from `state` (the state itself if the move is blocked).
  int neighbour(int state, int action) const;
  /// Lattice index (ix, iy, iz) of a state.
  std::array<int, 3> cell(int state) const;
  /// State of a lattice index; throws InputError if outside the lattice.
  int state_of(const std::array<int, 3>& cell) const;
  /// Fewest steps from each state to a goal (breadth-first search over neighbour), −1
  /// where no goal is reachable; 0 at goals.
  std::vector<int> distances_to_goal() const;

  const std::array<int, 3>& shape() const { return shape_; }
  bool blocked(int state) const { return blocked_.at(state); }
  bool goal(int state) const { return goal_.at(state); }
  int state() const { return state_; }

 private:
  std::array<int, 3> shape_;
  std::vector<bool> blocked_;
  std::vector<bool> goal_;
  std::vector<bool> blocked_moves_;
  std::vector<int> next_;  // neighbour of (s, a) at s · 6 + a, computed once
  std::vector<int> starts_;
  double goal_reward_;
  int state_ = 0;
  int move(int state, int action) const;
  [[noreturn]] static void bad_action(int action);
};

}  // namespace hrc::learning
