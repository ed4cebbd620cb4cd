#include "learning/mdp.h"

#include <cmath>
#include <limits>
#include <sstream>

#include "common/error.h"

namespace hrc::learning {

namespace {

constexpr double kRowTolerance = 1e-9;

void check_gamma(double gamma) {
  if (!(gamma >= 0.0 && gamma <= 1.0)) {
    throw ModelError("discount factor gamma = " + std::to_string(gamma) +
                     " is out of range; use 0 <= gamma <= 1");
  }
}

void check_iteration(double tolerance, int max_iterations) {
  if (!(tolerance > 0.0) || !std::isfinite(tolerance)) {
    throw ModelError("tolerance = " + std::to_string(tolerance) +
                     " must be a positive finite number");
  }
  if (max_iterations <= 0) {
    throw ModelError("max_iterations = " + std::to_string(max_iterations) +
                     " must be positive");
  }
}

[[noreturn]] void not_converged(const char* what, int max_iterations, double residual,
                                double tolerance) {
  std::ostringstream os;
  os << what << " did not converge in " << max_iterations << " sweeps (residual "
     << residual << " > tolerance " << tolerance
     << "); with gamma = 1 every policy must reach a terminal state — use gamma < 1 or "
        "raise max_iterations";
  throw ModelError(os.str());
}

}  // namespace

std::string Transition::to_string() const {
  std::ostringstream os;
  os << "Transition(state=" << state << ", action=" << action << ", reward=" << reward
     << ", next_state=" << next_state << ")";
  return os.str();
}

Mdp::Mdp(int num_states, int num_actions)
    : num_states_(num_states), num_actions_(num_actions) {
  if (num_states <= 0 || num_actions <= 0) {
    throw InputError("MDP size " + std::to_string(num_states) + " states x " +
                     std::to_string(num_actions) + " actions: both must be positive");
  }
  p_.assign(num_actions, Eigen::MatrixXd::Zero(num_states, num_states));
  r_.assign(num_actions, Eigen::MatrixXd::Zero(num_states, num_states));
  n_.assign(num_actions,
            Eigen::Matrix<int64_t, Eigen::Dynamic, Eigen::Dynamic>::Zero(num_states,
                                                                          num_states));
}

Mdp::Mdp(std::vector<Eigen::MatrixXd> transition, std::vector<Eigen::MatrixXd> reward)
    : num_states_(0), num_actions_(static_cast<int>(transition.size())) {
  if (transition.empty()) {
    throw ModelError("MDP needs at least one action: pass one transition matrix per action");
  }
  if (reward.size() != transition.size()) {
    throw ModelError("MDP has " + std::to_string(transition.size()) +
                     " transition matrices but " + std::to_string(reward.size()) +
                     " reward matrices; pass one of each per action");
  }
  num_states_ = static_cast<int>(transition[0].rows());
  if (num_states_ <= 0) throw ModelError("MDP transition matrices are empty");
  for (int a = 0; a < num_actions_; ++a) {
    for (const auto* m : {&transition[a], &reward[a]}) {
      if (m->rows() != num_states_ || m->cols() != num_states_) {
        throw ModelError("MDP matrix for action " + std::to_string(a) + " is " +
                         std::to_string(m->rows()) + " x " + std::to_string(m->cols()) +
                         "; every P[a] and R[a] must be " + std::to_string(num_states_) +
                         " x " + std::to_string(num_states_) + " (states x states)");
      }
    }
  }
  p_ = std::move(transition);
  r_ = std::move(reward);
  n_.assign(num_actions_,
            Eigen::Matrix<int64_t, Eigen::Dynamic, Eigen::Dynamic>::Zero(num_states_,
                                                                          num_states_));
  validate();
}

Mdp Mdp::from_experience(const std::vector<Transition>& transitions, int num_states,
                         int num_actions) {
  Mdp mdp(num_states, num_actions);
  for (size_t i = 0; i < transitions.size(); ++i) {
    const Transition& t = transitions[i];
    try {
      mdp.check_state(t.state);
      mdp.check_action(t.action);
      mdp.check_state(t.next_state);
    } catch (const InputError& e) {
      throw InputError("transition " + std::to_string(i) + ": " + e.what());
    }
    if (!std::isfinite(t.reward)) {
      throw InputError("transition " + std::to_string(i) +
                       " has a NaN or infinite reward; drop or fix it");
    }
    mdp.n_[t.action](t.state, t.next_state) += 1;
    mdp.r_[t.action](t.state, t.next_state) += t.reward;  // sum now, mean below
  }
  for (int a = 0; a < num_actions; ++a) {
    for (int s = 0; s < num_states; ++s) {
      const int64_t total = mdp.n_[a].row(s).sum();
      if (total == 0) continue;
      for (int s2 = 0; s2 < num_states; ++s2) {
        const int64_t n = mdp.n_[a](s, s2);
        mdp.p_[a](s, s2) = static_cast<double>(n) / static_cast<double>(total);
        if (n > 0) mdp.r_[a](s, s2) /= static_cast<double>(n);
      }
    }
  }
  return mdp;
}

void Mdp::check_state(int state) const {
  if (state < 0 || state >= num_states_) {
    throw InputError("state " + std::to_string(state) + " out of range: the MDP has " +
                     std::to_string(num_states_) + " states (0.." +
                     std::to_string(num_states_ - 1) + ")");
  }
}

void Mdp::check_action(int action) const {
  if (action < 0 || action >= num_actions_) {
    throw InputError("action " + std::to_string(action) + " out of range: the MDP has " +
                     std::to_string(num_actions_) + " actions (0.." +
                     std::to_string(num_actions_ - 1) + ")");
  }
}

void Mdp::set_transition(int state, int action, int next_state, double probability,
                         double reward) {
  check_state(state);
  check_action(action);
  check_state(next_state);
  if (!std::isfinite(probability) || probability < 0.0 || probability > 1.0) {
    throw InputError("P(" + std::to_string(next_state) + " | " + std::to_string(state) +
                     ", " + std::to_string(action) + ") = " + std::to_string(probability) +
                     " is not a probability; use a number in [0, 1]");
  }
  if (!std::isfinite(reward)) {
    throw InputError("R(" + std::to_string(state) + ", " + std::to_string(action) + ", " +
                     std::to_string(next_state) + ") is not finite; use a finite reward");
  }
  p_[action](state, next_state) = probability;
  r_[action](state, next_state) = reward;
}

double Mdp::probability(int state, int action, int next_state) const {
  check_state(state);
  check_action(action);
  check_state(next_state);
  return p_[action](state, next_state);
}

double Mdp::reward(int state, int action, int next_state) const {
  check_state(state);
  check_action(action);
  check_state(next_state);
  return r_[action](state, next_state);
}

int64_t Mdp::count(int state, int action, int next_state) const {
  check_state(state);
  check_action(action);
  check_state(next_state);
  return n_[action](state, next_state);
}

int64_t Mdp::count(int state, int action) const {
  check_state(state);
  check_action(action);
  return n_[action].row(state).sum();
}

bool Mdp::available(int state, int action) const {
  check_state(state);
  check_action(action);
  return std::abs(p_[action].row(state).sum() - 1.0) <= kRowTolerance;
}

bool Mdp::terminal(int state) const {
  for (int a = 0; a < num_actions_; ++a) {
    if (available(state, a)) return false;
  }
  return true;
}

double Mdp::expected_reward(int state, int action) const {
  check_state(state);
  check_action(action);
  return p_[action].row(state).dot(r_[action].row(state));
}

const Eigen::MatrixXd& Mdp::transition_matrix(int action) const {
  check_action(action);
  return p_[action];
}

const Eigen::MatrixXd& Mdp::reward_matrix(int action) const {
  check_action(action);
  return r_[action];
}

void Mdp::validate() const {
  for (int a = 0; a < num_actions_; ++a) {
    if (!p_[a].allFinite() || (p_[a].array() < 0.0).any()) {
      throw ModelError("MDP transition matrix of action " + std::to_string(a) +
                       " has a negative, NaN or infinite probability");
    }
    if (!r_[a].allFinite()) {
      throw ModelError("MDP reward matrix of action " + std::to_string(a) +
                       " has a NaN or infinite reward");
    }
    for (int s = 0; s < num_states_; ++s) {
      const double sum = p_[a].row(s).sum();
      if (std::abs(sum) > kRowTolerance && std::abs(sum - 1.0) > kRowTolerance) {
        throw ModelError("MDP row P(. | s=" + std::to_string(s) + ", a=" +
                         std::to_string(a) + ") sums to " + std::to_string(sum) +
                         "; it must sum to 1 (available) or 0 (unavailable)");
      }
    }
  }
}

Eigen::MatrixXd q_from_value(const Mdp& mdp, const Eigen::Ref<const Eigen::VectorXd>& value,
                             double gamma) {
  check_gamma(gamma);
  if (value.size() != mdp.num_states()) {
    throw InputError("value vector has " + std::to_string(value.size()) +
                     " entries; the MDP has " + std::to_string(mdp.num_states()) +
                     " states");
  }
  Eigen::MatrixXd q(mdp.num_states(), mdp.num_actions());
  for (int a = 0; a < mdp.num_actions(); ++a) {
    const Eigen::MatrixXd& p = mdp.transition_matrix(a);
    const Eigen::MatrixXd& r = mdp.reward_matrix(a);
    // paper 000 eq. (2): Q(s,a) = Σ_s′ P(s′|s,a) [R(s,a,s′) + γ V(s′)]
    const Eigen::VectorXd expected_r = p.cwiseProduct(r).rowwise().sum();
    q.col(a) = expected_r + gamma * (p * value);
    for (int s = 0; s < mdp.num_states(); ++s) {
      if (!mdp.available(s, a)) q(s, a) = std::numeric_limits<double>::quiet_NaN();
    }
  }
  return q;
}

namespace {

/// What a Bellman sweep needs, computed once: expected rewards and availability.
struct SweepModel {
  explicit SweepModel(const Mdp& mdp)
      : mdp(mdp),
        expected_r(mdp.num_states(), mdp.num_actions()),
        available(mdp.num_states(), mdp.num_actions()),
        stacked(static_cast<Eigen::Index>(mdp.num_actions()) * mdp.num_states(),
                mdp.num_states()),
        pv(stacked.rows()) {
    const int ns = mdp.num_states();
    for (int a = 0; a < mdp.num_actions(); ++a) {
      const Eigen::MatrixXd& p = mdp.transition_matrix(a);
      stacked.middleRows(static_cast<Eigen::Index>(a) * ns, ns) = p;
      expected_r.col(a) = p.cwiseProduct(mdp.reward_matrix(a)).rowwise().sum();
      for (int s = 0; s < mdp.num_states(); ++s) available(s, a) = mdp.available(s, a);
    }
  }

  /// paper 000 eq. (2) for every (s, a); entries of unavailable actions are meaningless.
  void q(const Eigen::VectorXd& v, double gamma, Eigen::MatrixXd* out) {
    pv.noalias() = stacked * v;  // one product for all actions: Σ_s′ P(s′|s,a) V(s′)
    const Eigen::Map<const Eigen::MatrixXd> pv_sa(pv.data(), mdp.num_states(),
                                                  mdp.num_actions());
    out->noalias() = expected_r + gamma * pv_sa;
  }

  /// V(s) = max over available actions, 0 for terminal states; fills policy if given.
  void greedy(const Eigen::MatrixXd& q, Eigen::VectorXd* v, std::vector<int>* policy) const {
    for (int s = 0; s < mdp.num_states(); ++s) {
      int best = -1;
      for (int a = 0; a < mdp.num_actions(); ++a) {
        if (available(s, a) && (best < 0 || q(s, a) > q(s, best))) best = a;
      }
      (*v)(s) = best >= 0 ? q(s, best) : 0.0;
      if (policy) (*policy)[s] = best;
    }
  }

  const Mdp& mdp;
  Eigen::MatrixXd expected_r;
  Eigen::Array<bool, Eigen::Dynamic, Eigen::Dynamic> available;
  Eigen::MatrixXd stacked;  ///< P[0]; P[1]; … as (actions · states) × states
  Eigen::VectorXd pv;       ///< scratch: stacked · V
};

}  // namespace

ValueIterationResult value_iteration(const Mdp& mdp, double gamma, double tolerance,
                                     int max_iterations) {
  check_gamma(gamma);
  check_iteration(tolerance, max_iterations);
  mdp.validate();
  SweepModel model(mdp);
  ValueIterationResult result;
  Eigen::VectorXd v = Eigen::VectorXd::Zero(mdp.num_states());
  Eigen::VectorXd v_next(mdp.num_states());
  Eigen::MatrixXd q(mdp.num_states(), mdp.num_actions());
  double residual = std::numeric_limits<double>::infinity();
  int it = 0;
  // paper 000 §V.A: value iteration on the Bellman equations (1)–(2) with π greedy.
  while (it < max_iterations) {
    model.q(v, gamma, &q);
    model.greedy(q, &v_next, nullptr);
    residual = (v_next - v).cwiseAbs().maxCoeff();
    v.swap(v_next);
    ++it;
    if (!std::isfinite(residual) || residual < tolerance) break;
  }
  if (!(residual < tolerance)) {
    not_converged("value iteration", max_iterations, residual, tolerance);
  }
  result.q = q_from_value(mdp, v, gamma);
  result.value.resize(mdp.num_states());
  result.policy.assign(mdp.num_states(), -1);
  Eigen::MatrixXd q_final(mdp.num_states(), mdp.num_actions());
  model.q(v, gamma, &q_final);
  model.greedy(q_final, &result.value, &result.policy);
  result.iterations = it;
  result.residual = residual;
  return result;
}

Eigen::VectorXd policy_evaluation(const Mdp& mdp,
                                  const Eigen::Ref<const Eigen::MatrixXd>& policy,
                                  double gamma, double tolerance, int max_iterations) {
  check_gamma(gamma);
  check_iteration(tolerance, max_iterations);
  mdp.validate();
  if (policy.rows() != mdp.num_states() || policy.cols() != mdp.num_actions()) {
    throw ModelError("policy is " + std::to_string(policy.rows()) + " x " +
                     std::to_string(policy.cols()) + "; it must be states x actions (" +
                     std::to_string(mdp.num_states()) + " x " +
                     std::to_string(mdp.num_actions()) + ") holding pi(a|s)");
  }
  Eigen::MatrixXd pi = policy;
  for (int s = 0; s < mdp.num_states(); ++s) {
    if (mdp.terminal(s)) {
      pi.row(s).setZero();
      continue;
    }
    double sum = 0.0;
    for (int a = 0; a < mdp.num_actions(); ++a) {
      const double p = pi(s, a);
      if (!std::isfinite(p) || p < 0.0) {
        throw ModelError("policy pi(a=" + std::to_string(a) + " | s=" + std::to_string(s) +
                         ") is negative or not finite");
      }
      if (p > 0.0 && !mdp.available(s, a)) {
        throw ModelError("policy gives probability " + std::to_string(p) + " to action " +
                         std::to_string(a) + " in state " + std::to_string(s) +
                         ", which is unavailable there; give it 0");
      }
      sum += p;
    }
    if (std::abs(sum - 1.0) > kRowTolerance) {
      throw ModelError("policy row of state " + std::to_string(s) + " sums to " +
                       std::to_string(sum) + "; pi(. | s) must sum to 1");
    }
  }
  SweepModel model(mdp);
  Eigen::VectorXd v = Eigen::VectorXd::Zero(mdp.num_states());
  Eigen::MatrixXd q(mdp.num_states(), mdp.num_actions());
  double residual = std::numeric_limits<double>::infinity();
  for (int it = 0; it < max_iterations; ++it) {
    model.q(v, gamma, &q);  // π is 0 on unavailable actions, so their entries drop out
    // paper 000 eq. (1): V(s) = Σ_a π(a|s) Q(s,a)
    const Eigen::VectorXd v_next = pi.cwiseProduct(q).rowwise().sum();
    residual = (v_next - v).cwiseAbs().maxCoeff();
    v = v_next;
    if (!std::isfinite(residual) || residual < tolerance) break;
  }
  if (!(residual < tolerance)) {
    not_converged("policy evaluation", max_iterations, residual, tolerance);
  }
  return v;
}

Eigen::VectorXd policy_evaluation(const Mdp& mdp, const std::vector<int>& policy,
                                  double gamma, double tolerance, int max_iterations) {
  if (static_cast<int>(policy.size()) != mdp.num_states()) {
    throw ModelError("policy has " + std::to_string(policy.size()) +
                     " actions; it needs one per state (" + std::to_string(mdp.num_states()) +
                     ")");
  }
  Eigen::MatrixXd pi = Eigen::MatrixXd::Zero(mdp.num_states(), mdp.num_actions());
  for (int s = 0; s < mdp.num_states(); ++s) {
    if (mdp.terminal(s)) continue;
    const int a = policy[s];
    if (a < 0 || a >= mdp.num_actions()) {
      throw ModelError("policy action " + std::to_string(a) + " for state " +
                       std::to_string(s) + " is out of range (0.." +
                       std::to_string(mdp.num_actions() - 1) + ")");
    }
    pi(s, a) = 1.0;
  }
  return policy_evaluation(mdp, pi, gamma, tolerance, max_iterations);
}

}  // namespace hrc::learning
