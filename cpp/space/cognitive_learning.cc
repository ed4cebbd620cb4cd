#include "space/cognitive_learning.h"

#include <algorithm>
#include <chrono>
#include <ctime>
#include <random>
#include <sstream>

#include "common/error.h"

namespace hrc::space {

void CognitiveLearningParams::validate() const {
  q.validate();
  if (!std::isfinite(reward) || reward <= 0.0) {
    throw ModelError("CognitiveLearningParams.reward must be finite and > 0");
  }
  if (max_steps_per_episode < 1 || check_every < 1 || check_max_steps < 1 || max_episodes < 1) {
    throw ModelError("CognitiveLearningParams: max_steps_per_episode, check_every, "
                     "check_max_steps and max_episodes must all be >= 1");
  }
  if (!std::isfinite(max_seconds) || max_seconds <= 0.0) {
    throw ModelError("CognitiveLearningParams.max_seconds " + std::to_string(max_seconds) +
                     " must be finite and > 0 [s]");
  }
}

std::string CognitiveLearningParams::to_string() const {
  std::ostringstream os;
  os << "CognitiveLearningParams(" << q.to_string() << ", reward=" << reward
     << ", max_steps_per_episode=" << max_steps_per_episode << ", check_every=" << check_every
     << ", check_max_steps=" << check_max_steps << ", max_episodes=" << max_episodes
     << ", max_seconds=" << max_seconds << ", seed=" << seed << ")";
  return os.str();
}

namespace {

bool greedy_reaches_goal(PegInCorner& env, const StateEncoder& encoder,
                         const learning::QTable& q, const Eigen::Vector3i& start, int max_steps,
                         int64_t& steps) {
  env.reset(start);
  PegState s = env.observe();
  for (int k = 0; k < max_steps; ++k) {
    s = env.step(q.greedy_action(encoder.encode(s)), encoder.sampling_s());
    ++steps;
    if (env.at_goal(s)) return true;
  }
  return false;
}

}  // namespace

CognitiveLearningResult learn_peg_in_corner(PegInCorner& env, const StateEncoder& encoder,
                                            const CognitiveLearningParams& params) {
  params.validate();
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const std::clock_t c0 = std::clock();
  auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };

  learning::QLearning learner(encoder.num_states(), kNumPegActions, params.q, params.seed);
  std::mt19937_64 rng(params.seed ^ 0x9e3779b97f4a7c15ULL);
  const std::vector<Eigen::Vector3i> starts = env.start_cells();
  std::uniform_int_distribution<size_t> pick(0, starts.size() - 1);
  std::vector<bool> visited(encoder.num_states(), false);

  CognitiveLearningResult r;
  r.representation = encoder.name();
  r.num_states = encoder.num_states();
  r.stop_reason = "episode budget";
  const double t_sim0 = env.world().time_s();
  double check_sim_s = 0.0;
  while (r.episodes < params.max_episodes) {
    if (elapsed() > params.max_seconds) {
      r.stop_reason = "time budget";
      break;
    }
    env.reset(starts[pick(rng)]);
    PegState s = env.observe();
    int state = encoder.encode(s);
    visited[state] = true;
    for (int k = 0; k < params.max_steps_per_episode; ++k) {
      const int action = learner.select_action(state);
      const PegState next = env.step(action, encoder.sampling_s());
      const bool goal = env.at_goal(next);
      const int next_state = encoder.encode(next);
      visited[next_state] = true;
      // paper 001 §IV.A: Q(s, a) ← (1 − α) Q(s, a) + α [r + γ max Q(s′, a′)].
      learner.update(state, action, goal ? params.reward : 0.0, next_state, goal);
      ++r.steps;
      const int from = encoder.subspace(s) - 1, to = encoder.subspace(next) - 1;
      if (from != to) ++r.subspace_transitions(from, to);
      s = next;
      state = next_state;
      if (goal) break;
      if ((k & 63) == 63 && elapsed() > params.max_seconds) break;
    }
    learner.end_episode();
    ++r.episodes;
    if (r.episodes % params.check_every == 0) {
      const double t_check = env.world().time_s();
      bool all = true;
      for (const auto& start : starts) {
        if (!greedy_reaches_goal(env, encoder, learner.q_table(), start, params.check_max_steps,
                                 r.check_steps)) {
          all = false;
          break;
        }
      }
      check_sim_s += env.world().time_s() - t_check;
      if (all) {
        r.converged = true;
        r.stop_reason = "converged";
        break;
      }
    }
  }
  r.seconds = elapsed();
  r.cpu_seconds = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
  r.simulated_s = env.world().time_s() - t_sim0 - check_sim_s;
  r.q = learner.q_table().values();
  for (bool v : visited) r.visited_states += v ? 1 : 0;
  return r;
}

Rollout greedy_rollout(PegInCorner& env, const StateEncoder& encoder,
                       const Eigen::Ref<const Eigen::MatrixXd>& q, const Eigen::Vector3i& start,
                       int max_steps, bool record_trace) {
  if (q.rows() != encoder.num_states() || q.cols() != kNumPegActions) {
    throw InputError("Q table of shape (" + std::to_string(q.rows()) + ", " +
                     std::to_string(q.cols()) + ") does not fit the '" + encoder.name() +
                     "' representation: expected (" + std::to_string(encoder.num_states()) +
                     ", 6)");
  }
  if (max_steps < 1) throw InputError("greedy_rollout max_steps must be >= 1");
  const learning::QTable table(q);
  Rollout out;
  env.reset(start);
  PegState s = env.observe();
  out.states.push_back(s);
  out.subspaces.push_back(encoder.subspace(s));
  if (record_trace) out.trace.push_back(env.robot_state());
  for (int k = 0; k < max_steps; ++k) {
    const int a = table.greedy_action(encoder.encode(s));
    s = env.step(a, encoder.sampling_s(), record_trace ? &out.trace : nullptr);
    out.actions.push_back(a);
    out.states.push_back(s);
    out.subspaces.push_back(encoder.subspace(s));
    if (env.at_goal(s)) {
      out.reached_goal = true;
      break;
    }
  }
  return out;
}

Experience collect_experience(PegInCorner& env, int episodes, int steps_per_episode,
                              double sampling_s, double reward, uint64_t seed,
                              int start_margin) {
  if (episodes < 1 || steps_per_episode < 1) {
    throw InputError("collect_experience needs episodes >= 1 and steps_per_episode >= 1");
  }
  const PegInCornerParams& p = env.params();
  std::vector<Eigen::Vector3i> cells;
  const int lo = start_margin < 0 ? p.free_cells : std::min(start_margin, p.free_cells);
  for (int i = -lo; i <= p.press_cells; ++i)
    for (int j = -lo; j <= p.press_cells; ++j)
      for (int k = -p.alpha_cells; k <= p.alpha_cells; ++k) cells.emplace_back(i, j, k);
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, cells.size() - 1);
  std::uniform_int_distribution<int> act(0, kNumPegActions - 1);
  const int n = episodes * steps_per_episode;
  Experience e{Eigen::MatrixXd(n, kNumStateVariables), Eigen::VectorXi(n), Eigen::VectorXd(n),
               Eigen::MatrixXd(n, kNumStateVariables)};
  int row = 0;
  for (int ep = 0; ep < episodes; ++ep) {
    env.reset_settled(cells[pick(rng)]);
    PegState s = env.observe();
    for (int k = 0; k < steps_per_episode; ++k, ++row) {
      const int a = act(rng);
      const PegState next = env.step(a, sampling_s);
      e.state.row(row) = s.transpose();
      e.action(row) = a;
      e.reward(row) = env.at_goal(next) ? reward : 0.0;
      e.next_state.row(row) = next.transpose();
      s = next;
    }
  }
  return e;
}

}  // namespace hrc::space
