#include "learning/q_episodes.h"

#include <chrono>
#include <random>
#include <sstream>
#include <type_traits>

#include "common/error.h"

namespace hrc::learning {

void EpisodeRunnerParams::validate() const {
  if (max_episodes < 1) throw ModelError("max_episodes must be >= 1");
  if (max_steps_per_episode < 1) throw ModelError("max_steps_per_episode must be >= 1");
  if (stable_episodes < 1) throw ModelError("stable_episodes must be >= 1");
  if (!(deterministic_epsilon >= 0.0 && deterministic_epsilon <= 1.0)) {
    throw ModelError("deterministic_epsilon must be in [0, 1]");
  }
}

std::string EpisodeRunnerParams::to_string() const {
  std::ostringstream os;
  os << "EpisodeRunnerParams(max_episodes=" << max_episodes
     << ", max_steps_per_episode=" << max_steps_per_episode
     << ", stable_episodes=" << stable_episodes
     << ", deterministic_epsilon=" << deterministic_epsilon
     << ", stop_on_convergence=" << (stop_on_convergence ? "True" : "False") << ")";
  return os.str();
}

std::string LearningRun::to_string() const {
  std::ostringstream os;
  os << "LearningRun(steps=" << steps << ", episodes=" << episodes << ", seconds=" << seconds
     << ", converged=" << (converged ? "True" : "False") << ", goal_from_starts="
     << goal_from_starts << "/" << num_starts << ")";
  return os.str();
}

int greedy_reaching_starts(Environment& env, const QTable& q) {
  const int n = env.num_states();
  if (q.num_states() != n || q.num_actions() != env.num_actions()) {
    throw InputError("Q-table is " + std::to_string(q.num_states()) + " x " +
                     std::to_string(q.num_actions()) + " but the environment has " +
                     std::to_string(n) + " states and " + std::to_string(env.num_actions()) +
                     " actions");
  }
  const bool memo = env.deterministic();
  enum : char { kUnknown = 0, kReaches = 1, kFails = 2, kOnPath = 3 };
  std::vector<char> fate(n, kUnknown);
  std::vector<int> path;
  int reaching = 0;
  for (const int start : env.start_states()) {
    if (!memo) std::fill(fate.begin(), fate.end(), kUnknown);
    path.clear();
    env.set_state(start);
    int s = start;
    char result = kFails;
    for (int k = 0; k < n; ++k) {
      if (fate[s] == kReaches || fate[s] == kFails) {
        result = fate[s];
        break;
      }
      if (fate[s] == kOnPath) break;  // a cycle: never reaches the goal
      fate[s] = kOnPath;
      path.push_back(s);
      const StepResult r = env.step(q.greedy_action(s));
      if (r.done) {
        result = kReaches;
        break;
      }
      s = r.next_state;
    }
    for (const int p : path) fate[p] = result;
    if (result == kReaches) ++reaching;
  }
  return reaching;
}

std::vector<int> greedy_path(Environment& env, const QTable& q, int start, int max_steps) {
  env.set_state(start);
  std::vector<int> path{start};
  for (int k = 0; k < max_steps; ++k) {
    const StepResult r = env.step(q.greedy_action(path.back()));
    path.push_back(r.next_state);
    if (r.done) break;
  }
  return path;
}

namespace {

/// The episode loop for any environment type: instantiated for the lattice (final, its
/// step inline: no virtual call per step) and for any other Environment.
template <typename Env>
LearningRun run_episodes(Env& env, QLearning& learner, const EpisodeRunnerParams& params,
                         uint64_t seed, const ProgressCallback& progress, int progress_every) {
  const QTable& q = learner.q_table();
  if (q.num_states() != env.num_states() || q.num_actions() != env.num_actions()) {
    throw InputError("the learner's Q-table does not match the environment's sizes");
  }
  // The lattice's action count is known here (checked equal to the table's just above).
  constexpr int kActions =
      std::is_same_v<Env, LatticeEnvironment> ? LatticeEnvironment::kNumActions : 0;
  const auto t0 = std::chrono::steady_clock::now();
  std::mt19937_64 rng(seed);
  LearningRun run;
  run.num_starts = static_cast<int>(env.start_states().size());
  // Only Q(s, ·) changes in an update, so only policy[s] can: tracked per step.
  std::vector<int> policy = q.greedy_policy();
  int unchanged = 0;
  while (run.episodes < params.max_episodes) {
    int s = env.reset(rng);
    int64_t n = 0;
    bool done = false;
    bool changed = false;
    // max_a Q(s, a), carried from step to step (lattice): each row's max is taken once.
    double best = 0.0;
    if constexpr (kActions > 0) {
      q.check_state(s);
      best = q.template row_max<kActions>(s);
    }
    // paper 001 §IV.A: ε-greedy action, observe s′ and r, update Q by eq. (1).
    while (!done && n < params.max_steps_per_episode) {
      int a = 0;
      double td = 0.0;
      StepResult r;
      double next_best = 0.0, old = 0.0;
      if constexpr (kActions > 0) {
        a = learner.template select_action_given_max<kActions>(s, best);
        old = q.row(s)[a];
        r = env.step(a);
        q.check_state(r.next_state);
        next_best = q.template row_max<kActions>(r.next_state);  // Q(s′, ·) before the update
        td = learner.update_given_max(s, a, r.reward, r.next_state, r.done, next_best);
      } else {
        a = learner.template select_action_of<kActions>(s);
        r = env.step(a);
        td = learner.template update_of<kActions>(s, a, r.reward, r.next_state, r.done);
      }
      // policy[s] was argmax Q(s, ·) (lowest index on ties) before this update of Q(s, a).
      const int p = policy[s];
      int greedy = p;
      if constexpr (kActions > 0) {
        // Only Q(s, a) changed, from old to u; best was the row's max, at p (lowest index).
        const double u = q.row(s)[a];
        greedy = a != p ? (u > best || (u == best && a < p) ? a : p)
                        : (u >= best ? p : q.template greedy_action_of<kActions>(s));
        // The next step's row max: row s′ is unchanged unless s′ = s.
        double after = u > best ? u : best;
        if (u < old && old == best) after = q.template row_max<kActions>(s);  // a max fell
        best = r.next_state == s ? after : next_best;
      } else {
        greedy = a == p ? (td >= 0.0 ? p : q.greedy_action(s))
                        : (q.values()(s, a) > q.values()(s, p) ||
                                   (q.values()(s, a) == q.values()(s, p) && a < p)
                               ? a
                               : p);
      }
      changed |= greedy != p;
      policy[s] = greedy;
      s = r.next_state;
      done = r.done;
      ++n;
    }
    learner.end_episode();
    run.steps += n;
    run.cut_episodes += done ? 0 : 1;
    run.episode_steps.push_back(n);
    ++run.episodes;
    unchanged = changed ? 0 : unchanged + 1;
    if (learner.epsilon() <= params.deterministic_epsilon &&
        unchanged >= params.stable_episodes && unchanged % params.stable_episodes == 0 &&
        !run.converged) {
      run.goal_from_starts = greedy_reaching_starts(env, q);
      run.converged = run.goal_from_all_starts();
      if (run.converged && params.stop_on_convergence) break;
    }
    if (progress && run.episodes % progress_every == 0) {
      run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      progress(run);
    }
  }
  run.goal_from_starts = greedy_reaching_starts(env, q);
  run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return run;
}

}  // namespace

LearningRun run_q_learning(Environment& env, QLearning& learner,
                           const EpisodeRunnerParams& params, uint64_t seed,
                           const ProgressCallback& progress, int progress_every) {
  params.validate();
  if (auto* lattice = dynamic_cast<LatticeEnvironment*>(&env)) {
    return run_episodes(*lattice, learner, params, seed, progress, progress_every);
  }
  return run_episodes(env, learner, params, seed, progress, progress_every);
}

}  // namespace hrc::learning
