// hrc_runtime: runs the cell's components (paper 000 §II, Figs 2-3), all in one process
// or each as its own process in lockstep on one LCM URL.
//
//   hrc_runtime --component all --model DIR --seed 7 --log run.lcmlog      (embedded, memq://)
//   hrc_runtime --clock-owner --expect worker,robot --lcm tcpq://127.0.0.1:7700 ...
//   hrc_runtime --component worker --lcm tcpq://127.0.0.1:7700 ...         (a follower)
//
// The run itself is runs::run_process (runs/process_run.h); this is its command line.
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "runs/process_run.h"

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
    "                      a follower given N ignores every other run's clock, and a\n"
    "                      follower started again mid-run joins with it\n"
    "  --clock MODE        owner: lockstep (default, reproducible) or wall (ticks paced by\n"
    "                      wall time; not reproducible; the robot measures latency)\n"
    "  --ack-timeout S     owner: a follower silent this long ends the run (default 10)\n"
    "  --idle-timeout S    follower: no tick this long means the owner is gone (default 15)\n"
    "  --hub-wait S        tcpq://: wait for, and reconnect to, the hub this long (default 30)\n"
    "exit status: 0 done, 3 done but messages were refused (see the summary), 4 ended\n"
    "early because a participant stopped answering (named on stderr and in the summary's\n"
    "'ended'; every process writes its partial summary), 2 bad input, 1 other errors\n";

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

int run(int argc, char** argv) {
  hrc::runs::ProcessOptions opt;
  RunConfig cfg;
  std::string profile = "average";
  std::map<std::string, std::string> overrides;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw hrc::InputError(a + " needs a value\n" + kUsage);
      return argv[++i];
    };
    if (a == "--component") {
      opt.components = split(value());
      if (opt.components.size() == 1 && opt.components[0] == "none") opt.components.clear();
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
      opt.summary_path = value();
    } else if (a == "--clock-owner") {
      opt.clock_owner = true;
    } else if (a == "--expect") {
      opt.expect = split(value());
    } else if (a == "--name") {
      opt.name = value();
    } else if (a == "--run-id") {
      opt.run_id = std::stoll(value());
      if (opt.run_id == 0) throw hrc::InputError("--run-id must not be 0 (0 means: draw one)");
    } else if (a == "--clock") {
      const std::string c = value();
      if (c != "lockstep" && c != "wall") {
        throw hrc::InputError("--clock must be lockstep or wall, got '" + c + "'");
      }
      opt.pacing = c == "wall" ? hrc::runs::Pacing::kWall : hrc::runs::Pacing::kLockstep;
    } else if (a == "--ack-timeout") {
      opt.ack_timeout_ms = static_cast<int>(std::llround(1e3 * std::stod(value())));
    } else if (a == "--idle-timeout") {
      opt.idle_timeout_ms = static_cast<int>(std::llround(1e3 * std::stod(value())));
    } else if (a == "--hub-wait") {
      opt.hub_wait_ms = static_cast<int>(std::llround(1e3 * std::stod(value())));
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
  opt.config = cfg;
  return hrc::runs::run_process(opt);
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const hrc::InputError& e) {
    std::cerr << "hrc_runtime: " << e.what() << "\n";
    return hrc::runs::kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "hrc_runtime: " << e.what() << "\n";
    return hrc::runs::kExitError;
  }
}
