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
#include "runs/run_fields.h"

namespace {

using hrc::runs::RunConfig;

// The options of the run itself come from the RunConfig field table (runs/run_fields.h);
// these are the process's own.
const char* kProcessUsage =
    "  --component NAMES   comma-separated: worker, recognizer, estimator, selector, robot,\n"
    "                      all, or none (default all)\n"
    "  --set KEY=VALUE     override a profile field (repeatable)\n"
    "  --summary PATH      write the summary as JSON ('-' for stdout)\n"
    "  --clock-owner       own the simulated clock and tick it\n"
    "  --expect NAMES      with --clock-owner: comma-separated follower names to wait for\n"
    "  --name NAME         this follower's name in acks (default: its components, joined by +)\n"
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

std::string usage() {
  std::ostringstream os;
  os << "usage: hrc_runtime [options]\n";
  for (const auto& f : hrc::runs::run_config_fields()) {
    std::string opt = f.flag;
    if (*f.value) opt += std::string(" ") + f.value;
    os << "  " << opt << std::string(opt.size() < 20 ? 20 - opt.size() : 1, ' ') << f.doc;
    const std::string d = f.default_text();
    if (!d.empty() && std::string(f.type()) != "bool") os << " (default " << d << ")";
    os << "\n";
  }
  os << kProcessUsage;
  return os.str();
}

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
      if (i + 1 >= argc) throw hrc::InputError(a + " needs a value\n" + usage());
      return argv[++i];
    };
    if (a == "--component") {
      opt.components = split(value());
      if (opt.components.size() == 1 && opt.components[0] == "none") opt.components.clear();
    } else if (a == "--profile") {
      profile = value();
    } else if (a == "--set") {
      const std::string kv = value();
      const auto eq = kv.find('=');
      if (eq == std::string::npos) throw hrc::InputError("--set needs KEY=VALUE, got " + kv);
      overrides[kv.substr(0, eq)] = kv.substr(eq + 1);
    } else if (const auto* f = hrc::runs::field_by_flag(a)) {
      if (const auto* b = std::get_if<bool RunConfig::*>(&f->member)) {
        const RunConfig defaults;
        cfg.*(*b) = !(defaults.*(*b));  // a bool's option sets the opposite of its default
      } else {
        hrc::runs::set_from_text(cfg, *f, value());
      }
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
    } else if (a == "--version") {
      std::cout << "hrc_runtime " << HRC_VERSION << "\n";
      return 0;
    } else if (a == "--help" || a == "-h") {
      std::cout << usage();
      return 0;
    } else {
      throw hrc::InputError("unknown option " + a + "\n" + usage());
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
