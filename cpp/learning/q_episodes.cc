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

namespace {

/// The start states from which following `greedy` (a state's greedy action) reaches the
/// goal; for any environment type (the lattice's step inline).
template <typename Env, typename Greedy>
int reaching_starts(Env& env, const Greedy& greedy) {
  const int n = env.num_states();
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
      const StepResult r = env.step(greedy(s));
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

}  // namespace

int greedy_reaching_starts(Environment& env, const QTable& q) {
  const int n = env.num_states();
  if (q.num_states() != n || q.num_actions() != env.num_actions()) {
    throw InputError("Q-table is " + std::to_string(q.num_states()) + " x " +
                     std::to_string(q.num_actions()) + " but the environment has " +
                     std::to_string(n) + " states and " + std::to_string(env.num_actions()) +
                     " actions");
  }
  return reaching_starts(env, [&q](int s) { return q.greedy_action(s); });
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
  const auto greedy_of = [&policy](int s) { return policy[s]; };  // = q.greedy_action(s)
  bool checked_this_policy = false;  // run.goal_from_starts is of the current policy
  int unchanged = 0;
  while (run.episodes < params.max_episodes) {
    int s = env.reset(rng);
    int64_t n = 0;
    bool done = false;
    bool changed = false;
    {
      // The engine as a local (held in registers, not reloaded after every store), put back
      // when the episode ends, by an exception too.
      Xoshiro256pp draws = learner.engine();
      struct PutBack {
        QLearning& learner;
        const Xoshiro256pp& draws;
        ~PutBack() { learner.engine() = draws; }
      } put_back{learner, draws};
      // paper 001 §IV.A: ε-greedy action, observe s′ and r, update Q by eq. (1).
      while (!done && n < params.max_steps_per_episode) {
        int a = 0, p = 0, greedy = 0;
        StepResult r;
        if constexpr (kActions > 0) {
          // policy[s] is argmax Q(s, ·) (lowest index on ties), kept exact for every row, so
          // a row's max is one load: Q at its greedy action.
          q.check_state(s);
          p = policy[s];
          const double best = q.row(s)[p];
          a = learner.template select_action_given_greedy<kActions>(s, p, draws);
          r = env.step(a);
          q.check_state(r.next_state);
          const double next_best = q.row(r.next_state)[policy[r.next_state]];  // before the update
          learner.update_given_max(s, a, r.reward, r.next_state, r.done, next_best);
          // Only Q(s, a) changed, to u: a is greedy now if it beats the old best, or ties it
          // at a lower index; p stays greedy unless it was a and fell (then look again).
          const double u = q.row(s)[a];
          const bool takes = (u > best) | ((u == best) & (a < p));
          greedy = p ^ ((a ^ p) & -static_cast<int>(takes));  // takes ? a : p, without a jump
          if (a == p && u < best) greedy = q.template greedy_action_of<kActions>(s);
        } else {
          a = learner.template select_action_of<kActions>(s);
          r = env.step(a);
          const double td =
              learner.template update_of<kActions>(s, a, r.reward, r.next_state, r.done);
          // policy[s] was argmax Q(s, ·) (lowest index on ties) before this update of Q(s, a).
          p = policy[s];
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
    }
    learner.end_episode();
    run.steps += n;
    run.cut_episodes += done ? 0 : 1;
    run.episode_steps.push_back(n);
    ++run.episodes;
    unchanged = changed ? 0 : unchanged + 1;
    checked_this_policy &= !changed;
    if (unchanged >= params.stable_episodes && unchanged % params.stable_episodes == 0 &&
        !run.converged && learner.epsilon() <= params.deterministic_epsilon) {
      // A deterministic environment gives the same answer for the same policy: the check
      // runs again only once the policy has changed.
      if (!(checked_this_policy && env.deterministic())) {
        run.goal_from_starts = reaching_starts(env, greedy_of);
        checked_this_policy = true;
      }
      run.converged = run.goal_from_all_starts();
      if (run.converged && params.stop_on_convergence) break;
    }
    if (progress && run.episodes % progress_every == 0) {
      run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      progress(run);
    }
  }
  run.goal_from_starts =
      checked_this_policy && env.deterministic() ? run.goal_from_starts
                                                 : reaching_starts(env, greedy_of);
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
