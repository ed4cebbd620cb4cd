#include "runs/run.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <hrc/selection_decision_t.hpp>
#include <limits>
#include <sstream>

#include "bus/clock.h"
#include "selection/learning.h"
#include "selection/rule_based.h"
#include "sim/profile.h"

namespace hrc::runs {

void RunConfig::validate() const {
  const std::string name = selection::mode_name(mode);
  if (selection::is_learning(mode) && learning_path.empty()) {
    throw ModelError("mode " + name +
                     " needs learning_path, the teaching journal (training "
                     "creates it; after_learning reads the one training wrote)");
  }
  if (!(ask_margin >= 0.0 && std::isfinite(ask_margin))) {
    throw ModelError("ask_margin must be a value margin >= 0 (0 never asks)");
  }
  if (lcm_url.find("://") == std::string::npos) {
    throw InputError("lcm_url '" + lcm_url + "' is not an LCM URL: use memq:// for one "
                     "process or tcpq://127.0.0.1:PORT through the LCM TCP hub");
  }
  if (!(duration_s > 0.0 && duration_s <= 24 * 3600.0)) {
    throw ModelError("duration_s must be in (0, 86400] s, got " + std::to_string(duration_s));
  }
  if (mode != selection::Mode::kOperator && model_dir.empty()) {
    throw ModelError("mode " + name +
                     " needs model_dir, a fitted cell model (hrc fit); "
                     "run the demonstrations in mode operator first");
  }
  if (task_index < 0) throw ModelError("task_index must be >= 0");
  if (tick_us <= 0 || tick_us > 1000000) {
    throw ModelError("tick_us must be in (0, 1000000] us, got " + std::to_string(tick_us));
  }
  const double control_period_us = 1e6 / control_rate_hz;
  if (!(control_rate_hz > 0.0) || std::abs(control_period_us - std::round(control_period_us)) > 1e-9) {
    throw ModelError("control_rate_hz must give a whole number of microseconds per period");
  }
  if (tick_us % static_cast<int64_t>(std::llround(control_period_us)) != 0) {
    throw ModelError("tick_us must be a multiple of the control period (" +
                     std::to_string(std::llround(control_period_us)) + " us)");
  }
  if (!(robot_state_rate_hz > 0.0 && robot_state_rate_hz <= control_rate_hz)) {
    throw ModelError("robot_state_rate_hz must be in (0, control_rate_hz]");
  }
  if (!(skeleton_rate_hz > 0.0 && skeleton_rate_hz <= 1000.0)) {
    throw ModelError("skeleton_rate_hz must be in (0, 1000] Hz");
  }
  if (!(decision_period_s > 0.0 && std::isfinite(decision_period_s))) {
    throw ModelError("decision_period_s must be a positive number of seconds");
  }
  sim::parse_profile(profile);  // names the bad key or field
}

std::string RunConfig::to_string() const {
  std::ostringstream os;
  os << "RunConfig(mode='" << selection::mode_name(mode) << "', learning_path='" << learning_path
     << "', reteach=" << (reteach ? "true" : "false") << ", ask_margin=" << ask_margin
     << ", seed=" << seed << ", task_index=" << task_index << ", profile={";
  bool first = true;
  for (const auto& [k, v] : profile) {
    os << (first ? "" : ", ") << k << ": " << v;
    first = false;
  }
  os << "}, lcm_url='" << lcm_url << "', duration_s=" << duration_s << ", model_dir='"
     << model_dir << "', log_path='" << log_path << "', tick_us=" << tick_us
     << ", control_rate_hz=" << control_rate_hz << ")";
  return os.str();
}

double AccessAccuracy::rate() const {
  return visits == 0 ? std::numeric_limits<double>::quiet_NaN()
                     : static_cast<double>(recognized) / static_cast<double>(visits);
}

AccessAccuracy access_accuracy(const std::vector<sim::WorkInterval>& truth,
                               const std::vector<skt::AccessInterval>& recognized,
                               const std::vector<std::optional<Station>>& skt_station) {
  std::vector<bool> has_skt(kNumStations, false);
  for (const auto& s : skt_station) {
    if (s) has_skt[static_cast<size_t>(*s)] = true;
  }
  for (const auto& r : recognized) {
    if (r.skt < 0 || r.skt >= static_cast<int>(skt_station.size())) {
      throw InputError("recognized access of SKT " + std::to_string(r.skt) +
                       " is outside the model's " + std::to_string(skt_station.size()) +
                       " SKTs");
    }
  }
  auto overlaps = [](const sim::WorkInterval& v, const skt::AccessInterval& r) {
    return r.start_utime <= v.end_utime && v.start_utime <= r.end_utime;
  };
  AccessAccuracy a;
  for (const auto& v : truth) {
    if (v.end_utime < v.start_utime) {
      throw InputError("a true work interval ends before it starts");
    }
    if (!has_skt[static_cast<size_t>(v.station)]) continue;
    ++a.visits;
    for (const auto& r : recognized) {
      if (skt_station[static_cast<size_t>(r.skt)] == v.station && overlaps(v, r)) {
        ++a.recognized;
        break;
      }
    }
  }
  for (const auto& r : recognized) {
    const auto& st = skt_station[static_cast<size_t>(r.skt)];
    if (!st) continue;
    ++a.accesses;
    const bool real = std::any_of(truth.begin(), truth.end(), [&](const sim::WorkInterval& v) {
      return v.station == *st && overlaps(v, r);
    });
    if (!real) ++a.false_accesses;
  }
  return a;
}

std::string TaskSummary::to_string() const {
  std::ostringstream os;
  os << "TaskSummary(mode='" << selection::mode_name(mode) << "', seed=" << seed
     << ", sim_s=" << sim_duration_s << ", wall_s=" << wall_s << ", cpu_s=" << cpu_s
     << ", achievement_rate=" << achievement_rate << ", access_accuracy=" << access.rate() << " ("
     << access.recognized << "/" << access.visits << "), decisions=" << decisions
     << ", feedback=" << feedback << ", robot_tasks_done=" << robot_tasks_done
     << ", robot_tasks_failed=" << robot_tasks_failed << ", decode_errors=" << decode_errors
     << ", rejected=" << rejected << ")";
  return os.str();
}

const std::vector<std::string>& component_names() {
  static const std::vector<std::string> kNames{"worker", "recognizer", "estimator",
                                               "selector", "robot"};
  return kNames;
}

ComponentSet make_components(const RunConfig& config, const std::vector<std::string>& names) {
  config.validate();
  std::vector<std::string> want;
  for (const auto& n : names) {
    if (n == "all") {
      want = component_names();
      break;
    }
    if (std::find(component_names().begin(), component_names().end(), n) ==
        component_names().end()) {
      std::string all;
      for (const auto& k : component_names()) all += k + ", ";
      throw InputError("unknown component '" + n + "': use one of " + all + "or all");
    }
    want.push_back(n);
  }
  auto has = [&](const char* n) { return std::find(want.begin(), want.end(), n) != want.end(); };
  const bool op_mode = config.mode == selection::Mode::kOperator;
  ComponentSet set;
  if (!config.model_dir.empty()) set.model = model::load_cell_model(config.model_dir);
  auto need_model = [&](const char* who) -> const model::CellModel& {
    if (!set.model) {
      throw ModelError(std::string("component ") + who +
                       " needs model_dir, a fitted cell model (hrc fit)");
    }
    return *set.model;
  };
  sim::InventoryParams inventory;
  inventory.time_limit = config.duration_s;
  const auto period_us = static_cast<int64_t>(std::llround(config.decision_period_s * 1e6));

  if (has("worker")) {
    world::WorkerParams wp;
    wp.profile = sim::parse_profile(config.profile);
    wp.seed = config.seed;
    wp.task_index = config.task_index;
    wp.inventory = inventory;
    wp.skeleton_rate_hz = config.skeleton_rate_hz;
    auto w = std::make_unique<world::WorkerComponent>(wp);
    set.worker = w.get();
    set.components.push_back(std::move(w));
    if (op_mode) {
      auto o = std::make_unique<world::OperatorComponent>(*set.worker, period_us);
      set.op = o.get();
      set.components.push_back(std::move(o));
    }
  }
  // In operator mode the perception runs only when there is a model to run it with.
  if (has("recognizer") && (!op_mode || set.model)) {
    auto r = std::make_unique<cell::AccessRecognizer>(need_model("recognizer"));
    set.recognizer = r.get();
    set.components.push_back(std::move(r));
  }
  if (has("estimator") && (!op_mode || set.model)) {
    auto e = std::make_unique<cell::TaskEstimatorComponent>(need_model("estimator"));
    set.estimator = e.get();
    set.components.push_back(std::move(e));
  }
  if (has("selector") && !op_mode) {
    const model::CellModel& model = need_model("selector");
    std::unique_ptr<selection::Selector> policy;
    if (config.mode == selection::Mode::kRuleBased) {
      policy = std::make_unique<selection::RuleBasedSelector>();
    } else {
      const selection::LearningStates states(model.num_skts(), model.markov_num_classes);
      selection::LearningParams lp;
      lp.reteach = config.reteach;
      lp.ask_margin = config.ask_margin;
      if (config.mode == selection::Mode::kTraining) {
        policy = std::make_unique<selection::TrainingSelector>(states, config.learning_path, lp);
      } else {
        auto after =
            std::make_unique<selection::AfterLearningSelector>(states, config.learning_path, lp);
        if (after->teacher().journal().steps().empty()) {
          throw ModelError("after_learning: the teaching journal '" + config.learning_path +
                           "' holds nothing taught; run the training tasks (mode training) "
                           "with this learning_path first");
        }
        policy = std::move(after);
      }
    }
    auto s =
        std::make_unique<cell::SelectorComponent>(model, std::move(policy), inventory, period_us);
    set.selector = s.get();
    set.components.push_back(std::move(s));
  }
  if (has("robot")) {
    cell::RobotParams rp;
    rp.controller.control_rate_hz = config.control_rate_hz;
    rp.state_rate_hz = config.robot_state_rate_hz;
    auto r = std::make_unique<cell::RobotComponent>(rp);
    set.robot = r.get();
    set.components.push_back(std::move(r));
  }
  return set;
}

DecisionTally::DecisionTally(bus::Bus& bus) {
  bus.subscribe_msg<hrc::selection_decision_t>(
      bus::kChannelDecision, [this](const std::string&, const hrc::selection_decision_t& d) {
        if (d.task >= 0 && d.task <= kNumTasks) ++per_task_[static_cast<size_t>(d.task)];
        ++total_;
      });
}

TaskSummary summarize(const RunConfig& config, const ComponentSet& set, const bus::LcmBus& bus,
                      const DecisionTally& tally, double sim_duration_s, double wall_s) {
  TaskSummary s;
  s.mode = config.mode;
  s.seed = config.seed;
  s.sim_duration_s = sim_duration_s;
  s.wall_s = wall_s;
  if (set.worker) {
    const sim::CellState c = set.worker->cell_state();
    s.achievement_rate = c.achievement_rate;
    s.assemblies_made = c.assemblies_made;
    s.stored = c.stored;
    s.finished = set.worker->inventory().complete();
    s.wrong_decisions = set.worker->decisions_wrong();
    s.feedback = set.worker->feedback_count();
    s.feedback_should = set.worker->feedback_should();
    s.feedback_given = set.worker->feedback_given();
    s.revisions = set.worker->revisions();
    s.actions_judged = set.worker->actions_judged();
    s.robot_tasks_refused = set.worker->robot_tasks_refused();
    if (set.recognizer && set.model) {
      std::vector<std::optional<Station>> stations;
      for (const auto& k : set.model->skts) stations.push_back(k.station);
      s.access = access_accuracy(set.worker->worker().work_log(),
                                 set.recognizer->tracker().work_log(), stations);
    }
  }
  s.decisions = tally.total();
  s.decisions_per_task = tally.per_task();
  if (set.selector) {
    s.feedback_received = set.selector->feedback_count();
    s.feedback_refused = set.selector->feedback_unmatched();
    s.commands_lost = set.selector->commands_lost();
    const selection::Selector& sel = set.selector->selector();
    const selection::Teacher* teacher = nullptr;
    if (auto* t = dynamic_cast<const selection::TrainingSelector*>(&sel)) teacher = &t->teacher();
    if (auto* a = dynamic_cast<const selection::AfterLearningSelector*>(&sel)) {
      teacher = &a->teacher();
      s.asks = a->asks();
    }
    if (teacher) {
      s.taught = teacher->taught() + teacher->revisions();
      s.journal_steps = static_cast<int64_t>(teacher->journal().steps().size());
    }
  }
  if (set.recognizer) s.recognizer = set.recognizer->counts();
  if (set.estimator) s.estimator_rejected = set.estimator->rejected();
  if (set.robot) {
    s.robot_tasks_done = set.robot->tasks_done();
    s.robot_tasks_failed = set.robot->tasks_failed();
    s.max_hand_force_n = set.robot->max_hand_force_n();
    s.max_hand_force_by_arm_n = set.robot->max_hand_force_by_arm_n();
    s.max_contact_approach_mps = set.robot->max_contact_approach_mps();
    s.physics_steps = set.robot->physics_steps();
    s.control_steps = set.robot->control_steps();
    s.robot_tasks_timed_out = set.robot->tasks_timed_out();
    s.robot_silent_stops = set.robot->silent_stops();
  }
  s.messages = bus.stats();
  for (const auto& [ch, st] : s.messages) {
    s.decode_errors += st.decode_errors;
    s.rejected += st.rejected;
    s.messages_lost += st.lost;
  }
  s.logged_events = bus.logged_events();
  s.hub_reconnects = bus.reconnects();
  return s;
}

EmbeddedRun::EmbeddedRun(RunConfig config) : config_(std::move(config)) { config_.validate(); }

TaskSummary EmbeddedRun::run() {
  const auto wall0 = std::chrono::steady_clock::now();
  const std::clock_t cpu0 = std::clock();
  bus::SimClock clock(0);
  bus::LcmBus bus(config_.lcm_url, config_.log_path, [&clock] { return clock.now_utime(); });
  DecisionTally tally(bus);
  ComponentSet set = make_components(config_, {"all"});
  for (auto& c : set.components) c->on_start(bus, clock.now_utime());
  const auto end_us = static_cast<int64_t>(std::llround(config_.duration_s * 1e6));
  // Same order as lockstep: every component runs its tick, then everything published in
  // that tick is delivered before the next one.
  for (;;) {
    const int64_t t = clock.now_utime();
    for (auto& c : set.components) c->on_tick(t);
    bus.handle_pending(0);
    if (t >= end_us) break;
    if (config_.stop_when_finished && set.worker && set.worker->inventory().complete() &&
        (!set.robot || set.robot->task() == Task::kWait)) {
      break;
    }
    clock.advance(config_.tick_us);
  }
  for (auto& c : set.components) c->on_stop(clock.now_utime());
  bus.flush_log();
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  TaskSummary s =
      summarize(config_, set, bus, tally, 1e-6 * static_cast<double>(clock.now_utime()), wall);
  s.cpu_s = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
  return s;
}

}  // namespace hrc::runs
