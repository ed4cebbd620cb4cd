// hrc_cpp._core.learning: tabular Q-learning, MDPs, value iteration, Q-table files.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>

#include "common/error.h"
#include "learning/mdp.h"
#include "learning/q_learning.h"
#include "learning/q_table_file.h"
#include "learning/teaching.h"

namespace py = pybind11;

namespace hrc::py_bindings {

namespace {

using learning::Mdp;
using learning::QLearning;
using learning::QLearningParams;
using learning::QTable;
using learning::QTableRecord;
using learning::Transition;
using learning::ValueIterationResult;

py::array_t<int64_t> int_array(const std::vector<int>& v) {
  py::array_t<int64_t> out(static_cast<py::ssize_t>(v.size()));
  auto r = out.mutable_unchecked<1>();
  for (size_t i = 0; i < v.size(); ++i) r(i) = v[i];
  return out;
}

std::vector<bool> mask_or_all(const std::optional<std::vector<bool>>& allowed, int n) {
  return allowed ? *allowed : std::vector<bool>(n, true);
}

/// (A, S, S) numpy array → one S × S matrix per action.
std::vector<Eigen::MatrixXd> split_actions(const py::array_t<double>& a, const char* name) {
  if (a.ndim() != 3 || a.shape(1) != a.shape(2)) {
    throw InputError(std::string(name) +
                     " must be a 3-D array of shape (actions, states, states); got " +
                     std::to_string(a.ndim()) + " dimensions");
  }
  const auto r = a.unchecked<3>();
  std::vector<Eigen::MatrixXd> out(a.shape(0), Eigen::MatrixXd(a.shape(1), a.shape(2)));
  for (py::ssize_t k = 0; k < a.shape(0); ++k)
    for (py::ssize_t i = 0; i < a.shape(1); ++i)
      for (py::ssize_t j = 0; j < a.shape(2); ++j) out[k](i, j) = r(k, i, j);
  return out;
}

py::array_t<double> stack_actions(const Mdp& mdp, bool reward) {
  const int na = mdp.num_actions(), ns = mdp.num_states();
  py::array_t<double> out({na, ns, ns});
  auto w = out.mutable_unchecked<3>();
  for (int a = 0; a < na; ++a) {
    const Eigen::MatrixXd& m = reward ? mdp.reward_matrix(a) : mdp.transition_matrix(a);
    for (int i = 0; i < ns; ++i)
      for (int j = 0; j < ns; ++j) w(a, i, j) = m(i, j);
  }
  return out;
}

}  // namespace

void init_learning(py::module_ m) {
  py::class_<QTable>(m, "QTable", "Action values Q(s, a), states x actions.")
      .def(py::init<int, int, double>(), py::arg("num_states"), py::arg("num_actions"),
           py::arg("initial_value") = 0.0)
      .def(py::init<const Eigen::Ref<const Eigen::MatrixXd>&>(), py::arg("values"))
      .def_property_readonly("num_states", &QTable::num_states)
      .def_property_readonly("num_actions", &QTable::num_actions)
      .def("value", &QTable::value, py::arg("state"), py::arg("action"))
      .def("set_value", &QTable::set_value, py::arg("state"), py::arg("action"),
           py::arg("value"))
      .def("max_value", &QTable::max_value, py::arg("state"))
      .def(
          "greedy_action",
          [](const QTable& t, int state, const std::optional<std::vector<bool>>& allowed) {
            return allowed ? t.greedy_action(state, *allowed) : t.greedy_action(state);
          },
          py::arg("state"), py::arg("allowed") = py::none(),
          "argmax_a Q(s, a) (lowest index on ties), optionally among allowed actions.")
      .def("greedy_policy", [](const QTable& t) { return int_array(t.greedy_policy()); })
      .def_property_readonly(
          "values", [](const QTable& t) { return Eigen::MatrixXd(t.values()); },
          "Copy of the table as a (states, actions) float64 array.")
      .def("__repr__", [](const QTable& t) {
        return "QTable(" + std::to_string(t.num_states()) + " states x " +
               std::to_string(t.num_actions()) + " actions)";
      });

  py::class_<QLearningParams>(m, "QLearningParams",
                              "Q-learning parameters; defaults are paper 001 §IV.A.")
      .def(py::init([](double alpha, double gamma, double epsilon_initial,
                       double epsilon_decay, double epsilon_min) {
             return QLearningParams{alpha, gamma, epsilon_initial, epsilon_decay,
                                    epsilon_min};
           }),
           py::arg("alpha") = 0.1, py::arg("gamma") = 0.6, py::arg("epsilon_initial") = 0.1,
           py::arg("epsilon_decay") = 0.99, py::arg("epsilon_min") = 0.0)
      .def_readwrite("alpha", &QLearningParams::alpha)
      .def_readwrite("gamma", &QLearningParams::gamma)
      .def_readwrite("epsilon_initial", &QLearningParams::epsilon_initial)
      .def_readwrite("epsilon_decay", &QLearningParams::epsilon_decay)
      .def_readwrite("epsilon_min", &QLearningParams::epsilon_min)
      .def("validate", &QLearningParams::validate)
      .def("epsilon_at", &QLearningParams::epsilon_at, py::arg("episodes"))
      .def("__repr__", &QLearningParams::to_string);

  py::class_<QLearning>(m, "QLearning",
                        "Tabular Q-learning, paper 000 eq. (3) / paper 001 §IV.A, seeded.")
      .def(py::init<int, int, const QLearningParams&, uint64_t, double>(),
           py::arg("num_states"), py::arg("num_actions"),
           py::arg("params") = QLearningParams{}, py::arg("seed") = 0,
           py::arg("initial_q") = 0.0)
      .def("update", &QLearning::update, py::arg("state"), py::arg("action"),
           py::arg("reward"), py::arg("next_state"), py::arg("terminal") = false,
           "One Q update; returns the TD error before the update.")
      .def(
          "select_action",
          [](QLearning& q, int state, const std::optional<std::vector<bool>>& allowed) {
            return q.select_action(state, mask_or_all(allowed, q.q_table().num_actions()));
          },
          py::arg("state"), py::arg("allowed") = py::none(),
          "epsilon-greedy action (seeded), optionally among allowed actions.")
      .def("greedy_action", &QLearning::greedy_action, py::arg("state"))
      .def("end_episode", &QLearning::end_episode)
      .def_property("episodes", &QLearning::episodes, &QLearning::set_episodes)
      .def_property("num_updates", &QLearning::num_updates, &QLearning::set_num_updates)
      .def_property_readonly("epsilon", &QLearning::epsilon)
      .def_property_readonly("params", &QLearning::params)
      .def_property("q_table", &QLearning::q_table, &QLearning::set_q_table)
      .def_property_readonly(
          "q", [](const QLearning& q) { return Eigen::MatrixXd(q.q_table().values()); },
          "Copy of Q as a (states, actions) float64 array.")
      .def("__repr__", [](const QLearning& q) {
        return "QLearning(" + std::to_string(q.q_table().num_states()) + " x " +
               std::to_string(q.q_table().num_actions()) + ", " + q.params().to_string() +
               ", episodes=" + std::to_string(q.episodes()) + ")";
      });

  py::class_<Transition>(m, "Transition")
      .def(py::init([](int state, int action, double reward, int next_state) {
             return Transition{state, action, reward, next_state};
           }),
           py::arg("state"), py::arg("action"), py::arg("reward"), py::arg("next_state"))
      .def_readwrite("state", &Transition::state)
      .def_readwrite("action", &Transition::action)
      .def_readwrite("reward", &Transition::reward)
      .def_readwrite("next_state", &Transition::next_state)
      .def("__repr__", &Transition::to_string);

  py::class_<Mdp>(m, "Mdp", "Finite MDP: P(s'|s,a) and R(s,a,s') per action.")
      .def(py::init<int, int>(), py::arg("num_states"), py::arg("num_actions"))
      .def(py::init([](const py::array_t<double>& transition,
                       const py::array_t<double>& reward) {
             return Mdp(split_actions(transition, "transition"),
                        split_actions(reward, "reward"));
           }),
           py::arg("transition"), py::arg("reward"),
           "From (actions, states, states) arrays P[a, s, s'] and R[a, s, s'].")
      .def_static("from_experience", &Mdp::from_experience, py::arg("transitions"),
                  py::arg("num_states"), py::arg("num_actions"))
      .def_static(
          "from_arrays",
          [](const py::array_t<int64_t>& states, const py::array_t<int64_t>& actions,
             const py::array_t<double>& rewards, const py::array_t<int64_t>& next_states,
             int num_states, int num_actions) {
            const py::ssize_t n = states.size();
            if (states.ndim() != 1 || actions.ndim() != 1 || rewards.ndim() != 1 ||
                next_states.ndim() != 1 || actions.size() != n || rewards.size() != n ||
                next_states.size() != n) {
              throw InputError(
                  "from_arrays needs four 1-D arrays of equal length (states, actions, "
                  "rewards, next_states)");
            }
            const auto s = states.unchecked<1>();
            const auto a = actions.unchecked<1>();
            const auto r = rewards.unchecked<1>();
            const auto s2 = next_states.unchecked<1>();
            std::vector<Transition> t(n);
            for (py::ssize_t i = 0; i < n; ++i) {
              t[i] = Transition{static_cast<int>(s(i)), static_cast<int>(a(i)), r(i),
                                static_cast<int>(s2(i))};
            }
            return Mdp::from_experience(t, num_states, num_actions);
          },
          py::arg("states"), py::arg("actions"), py::arg("rewards"), py::arg("next_states"),
          py::arg("num_states"), py::arg("num_actions"),
          "Maximum-likelihood MDP from 1-D arrays of observed transitions.")
      .def_property_readonly("num_states", &Mdp::num_states)
      .def_property_readonly("num_actions", &Mdp::num_actions)
      .def("set_transition", &Mdp::set_transition, py::arg("state"), py::arg("action"),
           py::arg("next_state"), py::arg("probability"), py::arg("reward"))
      .def("probability", &Mdp::probability, py::arg("state"), py::arg("action"),
           py::arg("next_state"))
      .def("reward", &Mdp::reward, py::arg("state"), py::arg("action"),
           py::arg("next_state"))
      .def("count", py::overload_cast<int, int, int>(&Mdp::count, py::const_),
           py::arg("state"), py::arg("action"), py::arg("next_state"))
      .def("count", py::overload_cast<int, int>(&Mdp::count, py::const_), py::arg("state"),
           py::arg("action"))
      .def("available", &Mdp::available, py::arg("state"), py::arg("action"))
      .def("terminal", &Mdp::terminal, py::arg("state"))
      .def("expected_reward", &Mdp::expected_reward, py::arg("state"), py::arg("action"))
      .def_property_readonly(
          "transition", [](const Mdp& m) { return stack_actions(m, false); },
          "P as a (actions, states, states) array.")
      .def_property_readonly(
          "reward_matrix", [](const Mdp& m) { return stack_actions(m, true); },
          "R as a (actions, states, states) array.")
      .def("validate", &Mdp::validate)
      .def("__repr__", [](const Mdp& m) {
        return "Mdp(" + std::to_string(m.num_states()) + " states, " +
               std::to_string(m.num_actions()) + " actions)";
      });

  py::class_<ValueIterationResult>(m, "ValueIterationResult")
      .def_readonly("value", &ValueIterationResult::value)
      .def_readonly("q", &ValueIterationResult::q)
      .def_property_readonly("policy",
                             [](const ValueIterationResult& r) { return int_array(r.policy); })
      .def_readonly("iterations", &ValueIterationResult::iterations)
      .def_readonly("residual", &ValueIterationResult::residual)
      .def("__repr__", [](const ValueIterationResult& r) {
        return "ValueIterationResult(" + std::to_string(r.value.size()) + " states, " +
               std::to_string(r.iterations) + " sweeps)";
      });

  m.def("value_iteration", &learning::value_iteration, py::arg("mdp"), py::arg("gamma"),
        py::arg("tolerance") = 1e-10, py::arg("max_iterations") = 100000,
        py::call_guard<py::gil_scoped_release>(),
        "Value iteration, paper 000 eqs. (1)-(2); Q is NaN where an action is unavailable.");
  m.def("q_from_value", &learning::q_from_value, py::arg("mdp"), py::arg("value"),
        py::arg("gamma"));
  m.def(
      "policy_evaluation",
      [](const Mdp& mdp, const py::array& policy, double gamma, double tolerance,
         int max_iterations) {
        if (policy.ndim() == 1) {
          const auto p = policy.cast<py::array_t<int64_t, py::array::forcecast>>();
          const auto r = p.unchecked<1>();
          std::vector<int> v(p.size());
          for (py::ssize_t i = 0; i < p.size(); ++i) v[i] = static_cast<int>(r(i));
          py::gil_scoped_release release;
          return learning::policy_evaluation(mdp, v, gamma, tolerance, max_iterations);
        }
        if (policy.ndim() != 2) {
          throw InputError(
              "policy must be 1-D (one action per state) or 2-D (states, actions) pi(a|s)");
        }
        const Eigen::MatrixXd pi = policy.cast<Eigen::MatrixXd>();
        py::gil_scoped_release release;
        return learning::policy_evaluation(mdp, pi, gamma, tolerance, max_iterations);
      },
      py::arg("mdp"), py::arg("policy"), py::arg("gamma"), py::arg("tolerance") = 1e-10,
      py::arg("max_iterations") = 100000,
      "V of a deterministic (1-D int) or stochastic (2-D pi(a|s)) policy, paper 000 eq. (1).");

  py::class_<QTableRecord>(m, "QTableRecord")
      .def(py::init([](const QTable& table, int64_t episodes, int64_t updates) {
             return QTableRecord{table, episodes, updates};
           }),
           py::arg("table"), py::arg("episodes") = 0, py::arg("updates") = 0)
      .def_readwrite("table", &QTableRecord::table)
      .def_readwrite("episodes", &QTableRecord::episodes)
      .def_readwrite("updates", &QTableRecord::updates)
      .def("__repr__", [](const QTableRecord& r) {
        return "QTableRecord(" + std::to_string(r.table.num_states()) + " x " +
               std::to_string(r.table.num_actions()) +
               ", episodes=" + std::to_string(r.episodes) + ")";
      });
  m.attr("Q_TABLE_SCHEMA_VERSION") = learning::kQTableSchemaVersion;
  m.def("save_q_table",
        py::overload_cast<const std::string&, const QTableRecord&>(&learning::save_q_table),
        py::arg("path"), py::arg("record"), "Atomic write with schema version and checksum.");
  m.def("save_q_table",
        py::overload_cast<const std::string&, const QLearning&>(&learning::save_q_table),
        py::arg("path"), py::arg("learner"));
  m.def("load_q_table", py::overload_cast<const std::string&>(&learning::load_q_table),
        py::arg("path"), "Read a Q-table file; ModelError names what is wrong with it.");
  m.def(
      "load_q_table_into",
      [](const std::string& path, QLearning& learner) {
        learning::load_q_table(path, &learner);
      },
            py::arg("path"), py::arg("learner"));

  // paper 000 §V.B: learning from the worker's feedback (learning/teaching.h).
  using learning::FeedbackLearner;
  using learning::TaughtStep;
  using learning::TeachingJournal;
  py::class_<TaughtStep>(m, "TaughtStep", "One closed step of learning from feedback.")
      .def(py::init<>())
      .def_readwrite("utime", &TaughtStep::utime, "[us]")
      .def_readwrite("decision_id", &TaughtStep::decision_id)
      .def_readwrite("state", &TaughtStep::state)
      .def_readwrite("action", &TaughtStep::action)
      .def_readwrite("next_state", &TaughtStep::next_state)
      .def_readwrite("taught", &TaughtStep::taught, "task number entered; -1 none")
      .def_readwrite("revision", &TaughtStep::revision)
      .def("__repr__", &TaughtStep::to_string);
  py::class_<TeachingJournal>(m, "TeachingJournal",
                              "The append-only, checksummed journal of what was taught.")
      .def(py::init<std::string, int, int, bool>(), py::arg("path"), py::arg("num_states"),
           py::arg("num_actions"), py::arg("writable") = false)
      .def_property_readonly("steps", &TeachingJournal::steps)
      .def_property_readonly("torn_bytes", &TeachingJournal::torn_bytes)
      .def_property_readonly("num_states", &TeachingJournal::num_states)
      .def_property_readonly("num_actions", &TeachingJournal::num_actions)
      .def("append", &TeachingJournal::append, py::arg("step"), py::arg("durable") = true);
  py::class_<FeedbackLearner>(m, "FeedbackLearner",
                              "Q-learning from feedback (eq. (3)) with its experience.")
      .def(py::init<int, int, const QLearningParams&, double>(), py::arg("num_states"),
           py::arg("num_actions"), py::arg("params"), py::arg("reward") = 1.0)
      .def("apply", &FeedbackLearner::apply, py::arg("step"))
      .def("replay", &FeedbackLearner::replay, py::arg("journal"))
      .def_property_readonly("q", [](const FeedbackLearner& l) { return l.q().values(); })
      .def("greedy_action", &FeedbackLearner::greedy_action, py::arg("state"))
      .def("visited", &FeedbackLearner::visited, py::arg("state"))
      .def_property_readonly("steps", &FeedbackLearner::steps)
      .def_property_readonly("taught", &FeedbackLearner::taught)
      .def("mdp", &FeedbackLearner::mdp);
}

}  // namespace hrc::py_bindings
