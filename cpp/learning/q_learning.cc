#include "learning/q_learning.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "common/error.h"

namespace hrc::learning {

namespace {

void check_sizes(int num_states, int num_actions) {
  if (num_states <= 0 || num_actions <= 0) {
    throw InputError("Q-table size " + std::to_string(num_states) + " states x " +
                     std::to_string(num_actions) +
                     " actions: both must be positive; pass the sizes of the state and "
                     "action spaces");
  }
}

}  // namespace

QTable::QTable(int num_states, int num_actions, double initial_value) {
  check_sizes(num_states, num_actions);
  if (!std::isfinite(initial_value)) {
    throw InputError("Q-table initial value is not finite; pass a finite number");
  }
  q_ = Eigen::MatrixXd::Constant(num_states, num_actions, initial_value);
}

QTable::QTable(const Eigen::Ref<const Eigen::MatrixXd>& values) {
  check_sizes(static_cast<int>(values.rows()), static_cast<int>(values.cols()));
  if (!values.allFinite()) {
    throw InputError("Q-table values contain NaN or infinity; every Q(s, a) must be finite");
  }
  q_ = values;
}

void QTable::bad_state(int state) const {
  {
    throw InputError("state " + std::to_string(state) + " out of range: the table has " +
                     std::to_string(num_states()) + " states (0.." +
                     std::to_string(num_states() - 1) + ")");
  }
}

void QTable::bad_action(int action) const {
  {
    throw InputError("action " + std::to_string(action) + " out of range: the table has " +
                     std::to_string(num_actions()) + " actions (0.." +
                     std::to_string(num_actions() - 1) + ")");
  }
}

double QTable::value(int state, int action) const {
  check_state(state);
  check_action(action);
  return q_(state, action);
}

void QTable::set_value(int state, int action, double value) {
  check_state(state);
  check_action(action);
  if (!std::isfinite(value)) {
    throw InputError("Q(" + std::to_string(state) + ", " + std::to_string(action) +
                     ") set to a non-finite value; pass a finite number");
  }
  q_(state, action) = value;
}

double QTable::max_value(int state) const {
  check_state(state);
  return q_.row(state).maxCoeff();
}

int QTable::greedy_action(int state) const {
  check_state(state);
  Eigen::Index best = 0;
  q_.row(state).maxCoeff(&best);  // first maximum: lowest index
  return static_cast<int>(best);
}

int QTable::greedy_action(int state, const std::vector<bool>& allowed) const {
  check_state(state);
  if (static_cast<int>(allowed.size()) != num_actions()) {
    throw InputError("action mask has " + std::to_string(allowed.size()) +
                     " entries; it needs one per action (" + std::to_string(num_actions()) +
                     ")");
  }
  int best = -1;
  for (int a = 0; a < num_actions(); ++a) {
    if (allowed[a] && (best < 0 || q_(state, a) > q_(state, best))) best = a;
  }
  if (best < 0) {
    throw InputError("action mask allows no action in state " + std::to_string(state) +
                     "; allow at least one");
  }
  return best;
}

std::vector<int> QTable::greedy_policy() const {
  std::vector<int> policy(num_states());
  for (int s = 0; s < num_states(); ++s) policy[s] = greedy_action(s);
  return policy;
}

void QLearningParams::validate() const {
  auto fail = [](const std::string& what) {
    throw ModelError("Q-learning parameter " + what);
  };
  if (!(alpha > 0.0 && alpha <= 1.0)) {
    fail("alpha = " + std::to_string(alpha) + " is out of range; use 0 < alpha <= 1");
  }
  if (!(gamma >= 0.0 && gamma <= 1.0)) {
    fail("gamma = " + std::to_string(gamma) + " is out of range; use 0 <= gamma <= 1");
  }
  if (!(epsilon_initial >= 0.0 && epsilon_initial <= 1.0)) {
    fail("epsilon_initial = " + std::to_string(epsilon_initial) +
         " is out of range; use 0 <= epsilon_initial <= 1");
  }
  if (!(epsilon_decay > 0.0 && epsilon_decay <= 1.0)) {
    fail("epsilon_decay = " + std::to_string(epsilon_decay) +
         " is out of range; use 0 < epsilon_decay <= 1 (1 keeps epsilon constant)");
  }
  if (!(epsilon_min >= 0.0 && epsilon_min <= epsilon_initial)) {
    fail("epsilon_min = " + std::to_string(epsilon_min) +
         " is out of range; use 0 <= epsilon_min <= epsilon_initial");
  }
}

double QLearningParams::epsilon_at(int64_t episodes) const {
  if (episodes < 0) {
    throw InputError("episode count " + std::to_string(episodes) + " is negative");
  }
  const double decayed =
      epsilon_initial * std::pow(epsilon_decay, static_cast<double>(episodes));
  return std::max(epsilon_min, decayed);
}

std::string QLearningParams::to_string() const {
  std::ostringstream os;
  os << "QLearningParams(alpha=" << alpha << ", gamma=" << gamma
     << ", epsilon_initial=" << epsilon_initial << ", epsilon_decay=" << epsilon_decay
     << ", epsilon_min=" << epsilon_min << ")";
  return os.str();
}

QLearning::QLearning(int num_states, int num_actions, const QLearningParams& params,
                     uint64_t seed, double initial_q)
    : params_(params), q_(num_states, num_actions, initial_q), rng_(seed) {
  params_.validate();
  set_episodes(0);
}

void QLearning::non_finite_reward() {
  throw InputError("Q-learning reward is NaN or infinite; pass a finite reward");
}

void QLearning::non_finite_q(int state, int action) {
  throw InputError("Q(" + std::to_string(state) + ", " + std::to_string(action) +
                   ") would become non-finite; the rewards are too large");
}

int QLearning::select_action(int state, const std::vector<bool>& allowed) {
  q_.check_state(state);
  q_.greedy_action(state, allowed);  // validates the mask
  return choose<0>(state, &allowed);
}

void QLearning::set_episodes(int64_t episodes) {
  if (episodes < 0) {
    throw InputError("episode count " + std::to_string(episodes) +
                     " is negative; pass 0 or more");
  }
  // Once ε < 2⁻³³ no later episode explores: ε never grows (decay ≤ 1, the floor fixed) and
  // pow's error (≤ 1 ulp) is far below the margin to 2⁻³², so ⌊ε · 2³²⌋ stays 0. Then ε
  // itself is computed only when asked (epsilon()), not with a pow every episode.
  const bool stays_greedy = explore_below_ == 0 && epsilon_episodes_ >= 0 &&
                            episodes >= epsilon_episodes_ && epsilon_ < 0x1p-33;
  episodes_ = episodes;
  if (stays_greedy) return;
  epsilon_ = params_.epsilon_at(episodes_);
  epsilon_episodes_ = episodes_;
  explore_below_ = static_cast<uint64_t>(epsilon_ * 0x1p32);  // exact: a power of two
}

void QLearning::set_num_updates(int64_t updates) {
  if (updates < 0) {
    throw InputError("update count " + std::to_string(updates) +
                     " is negative; pass 0 or more");
  }
  updates_ = updates;
}

void QLearning::set_q_table(const QTable& table) {
  if (table.num_states() != q_.num_states() || table.num_actions() != q_.num_actions()) {
    throw InputError("Q-table of " + std::to_string(table.num_states()) + " x " +
                     std::to_string(table.num_actions()) + " does not fit a learner of " +
                     std::to_string(q_.num_states()) + " states x " +
                     std::to_string(q_.num_actions()) + " actions");
  }
  q_ = table;
}

}  // namespace hrc::learning
