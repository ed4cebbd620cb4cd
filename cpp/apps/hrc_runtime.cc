// hrc_runtime: runs the cell's components (paper 000 §II, Figs 2-3), all in one process
// or each as its own process in lockstep on one LCM URL.
//
//   hrc_runtime --component all --model DIR --seed 7 --log run.lcmlog      (embedded, memq://)
//   hrc_runtime --clock-owner --expect worker,robot --lcm tcpq://127.0.0.1:7700 ...
//   hrc_runtime --component worker --lcm tcpq://127.0.0.1:7700 ...         (a follower)
//
// Exit status: 0 the run completed and every message was accepted; 3 it completed but
// messages were refused (undecodable, stamped beyond the clock, another run's clock):
// the summary's decode_errors and rejected say where; 2 bad input; 1 any other error.
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "bus/clock.h"
#include "runs/run.h"

namespace {

using hrc::runs::RunConfig;

const char* kUsage =
    "usage: hrc_runtime [options]\n"
    "  --component NAMES   comma-separated: worker, recognizer, estimator, selector, robot,\n"
    "                      all, or none (default all)\n"
    "  --lcm URL           LCM URL (default memq://: everything in this process)\n"
    "  --model DIR         cell-model bundle (needed by rule_based)\n"
    "  --mode MODE         rule_based (default), operator, training or after_learning\n"
    "  --learning PATH     teaching journal of the learning modes (training appends to it)\n"
    "  --reteach           after_learning keeps learning from the worker's feedback\n"
    "  --ask-margin M      after_learning asks the worker when Q* margins are below M\n"
    "  --seed N            worker seed (default 1)\n"
    "  --profile NAME      shipped worker profile (default average)\n"
    "  --set KEY=VALUE     override a profile field (repeatable)\n"
    "  --task-index N      task number in the study (default 0)\n"
    "  --duration S        task time limit [s] (default 300)\n"
    "  --tick-us N         lockstep tick [us] (default 10000)\n"
    "  --log PATH          write every message this process receives to an LCM log\n"
    "  --summary PATH      write the summary as JSON ('-' for stdout)\n"
    "  --clock-owner       own the simulated clock and tick it\n"
    "  --expect NAMES      with --clock-owner: comma-separated follower names to wait for\n"
    "  --name NAME         this follower's name in acks (default: its components, joined by +)\n"
    "  --no-early-stop     run the full duration even when the task is finished\n"
    "  --version           print the version and exit\n"
    "  --run-id N          lockstep run id: the owner announces N (default: a random one);\n"
    "                      a follower given N ignores every other run's clock\n"
    "exit status: 0 done, 3 done but messages were refused (see the summary), 2 bad input,\n"
    "1 other errors\n";

/// The exit status of a run that completed but refused messages (docs/hostile_messages.md).
constexpr int kExitRefusedMessages = 3;

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

nlohmann::json to_json(const hrc::runs::TaskSummary& s) {
  nlohmann::json m = nlohmann::json::object();
  for (const auto& [ch, st] : s.messages) {
    m[ch] = {{"published", st.published}, {"received", st.received},
             {"decode_errors", st.decode_errors}, {"rejected", st.rejected}};
  }
  const double acc = s.access.rate();
  return {{"mode", hrc::selection::mode_name(s.mode)},
          {"seed", s.seed},
          {"sim_duration_s", s.sim_duration_s},
          {"wall_s", s.wall_s},
          {"cpu_s", s.cpu_s},
          {"achievement_rate", s.achievement_rate},
          {"assemblies_made", s.assemblies_made},
          {"stored", s.stored},
          {"finished", s.finished},
          {"access_visits", s.access.visits},
          {"access_recognized", s.access.recognized},
          {"access_accuracy", std::isnan(acc) ? nlohmann::json(nullptr) : nlohmann::json(acc)},
          {"decisions", s.decisions},
          {"decisions_per_task", s.decisions_per_task},
          {"wrong_decisions", s.wrong_decisions},
          {"feedback", s.feedback},
          {"feedback_received", s.feedback_received},
          {"feedback_refused", s.feedback_refused},
          {"feedback_should", s.feedback_should},
          {"feedback_given", s.feedback_given},
          {"revisions", s.revisions},
          {"asks", s.asks},
          {"taught", s.taught},
          {"journal_steps", s.journal_steps},
          {"false_accesses", s.access.false_accesses},
          {"robot_tasks_failed", s.robot_tasks_failed},
          {"robot_tasks_done", s.robot_tasks_done},
          {"nan_wrist_frames", s.recognizer.nan_wrist},
          {"backwards_frames", s.recognizer.backwards_time},
          {"future_frames", s.recognizer.future_time},
          {"decode_errors", s.decode_errors},
          {"rejected", s.rejected},
          {"messages", m}};
}

void write_summary(const std::string& path, const hrc::runs::TaskSummary& s) {
  if (path.empty()) {
    std::cerr << s.to_string() << "\n";
    return;
  }
  const std::string text = to_json(s).dump(2) + "\n";
  if (path == "-") {
    std::cout << text;
  } else {
    std::ofstream(path) << text;
  }
}

int run(int argc, char** argv) {
  RunConfig cfg;
  std::vector<std::string> components{"all"};
  std::vector<std::string> expect;
  std::string summary, name;
  bool owner = false;
  int64_t run_id = 0;
  std::string profile = "average";
  std::map<std::string, std::string> overrides;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw hrc::InputError(a + " needs a value\n" + kUsage);
      return argv[++i];
    };
    if (a == "--component") {
      components = split(value());
      if (components.size() == 1 && components[0] == "none") components.clear();
    } else if (a == "--lcm") {
      cfg.lcm_url = value();
    } else if (a == "--model") {
      cfg.model_dir = value();
    } else if (a == "--mode") {
      cfg.mode = hrc::selection::mode_from_name(value());
    } else if (a == "--learning") {
      cfg.learning_path = value();
    } else if (a == "--reteach") {
      cfg.reteach = true;
    } else if (a == "--ask-margin") {
      cfg.ask_margin = std::stod(value());
    } else if (a == "--seed") {
      cfg.seed = std::stoull(value());
    } else if (a == "--profile") {
      profile = value();
    } else if (a == "--set") {
      const std::string kv = value();
      const auto eq = kv.find('=');
      if (eq == std::string::npos) throw hrc::InputError("--set needs KEY=VALUE, got " + kv);
      overrides[kv.substr(0, eq)] = kv.substr(eq + 1);
    } else if (a == "--task-index") {
      cfg.task_index = std::stoi(value());
    } else if (a == "--duration") {
      cfg.duration_s = std::stod(value());
    } else if (a == "--tick-us") {
      cfg.tick_us = std::stoll(value());
    } else if (a == "--log") {
      cfg.log_path = value();
    } else if (a == "--summary") {
      summary = value();
    } else if (a == "--clock-owner") {
      owner = true;
    } else if (a == "--expect") {
      expect = split(value());
    } else if (a == "--name") {
      name = value();
    } else if (a == "--run-id") {
      run_id = std::stoll(value());
      if (run_id == 0) throw hrc::InputError("--run-id must not be 0 (0 means: draw one)");
    } else if (a == "--no-early-stop") {
      cfg.stop_when_finished = false;
    } else if (a == "--version") {
      std::cout << "hrc_runtime " << HRC_VERSION << "\n";
      return 0;
    } else if (a == "--help" || a == "-h") {
      std::cout << kUsage;
      return 0;
    } else {
      throw hrc::InputError("unknown option " + a + "\n" + kUsage);
    }
  }
  cfg.profile = overrides;
  cfg.profile["base"] = profile;
  if (!cfg.profile.count("name")) cfg.profile["name"] = profile;
  cfg.validate();

  const bool all_here = !owner && cfg.lcm_url.rfind("memq://", 0) == 0;
  if (all_here) {
    if (!(components.size() == 1 && components[0] == "all")) {
      throw hrc::InputError("on memq:// every component runs in this process: use --component all");
    }
    const hrc::runs::TaskSummary s = hrc::runs::EmbeddedRun(cfg).run();
    write_summary(summary, s);
    return s.decode_errors + s.rejected > 0 ? kExitRefusedMessages : 0;
  }

  const auto wall0 = std::chrono::steady_clock::now();
  int64_t now = 0;
  auto clock = [&now] { return now; };
  hrc::runs::ComponentSet set = hrc::runs::make_components(cfg, components);
  if (name.empty()) {
    for (const auto& c : set.components) name += (name.empty() ? "" : "+") + c->name();
  }
  // This process's components follow the clock on their own connection, so the owner's
  // ticks reach them through the hub in order with everyone else's messages.
  std::unique_ptr<hrc::bus::LcmBus> bus;
  std::unique_ptr<hrc::runs::DecisionTally> tally;
  std::unique_ptr<hrc::bus::LockstepFollower> follower;
  if (!set.components.empty()) {
    bus = std::make_unique<hrc::bus::LcmBus>(cfg.lcm_url, cfg.log_path, clock);
    tally = std::make_unique<hrc::runs::DecisionTally>(*bus);
    for (auto& c : set.components) c->on_start(*bus, 0);
    follower = std::make_unique<hrc::bus::LockstepFollower>(
        *bus, name,
        [&](int64_t, int64_t utime) {
          now = utime;
          for (auto& c : set.components) c->on_tick(utime);
        },
        run_id);
  }
  int64_t refused = 0;  // messages refused on this process's buses
  if (owner) {
    hrc::bus::LcmBus clock_bus(cfg.lcm_url);
    std::vector<std::string> followers = expect;
    if (follower) followers.push_back(name);
    hrc::bus::LockstepOwner lockstep(clock_bus, followers, 10000, run_id);
    if (bus) lockstep.set_pump([&] { bus->handle_pending(0); });
    lockstep.handshake(0);
    const auto end_us = static_cast<int64_t>(std::llround(cfg.duration_s * 1e6));
    int64_t step = 1;
    for (int64_t t = cfg.tick_us; t <= end_us; t += cfg.tick_us) lockstep.tick(step++, t);
    lockstep.finish(end_us);
    std::cerr << "hrc_runtime: clock owner: " << step - 1 << " ticks, "
              << lockstep.wait_s() << " s waiting for acks\n";
    if (bus) {
      for (int i = 0; i < 50 && !follower->finished(); ++i) bus->handle_pending(10);
    }
    for (const auto& [ch, st] : clock_bus.stats()) refused += st.decode_errors + st.rejected;
    if (refused > 0) {
      std::cerr << "hrc_runtime: clock owner: " << refused
                << " messages refused on the clock's connection\n";
    }
  } else if (follower) {
    follower->run();
  }
  for (auto& c : set.components) c->on_stop(now);
  if (bus) {
    bus->flush_log();
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    const hrc::runs::TaskSummary s =
        hrc::runs::summarize(cfg, set, *bus, *tally, 1e-6 * static_cast<double>(now), wall);
    write_summary(summary, s);
    refused += s.decode_errors + s.rejected;
  }
  return refused > 0 ? kExitRefusedMessages : 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const hrc::InputError& e) {
    std::cerr << "hrc_runtime: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "hrc_runtime: " << e.what() << "\n";
    return 1;
  }
}
