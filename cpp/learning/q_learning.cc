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

void QTable::check_state(int state) const {
  if (state < 0 || state >= num_states()) {
    throw InputError("state " + std::to_string(state) + " out of range: the table has " +
                     std::to_string(num_states()) + " states (0.." +
                     std::to_string(num_states() - 1) + ")");
  }
}

void QTable::check_action(int action) const {
  if (action < 0 || action >= num_actions()) {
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
  epsilon_ = params_.epsilon_at(0);
  candidates_.reserve(num_actions);
}

double QLearning::update(int state, int action, double reward, int next_state,
                         bool terminal) {
  q_.check_state(state);
  q_.check_action(action);
  q_.check_state(next_state);
  if (!std::isfinite(reward)) {
    throw InputError("Q-learning reward is NaN or infinite; pass a finite reward");
  }
  // paper 000 eq. (3); paper 001 §IV.A
  const double bootstrap = terminal ? 0.0 : params_.gamma * q_.max_value(next_state);
  const double q = q_.value(state, action);
  const double td_error = reward + bootstrap - q;
  q_.set_value(state, action, q + params_.alpha * td_error);
  ++updates_;
  return td_error;
}

int QLearning::random_among(const std::vector<int>& candidates) {
  std::uniform_int_distribution<size_t> pick(0, candidates.size() - 1);
  return candidates[pick(rng_)];
}

int QLearning::select_action(int state) {
  q_.check_state(state);
  return choose(state, nullptr);
}

int QLearning::select_action(int state, const std::vector<bool>& allowed) {
  q_.check_state(state);
  q_.greedy_action(state, allowed);  // validates the mask
  return choose(state, &allowed);
}

int QLearning::choose(int state, const std::vector<bool>* allowed) {
  const int n = q_.num_actions();
  const auto ok = [allowed](int a) { return allowed == nullptr || (*allowed)[a]; };
  candidates_.clear();
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // paper 001 §IV.A: a random action with probability ε, otherwise the best one.
  if (unit(rng_) < epsilon_) {
    for (int a = 0; a < n; ++a) {
      if (ok(a)) candidates_.push_back(a);
    }
  } else {
    double best_q = -std::numeric_limits<double>::infinity();
    for (int a = 0; a < n; ++a) {
      if (!ok(a)) continue;
      const double v = q_.values()(state, a);
      if (v > best_q) {
        best_q = v;
        candidates_.clear();
      }
      if (v == best_q) candidates_.push_back(a);
    }
  }
  return candidates_.size() == 1 ? candidates_.front() : random_among(candidates_);
}

void QLearning::set_episodes(int64_t episodes) {
  if (episodes < 0) {
    throw InputError("episode count " + std::to_string(episodes) +
                     " is negative; pass 0 or more");
  }
  episodes_ = episodes;
  epsilon_ = params_.epsilon_at(episodes_);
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
