#include "sim/profile.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <type_traits>

#include "common/error.h"

namespace hrc::sim {
namespace {

/// Calls f(key, field) for every numeric field, in a fixed order; f takes double& or int&.
template <class Profile, class F>
void visit_fields(Profile& p, F&& f) {
  f("hand_speed", p.hand_speed);
  f("reach_time_min", p.reach_time_min);
  f("reach_jitter", p.reach_jitter);
  f("lift_height", p.lift_height);
  f("tremor", p.tremor);
  f("dwell_ws1.median", p.dwell_ws1.median);
  f("dwell_ws1.spread", p.dwell_ws1.spread);
  f("dwell_ws2_small.median", p.dwell_ws2_small.median);
  f("dwell_ws2_small.spread", p.dwell_ws2_small.spread);
  f("dwell_ws2_large.median", p.dwell_ws2_large.median);
  f("dwell_ws2_large.spread", p.dwell_ws2_large.spread);
  f("dwell_place.median", p.dwell_place.median);
  f("dwell_place.spread", p.dwell_place.spread);
  f("wrist_noise", p.wrist_noise);
  f("dropout_rate", p.dropout_rate);
  f("station_offset", p.station_offset);
  f("visit_scatter", p.visit_scatter);
  f("demo_tasks", p.demo_tasks);
  f("drift_per_task", p.drift_per_task);
  f("drift_max", p.drift_max);
  f("scatter_after_demo", p.scatter_after_demo);
  f("error_rate", p.error_rate);
  f("error_dwell_fraction.median", p.error_dwell_fraction.median);
  f("error_dwell_fraction.spread", p.error_dwell_fraction.spread);
  f("error_leave_distance", p.error_leave_distance);
  f("pass_over_prob", p.pass_over_prob);
  f("pass_over_radius", p.pass_over_radius);
  f("pass_over_linger.median", p.pass_over_linger.median);
  f("pass_over_linger.spread", p.pass_over_linger.spread);
  f("neighbour_rest_prob", p.neighbour_rest_prob);
  f("neighbour_rest.median", p.neighbour_rest.median);
  f("neighbour_rest.spread", p.neighbour_rest.spread);
  f("notice_prob", p.notice_prob);
  f("notice_delay.median", p.notice_delay.median);
  f("notice_delay.spread", p.notice_delay.spread);
  f("wait_patience_s", p.wait_patience_s);
  f("idle_patience_s", p.idle_patience_s);
  f("mistype_prob", p.mistype_prob);
  f("revise_prob", p.revise_prob);
  f("revise_delay.median", p.revise_delay.median);
  f("revise_delay.spread", p.revise_delay.spread);
  f("answer_prob", p.answer_prob);
}

void require(bool ok, const std::string& key, double value, const std::string& rule) {
  if (!ok || !std::isfinite(value)) {
    std::ostringstream os;
    os << "worker profile: " << key << " = " << value << " is invalid: " << rule;
    throw ModelError(os.str());
  }
}

void check_probability(const std::string& key, double v) {
  require(v >= 0.0 && v <= 1.0, key, v, "use a probability in [0, 1]");
}

void check_non_negative(const std::string& key, double v, const std::string& unit) {
  require(v >= 0.0, key, v, "use a value >= 0 " + unit);
}

void check_positive(const std::string& key, double v, const std::string& unit) {
  require(v > 0.0, key, v, "use a value > 0 " + unit);
}

std::map<std::string, WorkerProfile> make_profiles() {
  std::map<std::string, WorkerProfile> m;

  // A worker who knows the task: quick, reproducible, attentive.
  WorkerProfile skilled;
  skilled.name = "skilled";
  skilled.hand_speed = 0.9;
  skilled.reach_time_min = 0.4;
  skilled.reach_jitter = 0.1;
  skilled.dwell_ws1 = {3.0, 0.2};
  skilled.dwell_ws2_small = {18.0, 0.15};
  skilled.dwell_ws2_large = {32.0, 0.15};
  skilled.dwell_place = {1.5, 0.2};
  skilled.station_offset = 0.01;
  skilled.visit_scatter = 0.01;
  skilled.error_rate = 0.02;
  skilled.notice_prob = 0.95;
  skilled.notice_delay = {1.5, 0.25};
  m.emplace(skilled.name, skilled);

  WorkerProfile average;
  average.name = "average";
  m.emplace(average.name, average);

  WorkerProfile slow;
  slow.name = "slow";
  // Slow but still done within the 5-minute task with a perfect robot (§VI.A).
  slow.hand_speed = 0.5;
  slow.reach_time_min = 0.7;
  slow.reach_jitter = 0.2;
  slow.dwell_ws1 = {5.0, 0.25};
  slow.dwell_ws2_small = {30.0, 0.2};
  slow.dwell_ws2_large = {49.0, 0.2};
  slow.dwell_place = {2.5, 0.25};
  slow.station_offset = 0.025;
  slow.visit_scatter = 0.02;
  slow.notice_prob = 0.8;
  slow.notice_delay = {4.0, 0.3};
  m.emplace(slow.name, slow);

  // Cause 1 (paper 000 §VI.B): tight, reproducible demonstrations give small SKTs; after
  // the demonstration phase the worker works a few cm away and less reproducibly.
  WorkerProfile small_skt = average;
  small_skt.name = "small_skt";
  small_skt.station_offset = 0.005;
  small_skt.visit_scatter = 0.006;
  small_skt.drift_per_task = 0.03;
  small_skt.drift_max = 0.09;
  small_skt.scatter_after_demo = 3.0;
  m.emplace(small_skt.name, small_skt);

  // Cause 2: reaches pass over and rest near the neighbouring station (WS2-WS4 and
  // WS3-WS4 are close in the layout), so a neighbouring SKT is accessed by accident.
  WorkerProfile close_skts = average;
  close_skts.name = "close_skts";
  close_skts.pass_over_prob = 0.6;
  close_skts.pass_over_radius = 0.20;
  close_skts.pass_over_linger = {0.8, 0.3};
  close_skts.neighbour_rest_prob = 0.4;
  close_skts.neighbour_rest = {2.5, 0.3};
  m.emplace(close_skts.name, close_skts);

  // Cause 3: human errors whose aborted visit lasts about as long as real work, i.e.
  // longer than the work-time threshold that is meant to detect them.
  WorkerProfile late_error = average;
  late_error.name = "late_error";
  // With the fitting's default threshold of half the median work time, 0.7 +- 0.1 in
  // log units puts > 99.9 % of these errors over it.
  late_error.error_rate = 0.15;
  late_error.error_dwell_fraction = {0.7, 0.1};
  m.emplace(late_error.name, late_error);

  // So focused on the work that wrong robot actions mostly go unnoticed (§VII).
  WorkerProfile careless = average;
  careless.name = "careless";
  careless.notice_prob = 0.2;
  careless.notice_delay = {6.0, 0.4};
  m.emplace(careless.name, careless);

  // The fastest hand the safety of the cell must hold for (paper 000 §IV): short, quick
  // reaches whose minimum-jerk peak (1.875 x the mean speed) passes 2 m/s on the longer
  // paths between stations, as fast as workers reach in ISO/TS 15066's body-speed studies.
  WorkerProfile fast_reach = skilled;
  fast_reach.name = "fast_reach";
  fast_reach.hand_speed = 1.2;
  fast_reach.reach_time_min = 0.2;
  fast_reach.reach_jitter = 0.1;
  m.emplace(fast_reach.name, fast_reach);

  for (const auto& [name, p] : m) p.validate();
  return m;
}

}  // namespace

void Lognormal::validate(const std::string& name) const {
  check_positive(name + ".median", median, "(the median of a lognormal)");
  check_non_negative(name + ".spread", spread, "(sd of the log)");
}

void WorkerProfile::validate() const {
  check_positive("hand_speed", hand_speed, "[m/s]");
  check_positive("reach_time_min", reach_time_min, "[s]");
  check_non_negative("reach_jitter", reach_jitter, "[-]");
  check_non_negative("lift_height", lift_height, "[m]");
  require(lift_height <= 0.5, "lift_height", lift_height, "use at most 0.5 [m]");
  check_non_negative("tremor", tremor, "[m]");
  dwell_ws1.validate("dwell_ws1");
  dwell_ws2_small.validate("dwell_ws2_small");
  dwell_ws2_large.validate("dwell_ws2_large");
  dwell_place.validate("dwell_place");
  require(dwell_ws2_large.median > dwell_ws2_small.median, "dwell_ws2_large.median",
          dwell_ws2_large.median,
          "assembling 13 blocks must take longer than 7: make it > dwell_ws2_small.median");
  check_non_negative("wrist_noise", wrist_noise, "[m]");
  require(dropout_rate >= 0.0 && dropout_rate < 1.0, "dropout_rate", dropout_rate,
          "use a probability in [0, 1)");
  check_non_negative("station_offset", station_offset, "[m]");
  check_non_negative("visit_scatter", visit_scatter, "[m]");
  require(demo_tasks >= 0, "demo_tasks", demo_tasks, "use a task count >= 0");
  check_non_negative("drift_per_task", drift_per_task, "[m]");
  check_non_negative("drift_max", drift_max, "[m]");
  check_positive("scatter_after_demo", scatter_after_demo, "(a factor)");
  check_probability("error_rate", error_rate);
  require(error_rate < 1.0, "error_rate", error_rate,
          "use < 1: a worker who always redoes never finishes");
  error_dwell_fraction.validate("error_dwell_fraction");
  check_non_negative("error_leave_distance", error_leave_distance, "[m]");
  check_probability("pass_over_prob", pass_over_prob);
  check_positive("pass_over_radius", pass_over_radius, "[m]");
  pass_over_linger.validate("pass_over_linger");
  check_probability("neighbour_rest_prob", neighbour_rest_prob);
  neighbour_rest.validate("neighbour_rest");
  check_probability("notice_prob", notice_prob);
  notice_delay.validate("notice_delay");
  check_positive("wait_patience_s", wait_patience_s, "[s]");
  check_positive("idle_patience_s", idle_patience_s, "[s]");
  check_probability("mistype_prob", mistype_prob);
  check_probability("revise_prob", revise_prob);
  revise_delay.validate("revise_delay");
  check_probability("answer_prob", answer_prob);
}

std::map<std::string, double> WorkerProfile::to_map() const {
  std::map<std::string, double> out;
  visit_fields(*this, [&](const char* key, const auto& v) {
    out[key] = static_cast<double>(v);
  });
  return out;
}

std::string WorkerProfile::to_string() const {
  std::ostringstream os;
  os << "WorkerProfile(name = " << name;
  visit_fields(*this, [&](const char* key, const auto& v) { os << ", " << key << " = " << v; });
  os << ")";
  return os.str();
}

const std::map<std::string, WorkerProfile>& profiles() {
  static const std::map<std::string, WorkerProfile> kProfiles = make_profiles();
  return kProfiles;
}

WorkerProfile profile(const std::string& name) {
  const auto& all = profiles();
  auto it = all.find(name);
  if (it == all.end()) {
    std::string names;
    for (const auto& [n, p] : all) names += (names.empty() ? "" : ", ") + n;
    throw InputError("unknown worker profile '" + name + "': use one of " + names);
  }
  return it->second;
}

WorkerProfile parse_profile(const std::map<std::string, std::string>& kv) {
  auto base = kv.find("base");
  WorkerProfile p = profile(base == kv.end() ? "average" : base->second);
  for (const auto& [key, text] : kv) {
    if (key == "base") continue;
    if (key == "name") {
      p.name = text;
      continue;
    }
    bool found = false;
    visit_fields(p, [&](const char* field, auto& v) {
      if (key != field) return;
      found = true;
      const char* begin = text.c_str();
      char* end = nullptr;
      errno = 0;
      const double value = std::strtod(begin, &end);
      if (end == begin || *end != '\0' || errno == ERANGE) {
        throw InputError("worker profile: key " + key + " has value '" + text +
                         "', which is not a number: write a decimal number");
      }
      using T = std::decay_t<decltype(v)>;
      if constexpr (std::is_integral_v<T>) {
        if (value != std::floor(value)) {
          throw InputError("worker profile: key " + key + " = '" + text +
                           "' must be a whole number");
        }
        v = static_cast<T>(value);
      } else {
        v = value;
      }
    });
    if (!found) {
      std::string keys = "base, name";
      visit_fields(p, [&](const char* field, const auto&) { keys += std::string(", ") + field; });
      throw InputError("worker profile: unknown key '" + key + "': use one of " + keys);
    }
  }
  p.validate();
  return p;
}

}  // namespace hrc::sim
