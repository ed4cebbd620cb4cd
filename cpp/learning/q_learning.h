#pragma once
/// @file Tabular Q-learning with external rewards and an ε-greedy policy, shared by
/// paper 000 §V.B (learning from the worker's feedback) and paper 001 §IV.A (re-planning).

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "learning/xoshiro.h"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace hrc::learning {

/// max of x[0..N), as a pairwise tree (a short dependency chain for a fixed small N).
template <int N>
inline double max_of(const double* x) {
  if constexpr (N == 1) {
    return x[0];
  } else {
    const double left = max_of<N / 2>(x), right = max_of<N - N / 2>(x + N / 2);
    return left > right ? left : right;
  }
}

/// Bit a set where x[a] == v, for a in [0, N) (compared as doubles: NaN equals nothing).
template <int N>
inline uint64_t equal_mask(const double* x, double v) {
  static_assert(N > 0 && N <= 64, "a fixed count of 1..64");
  uint64_t mask = 0;
#if defined(__SSE2__)
  if constexpr (N % 2 == 0) {  // two lanes per compare
    const __m128d value = _mm_set1_pd(v);
    for (int a = 0; a < N; a += 2) {
      const int lanes = _mm_movemask_pd(_mm_cmpeq_pd(_mm_loadu_pd(x + a), value));
      mask |= static_cast<uint64_t>(lanes) << a;
    }
    return mask;
  }
#endif
  for (int a = 0; a < N; ++a) mask |= static_cast<uint64_t>(x[a] == v) << a;
  return mask;
}

/// For each mask m of N bits: index[m][k], the k-th lowest set bit (k below count[m]),
/// and count[m], the number of set bits; built at compile time.
template <int N>
struct SetBits {
  signed char index[1 << N][N] = {};
  signed char count[1 << N] = {};
  constexpr SetBits() {
    for (int m = 0; m < (1 << N); ++m) {
      for (int bit = 0; bit < N; ++bit) {
        if ((m >> bit) & 1) index[m][count[m]++] = static_cast<signed char>(bit);
      }
    }
  }
};
/// Fixed action counts up to this choose through a SetBits table (2.3 KiB at most).
inline constexpr int kMaxTabledActions = 8;
template <int N>
inline constexpr SetBits<N> kSetBits{};

/// A table of action values Q(s, a): num_states rows × num_actions columns, stored row
/// by row (a state's actions contiguous: one step reads one row).
class QTable {
 public:
  using Values = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

  /// A table of the given size with every entry set to `initial_value`.
  /// Throws InputError unless both sizes are positive and the value is finite.
  QTable(int num_states, int num_actions, double initial_value = 0.0);

  /// A table holding a copy of `values` (states × actions). Throws InputError for an
  /// empty matrix or any non-finite entry.
  explicit QTable(const Eigen::Ref<const Eigen::MatrixXd>& values);

  int num_states() const { return static_cast<int>(q_.rows()); }
  int num_actions() const { return static_cast<int>(q_.cols()); }

  /// Q(s, a). Throws InputError for an index out of range.
  double value(int state, int action) const;
  /// Sets Q(s, a). Throws InputError for an index out of range or a non-finite value.
  void set_value(int state, int action, double value);

  /// max_a Q(s, a).
  double max_value(int state) const;
  /// argmax_a Q(s, a); ties go to the lowest action index (deterministic).
  int greedy_action(int state) const;
  /// The greedy action among the actions with `allowed[a]` true (size num_actions);
  /// ties to the lowest index. Throws InputError if the mask has the wrong size or
  /// allows nothing.
  int greedy_action(int state, const std::vector<bool>& allowed) const;
  /// The greedy action of every state (deterministic ties as above).
  std::vector<int> greedy_policy() const;

  /// All values, states × actions (assigns to an Eigen::MatrixXd like any matrix).
  const Values& values() const { return q_; }
  /// Q(s, ·) without the range check (the caller checked `state`).
  const double* row(int state) const { return q_.data() + static_cast<size_t>(state) * q_.cols(); }
  /// max_a Q(s, a) without the range check. kActions > 0: the table has that many
  /// actions (known at compile time, e.g. the lattice's 6); 0: num_actions().
  template <int kActions = 0>
  double row_max(int state) const {
    const double* x = row(state);
    if constexpr (kActions > 0) {
      return max_of<kActions>(x);
    } else {
      double best = x[0];
      for (Eigen::Index a = 1; a < q_.cols(); ++a) best = x[a] > best ? x[a] : best;
      return best;
    }
  }
  /// greedy_action(state) without the range check, for a table of kActions ≤ 64 actions:
  /// the lowest set bit of the tied-for-best mask, with no data-dependent branch.
  template <int kActions>
  int greedy_action_of(int state) const {
    static_assert(kActions > 0 && kActions <= 64, "a fixed action count of 1..64");
    const double* x = row(state);
    const double best = max_of<kActions>(x);
    uint64_t tied = 0;
    for (int a = 0; a < kActions; ++a) tied |= static_cast<uint64_t>(x[a] == best) << a;
    return __builtin_ctzll(tied);
  }

  /// Throw InputError for an index out of range (inline: they guard every step).
  void check_state(int state) const {
    if (state < 0 || state >= num_states()) bad_state(state);
  }
  void check_action(int action) const {
    if (action < 0 || action >= num_actions()) bad_action(action);
  }

 private:
  [[noreturn]] void bad_state(int state) const;
  [[noreturn]] void bad_action(int action) const;
  friend class QLearning;  // its update writes Q(s, a) after checking s and a once
  Values q_;
};

/// Parameters of Q-learning. Defaults are paper 001 §IV.A (α = 0.1, γ = 0.6, ε = 0.1
/// initially and reduced gradually until the policy is deterministic).
struct QLearningParams {
  double alpha = 0.1;            ///< learning rate, 0 < α ≤ 1 [-]
  double gamma = 0.6;            ///< discount rate, 0 ≤ γ ≤ 1 [-]
  double epsilon_initial = 0.1;  ///< ε of the first episode, 0 ≤ ε ≤ 1 [-]
  double epsilon_decay = 0.99;   ///< ε is multiplied by this per episode, 0 < d ≤ 1 [-]
  double epsilon_min = 0.0;      ///< ε never falls below this, 0 ≤ min ≤ initial [-]

  /// Throws ModelError naming the first parameter out of range and its valid range.
  void validate() const;
  /// ε after `episodes` completed episodes: max(min, initial · decay^episodes).
  double epsilon_at(int64_t episodes) const;
  std::string to_string() const;
};

/// Tabular Q-learning: Q ← Q + α (R + γ max_a' Q(s′, a′) − Q), paper 000 eq. (3), the
/// same update as paper 001 §IV.A written as (1 − α) Q + α [r + γ max Q]. Rewards come
/// from outside (the worker's feedback, or the environment); exploration is ε-greedy
/// with a seeded xoshiro256++ (one draw per action choice).
class QLearning {
 public:
  /// Throws InputError for non-positive sizes, ModelError for invalid parameters.
  QLearning(int num_states, int num_actions, const QLearningParams& params,
            uint64_t seed, double initial_q = 0.0);

  /// One update of Q(s, a) after taking `action` in `state`, receiving `reward` and
  /// arriving in `next_state`. On a terminal transition the target is the reward alone
  /// (no bootstrap; next_state is still range-checked). Returns the TD error
  /// R + γ max Q(s′) − Q(s, a) before the update. Throws InputError for indices out of
  /// range or a non-finite reward.
  double update(int state, int action, double reward, int next_state, bool terminal = false) {
    return update_of<0>(state, action, reward, next_state, terminal);
  }
  /// update() for a table known to have kActions actions (0: any; the episode loop passes
  /// the lattice's 6 so that max_a Q(s′, a) is an unrolled tree). The same arithmetic.
  template <int kActions>
  inline double update_of(int state, int action, double reward, int next_state,
                          bool terminal = false);
  /// update() given `next_max` = max_a Q(next_state, a) (unused when terminal), which the
  /// caller may already know: the episode loop computes each row's max once.
  inline double update_given_max(int state, int action, double reward, int next_state,
                                 bool terminal, double next_max);

  /// ε-greedy choice (paper 001 §IV.A): with probability ε a uniformly random action,
  /// otherwise a greedy action with ties broken uniformly at random. One draw of the
  /// seeded engine per call: the same seed and calls give the same actions.
  int select_action(int state) { return select_action_of<0>(state); }
  /// select_action(state) for a table known to have kActions actions (0: any), as above.
  template <int kActions>
  int select_action_of(int state) {
    q_.check_state(state);
    return choose<kActions>(state, nullptr);
  }
  /// select_action_of given `greedy` = greedy_action(state), which the caller tracks (the
  /// episode loop): the same choice and draw, without a max over the row.
  /// `draws` is the engine to draw from: engine() itself, or a copy the caller holds (in
  /// registers, across a loop) and puts back.
  template <int kActions>
  int select_action_given_greedy(int state, int greedy, Xoshiro256pp& draws) {
    q_.check_state(state);
    q_.check_action(greedy);
    return choose<kActions>(state, nullptr, greedy, &draws);
  }
  /// The engine of the ε-greedy draws.
  Xoshiro256pp& engine() { return rng_; }
  /// The same restricted to the actions with `allowed[a]` true (size num_actions).
  int select_action(int state, const std::vector<bool>& allowed);

  /// The greedy action (paper 000 §V.B "the policy is to use the greedy policy"),
  /// ties to the lowest index.
  int greedy_action(int state) const { return q_.greedy_action(state); }

  /// Marks the end of an episode: ε decays once (QLearningParams::epsilon_at).
  void end_episode() { set_episodes(episodes_ + 1); }
  /// Episodes completed so far.
  int64_t episodes() const { return episodes_; }
  /// Sets the number of completed episodes (e.g. after loading a saved table).
  void set_episodes(int64_t episodes);
  /// The current exploration rate [-].
  double epsilon() const {
    return episodes_ == epsilon_episodes_ ? epsilon_ : params_.epsilon_at(episodes_);
  }
  /// Updates done so far.
  int64_t num_updates() const { return updates_; }
  /// Sets the update count (e.g. after loading a saved table).
  void set_num_updates(int64_t updates);

  const QLearningParams& params() const { return params_; }
  const QTable& q_table() const { return q_; }
  /// Replaces the table (e.g. one loaded from a file); the size must match.
  void set_q_table(const QTable& table);

 private:
  template <int kActions>
  inline int choose(int state, const std::vector<bool>* allowed,
                    int known_greedy = -1, Xoshiro256pp* draws = nullptr);
  // Out of line, so that update() stays small enough to inline.
  [[noreturn]] static void non_finite_reward();
  [[noreturn]] static void non_finite_q(int state, int action);

  QLearningParams params_;
  QTable q_;
  Xoshiro256pp rng_;
  int64_t episodes_ = 0;
  double epsilon_ = 0.0;            // params_.epsilon_at(epsilon_episodes_)
  int64_t epsilon_episodes_ = -1;   // the episode count epsilon_ is of (-1: none yet)
  uint64_t explore_below_ = 0;      // ⌊ε · 2³²⌋: explore when a draw's high half is below
  int64_t updates_ = 0;
};

// Inline: the episode loop calls these every step.

template <int kActions>
inline double QLearning::update_of(int state, int action, double reward, int next_state,
                                   bool terminal) {
  q_.check_state(state);  // all three before the row max reads row next_state
  q_.check_action(action);
  q_.check_state(next_state);
  return update_given_max(state, action, reward, next_state, terminal,
                          terminal ? 0.0 : q_.row_max<kActions>(next_state));
}

inline double QLearning::update_given_max(int state, int action, double reward,
                                          int next_state, bool terminal, double next_max) {
  q_.check_state(state);
  q_.check_action(action);
  q_.check_state(next_state);
  if (!std::isfinite(reward)) {
    non_finite_reward();
  }
  // paper 000 eq. (3); paper 001 §IV.A
  const double bootstrap = terminal ? 0.0 : params_.gamma * next_max;
  double& q = q_.q_(state, action);  // indices checked above
  const double td_error = reward + bootstrap - q;
  const double updated = q + params_.alpha * td_error;
  if (!std::isfinite(updated)) {
    non_finite_q(state, action);
  }
  q = updated;
  ++updates_;
  return td_error;
}

template <int kActions>
inline int QLearning::choose(int state, const std::vector<bool>* allowed,
                             int known_greedy, Xoshiro256pp* draws) {
  const int n = kActions > 0 ? kActions : q_.num_actions();
  const double* row = q_.q_.data() + static_cast<size_t>(state) * n;
  const auto ok = [allowed](int a) { return allowed == nullptr || (*allowed)[a]; };
  // paper 001 §IV.A: a random action with probability ε, otherwise the best one. The
  // candidates are the allowed actions, or those of them with the greatest Q(s, ·). One
  // draw: its high 32 bits decide exploration, its low 32 bits pick the candidate
  // (⌊low · count / 2³²⌋, Lemire's multiply-shift), so no branch waits on a second draw.
  const uint64_t draw = draws != nullptr ? (*draws)() : rng_();
  const bool explore = (draw >> 32) < explore_below_;
  const uint64_t low = draw & 0xffffffffULL;
  if constexpr (kActions > 0 && kActions <= kMaxTabledActions) {
    if (allowed == nullptr) {  // the episode loop's case: a few compares and two loads
      // Branches, not selects: ε falls fast and the greedy action soon stands alone, so
      // both are well predicted, and the common case (the greedy action) needs no compare.
      if (__builtin_expect(explore, 0)) return static_cast<int>((low * kActions) >> 32);
      const double best = known_greedy >= 0 ? row[known_greedy] : q_.row_max<kActions>(state);
      const uint64_t tied = equal_mask<kActions>(row, best);
      // One candidate: the lowest-index greedy action (pick 0 of 1, whatever the draw).
      if (known_greedy >= 0 && __builtin_expect((tied & (tied - 1)) == 0, 1)) {
        return known_greedy;
      }
      const uint64_t count = static_cast<uint64_t>(kSetBits<kActions>.count[tied]);
      return kSetBits<kActions>.index[tied][(low * count) >> 32];
    }
  }
  constexpr double kNone = -std::numeric_limits<double>::infinity();
  double best = kNone;
  if (known_greedy >= 0 && allowed == nullptr) {
    best = row[known_greedy];
  } else if (kActions > 0 && allowed == nullptr) {
    best = q_.row_max<kActions>(state);
  } else {
    for (int a = 0; a < n; ++a) {
      const double v = ok(a) ? row[a] : kNone;
      best = v > best ? v : best;
    }
  }
  if (n <= 64) {  // candidates as bits: the pick-th set bit, without data-dependent jumps
    uint64_t allowed_bits = 0, tied_bits = 0;
    int allowed_count = 0, tied_count = 0;
    for (int a = 0; a < n; ++a) {
      const bool is_ok = ok(a);
      const bool tied = is_ok && row[a] == best;
      allowed_bits |= static_cast<uint64_t>(is_ok) << a;
      tied_bits |= static_cast<uint64_t>(tied) << a;
      allowed_count += is_ok;
      tied_count += tied;
    }
    uint64_t candidates = explore ? allowed_bits : tied_bits;
    const uint64_t count = static_cast<uint64_t>(explore ? allowed_count : tied_count);
    const uint64_t pick = (low * count) >> 32;
    if constexpr (kActions > 0) {  // a fixed number of conditional moves, no loop to guess
      for (uint64_t k = 0; k + 1 < static_cast<uint64_t>(kActions); ++k) {
        candidates = k < pick ? candidates & (candidates - 1) : candidates;
      }
    } else {
      for (uint64_t k = 0; k < pick; ++k) candidates &= candidates - 1;
    }
    return __builtin_ctzll(candidates);  // not 0: select_action checked an allowed action
  }
  int count = 0;
  for (int a = 0; a < n; ++a) count += ok(a) && (explore || row[a] == best);
  int pick = static_cast<int>((low * static_cast<uint64_t>(count)) >> 32);
  for (int a = 0; a < n; ++a) {
    if (ok(a) && (explore || row[a] == best) && pick-- == 0) return a;
  }
  return -1;  // not reached: select_action checked that an action is allowed
}

}  // namespace hrc::learning
