#include "learning/environment.h"

#include <cmath>
#include <deque>

#include "common/error.h"

namespace hrc::learning {

LatticeEnvironment::LatticeEnvironment(const std::array<int, 3>& shape,
                                       std::vector<bool> blocked, std::vector<bool> goal,
                                       double goal_reward, std::vector<bool> blocked_moves)
    : shape_(shape), blocked_(std::move(blocked)), goal_(std::move(goal)),
      blocked_moves_(std::move(blocked_moves)), goal_reward_(goal_reward) {
  if (shape[0] < 1 || shape[1] < 1 || shape[2] < 1) {
    throw InputError("lattice shape must be positive in every axis");
  }
  const size_t n = static_cast<size_t>(shape[0]) * shape[1] * shape[2];
  if (blocked_.size() != n || goal_.size() != n) {
    throw InputError("blocked and goal masks need " + std::to_string(n) +
                     " entries (nx * ny * nz); got " + std::to_string(blocked_.size()) +
                     " and " + std::to_string(goal_.size()));
  }
  if (!std::isfinite(goal_reward)) throw InputError("goal reward is not finite");
  if (!blocked_moves_.empty() && blocked_moves_.size() != n * kNumActions) {
    throw InputError("blocked_moves needs num_states * 6 = " + std::to_string(n * kNumActions) +
                     " entries (or none); got " + std::to_string(blocked_moves_.size()));
  }
  bool any_goal = false;
  for (size_t s = 0; s < n; ++s) {
    if (goal_[s] && blocked_[s]) {
      throw InputError("state " + std::to_string(s) + " is both a goal and blocked");
    }
    any_goal |= goal_[s];
  }
  if (!any_goal) throw InputError("the lattice has no goal cell: mark at least one");
  next_.resize(n * kNumActions);
  for (size_t s = 0; s < n; ++s) {
    for (int a = 0; a < kNumActions; ++a) next_[s * kNumActions + a] = move(static_cast<int>(s), a);
  }
  const std::vector<int> dist = distances_to_goal();
  for (size_t s = 0; s < n; ++s) {
    if (!goal_[s] && !blocked_[s] && dist[s] > 0) starts_.push_back(static_cast<int>(s));
  }
  if (starts_.empty()) {
    throw InputError("the lattice has no free cell from which a goal can be reached");
  }
  state_ = starts_.front();
}

int LatticeEnvironment::reset(std::mt19937_64& rng) {
  std::uniform_int_distribution<size_t> pick(0, starts_.size() - 1);
  state_ = starts_[pick(rng)];
  return state_;
}

void LatticeEnvironment::set_state(int state) {
  if (state < 0 || state >= num_states()) {
    throw InputError("state " + std::to_string(state) + " is outside [0, " +
                     std::to_string(num_states()) + ")");
  }
  state_ = state;
}

std::array<int, 3> LatticeEnvironment::cell(int state) const {
  return {state / (shape_[1] * shape_[2]), (state / shape_[2]) % shape_[1], state % shape_[2]};
}

int LatticeEnvironment::state_of(const std::array<int, 3>& c) const {
  for (int k = 0; k < 3; ++k) {
    if (c[k] < 0 || c[k] >= shape_[k]) throw InputError("lattice index outside the lattice");
  }
  return (c[0] * shape_[1] + c[1]) * shape_[2] + c[2];
}

int LatticeEnvironment::neighbour(int state, int action) const {
  if (action < 0 || action >= kNumActions) bad_action(action);
  if (state < 0 || state >= num_states()) {
    throw InputError("state " + std::to_string(state) + " is outside [0, " +
                     std::to_string(num_states()) + ")");
  }
  return next_[static_cast<size_t>(state) * kNumActions + action];
}

int LatticeEnvironment::move(int state, int action) const {
  if (!blocked_moves_.empty() &&
      blocked_moves_[static_cast<size_t>(state) * kNumActions + action]) {
    return state;
  }
  std::array<int, 3> c = cell(state);
  const int axis = action / 2;
  c[axis] += action % 2 ? 1 : -1;
  if (c[axis] < 0 || c[axis] >= shape_[axis]) return state;
  const int next = (c[0] * shape_[1] + c[1]) * shape_[2] + c[2];
  return blocked_[next] ? state : next;
}

void LatticeEnvironment::bad_action(int action) {
  throw InputError("action " + std::to_string(action) + " must be in [0, 6)");
}

std::vector<int> LatticeEnvironment::distances_to_goal() const {
  // Moves are symmetric between free cells, so a search backwards from the goals is a
  // search over neighbour().
  std::vector<int> dist(num_states(), -1);
  std::deque<int> frontier;
  for (int s = 0; s < num_states(); ++s) {
    if (goal_[s]) {
      dist[s] = 0;
      frontier.push_back(s);
    }
  }
  while (!frontier.empty()) {
    const int s = frontier.front();
    frontier.pop_front();
    for (int a = 0; a < kNumActions; ++a) {
      const int t = neighbour(s, a);
      if (t != s && dist[t] < 0) {
        dist[t] = dist[s] + 1;
        frontier.push_back(t);
      }
    }
  }
  return dist;
}

}  // namespace hrc::learning
