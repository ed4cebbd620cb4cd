#include "runs/run_fields.h"

#include <sstream>
#include <type_traits>
#include <utility>

#include "common/error.h"

namespace hrc::runs {

const std::vector<RunConfigField>& run_config_fields() {
  using C = RunConfig;
  static const std::vector<RunConfigField> fields{
      {"profile", &C::profile, "--profile", "NAME",
       "the worker: sim.parse_profile key/values; the option names a shipped one"},
      {"seed", &C::seed, "--seed", "N", "seed of the worker's random streams"},
      {"task_index", &C::task_index, "--task-index", "N",
       "task number in the study (>= demo_tasks: after the demonstrations)"},
      {"mode", &C::mode, "--mode", "MODE", "rule_based, operator, training or after_learning"},
      {"learning_path", &C::learning_path, "--learning", "PATH",
       "teaching journal of the learning modes (training appends to it)"},
      {"reteach", &C::reteach, "--reteach", "",
       "after_learning keeps learning from the worker's feedback"},
      {"ask_margin", &C::ask_margin, "--ask-margin", "M",
       "after_learning asks the worker below this Q* margin; 0 never"},
      {"lcm_url", &C::lcm_url, "--lcm", "URL", "LCM URL (memq://: all in this process)"},
      {"duration_s", &C::duration_s, "--duration", "S", "task time limit [s]"},
      {"stop_when_finished", &C::stop_when_finished, "--no-early-stop", "",
       "stop once every product is stored (the option: run the full duration)"},
      {"model_dir", &C::model_dir, "--model", "DIR", "cell-model bundle (needed by rule_based)"},
      {"log_path", &C::log_path, "--log", "PATH",
       "write every message this process receives to an LCM log"},
      {"tick_us", &C::tick_us, "--tick-us", "N", "lockstep tick [us]"},
      {"control_rate_hz", &C::control_rate_hz, "--control-rate", "HZ",
       "robot control and physics rate [Hz]"},
      {"robot_state_rate_hz", &C::robot_state_rate_hz, "--robot-state-rate", "HZ",
       "HRC_ROBOT_STATE rate [Hz]"},
      {"skeleton_rate_hz", &C::skeleton_rate_hz, "--skeleton-rate", "HZ",
       "HRC_SKELETON rate [Hz]"},
      {"decision_period_s", &C::decision_period_s, "--decision-period", "S",
       "fastest re-decision while the robot idles [s]"},
  };
  return fields;
}

const char* RunConfigField::type() const {
  return std::visit(
      [](auto m) -> const char* {
        using T = std::decay_t<decltype(std::declval<RunConfig&>().*m)>;
        if constexpr (std::is_same_v<T, std::string> || std::is_same_v<T, selection::Mode>) {
          return "str";
        }
        if constexpr (std::is_same_v<T, bool>) return "bool";
        if constexpr (std::is_same_v<T, double>) return "float";
        if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) return "int";
        return "map";
      },
      member);
}

std::string RunConfigField::default_text() const {
  const RunConfig c;
  return std::visit(
      [&](auto m) -> std::string {
        using T = std::decay_t<decltype(c.*m)>;
        std::ostringstream os;
        if constexpr (std::is_same_v<T, std::map<std::string, std::string>>) {
          const auto base = (c.*m).find("base");
          if (base != (c.*m).end()) os << base->second;
        } else if constexpr (std::is_same_v<T, bool>) {
          os << (c.*m ? "true" : "false");
        } else if constexpr (std::is_same_v<T, selection::Mode>) {
          os << selection::mode_name(c.*m);
        } else {
          os << c.*m;
        }
        return os.str();
      },
      member);
}

const RunConfigField* field_by_flag(const std::string& flag) {
  for (const auto& f : run_config_fields()) {
    if (flag == f.flag) return &f;
  }
  return nullptr;
}

void set_from_text(RunConfig& config, const RunConfigField& field, const std::string& text) {
  std::visit(
      [&](auto m) {
        using T = std::decay_t<decltype(config.*m)>;
        if constexpr (std::is_same_v<T, std::string>) {
          config.*m = text;
        } else if constexpr (std::is_same_v<T, selection::Mode>) {
          config.*m = selection::mode_from_name(text);
        } else if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>) {
          std::istringstream in(text);
          T v{};
          in >> v;
          if (!in || !in.eof() || (std::is_unsigned_v<T> && text.find('-') != std::string::npos)) {
            throw InputError(std::string(field.flag) + " needs " +
                             (std::is_integral_v<T> ? "an integer" : "a number") + ", got '" +
                             text + "'");
          }
          config.*m = v;
        } else {
          throw InputError(std::string(field.flag) + " is not set from one value");
        }
      },
      field.member);
}

}  // namespace hrc::runs
