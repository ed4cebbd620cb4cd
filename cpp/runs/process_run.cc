#include "runs/process_run.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <thread>

#include "bus/clock.h"

namespace hrc::runs {
namespace {

bool starts_with(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

/// The q-quantile of @p v by linear interpolation (numpy's default); NaN if empty.
double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double at = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<size_t>(std::floor(at));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (at - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

nlohmann::json number_or_null(double x) {
  return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr);
}

nlohmann::json to_json(const TaskSummary& s) {
  nlohmann::json m = nlohmann::json::object();
  for (const auto& [ch, st] : s.messages) {
    m[ch] = {{"published", st.published}, {"received", st.received},
             {"decode_errors", st.decode_errors}, {"rejected", st.rejected}, {"lost", st.lost}};
  }
  const auto& lat = s.command_latency_ms;
  return {{"mode", selection::mode_name(s.mode)},
          {"seed", s.seed},
          {"ended", s.ended},
          {"partial", s.partial},
          {"sim_duration_s", s.sim_duration_s},
          {"wall_s", s.wall_s},
          {"cpu_s", s.cpu_s},
          {"achievement_rate", s.achievement_rate},
          {"assemblies_made", s.assemblies_made},
          {"stored", s.stored},
          {"finished", s.finished},
          {"access_visits", s.access.visits},
          {"access_recognized", s.access.recognized},
          {"access_accuracy", number_or_null(s.access.rate())},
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
          {"robot_tasks_timed_out", s.robot_tasks_timed_out},
          {"robot_silent_stops", s.robot_silent_stops},
          {"nan_wrist_frames", s.recognizer.nan_wrist},
          {"backwards_frames", s.recognizer.backwards_time},
          {"future_frames", s.recognizer.future_time},
          {"decode_errors", s.decode_errors},
          {"rejected", s.rejected},
          {"logged_events", s.logged_events},
          {"messages_lost", s.messages_lost},
          {"hub_reconnects", s.hub_reconnects},
          {"command_latency_ms",
           {{"count", lat.size()},
            {"p50", number_or_null(quantile(lat, 0.5))},
            {"p95", number_or_null(quantile(lat, 0.95))},
            {"max", number_or_null(lat.empty() ? std::nan("") : *std::max_element(lat.begin(), lat.end()))}}},
          {"messages", m}};
}

std::string join_names(const std::vector<std::unique_ptr<bus::Component>>& all) {
  std::string name;
  for (const auto& c : all) name += (name.empty() ? "" : "+") + c->name();
  return name;
}

}  // namespace

std::string summary_json(const TaskSummary& s) { return to_json(s).dump(2) + "\n"; }

void write_summary(const std::string& path, const TaskSummary& s) {
  if (path.empty()) {
    std::cerr << s.to_string() << "\n";
    return;
  }
  const std::string text = summary_json(s);
  if (path == "-") {
    std::cout << text << std::flush;
    return;
  }
  // Written beside and renamed: a reader never sees half a summary.
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << text;
    out.flush();
    if (!out) throw Error("could not write the summary " + tmp + ": is the disk full?");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw Error("could not move the summary into place at " + path + ": " + ec.message());
}

int run_process(const ProcessOptions& o) {
  const RunConfig& cfg = o.config;
  cfg.validate();
  const bool memq = starts_with(cfg.lcm_url, "memq://");
  if (!o.clock_owner && memq) {
    if (!(o.components.size() == 1 && o.components[0] == "all")) {
      throw InputError("on memq:// every component runs in this process: use --component all");
    }
    const TaskSummary s = EmbeddedRun(cfg).run();
    write_summary(o.summary_path, s);
    return s.decode_errors + s.rejected > 0 ? kExitRefusedMessages : kExitOk;
  }
  if (o.clock_owner && o.pacing == Pacing::kWall) {
    std::cerr << "hrc_runtime: the clock is paced by wall time: this run is not reproducible "
                 "(the same seed can give different logs); use lockstep for that\n";
  }

  const auto wall0 = std::chrono::steady_clock::now();
  int64_t now = 0;
  auto clock = [&now] { return now; };
  ComponentSet set = make_components(cfg, o.components);
  const std::string name = o.name.empty() ? join_names(set.components) : o.name;
  // This process's components follow the clock on their own connection, so the owner's
  // ticks reach them through the hub in order with everyone else's messages.
  std::unique_ptr<bus::LcmBus> bus;
  std::unique_ptr<DecisionTally> tally;
  std::unique_ptr<bus::LockstepFollower> follower;
  if (!set.components.empty()) {
    bus = std::make_unique<bus::LcmBus>(cfg.lcm_url, cfg.log_path, clock, o.hub_wait_ms);
    tally = std::make_unique<DecisionTally>(*bus);
    for (auto& c : set.components) c->on_start(*bus, 0);
    follower = std::make_unique<bus::LockstepFollower>(
        *bus, name,
        [&, first = true](int64_t step, int64_t utime) mutable {
          now = utime;
          if (first) {
            for (auto& c : set.components) c->set_run_id(follower->run_id());
          }
          if (first && step > 0) {
            // Started again mid-run: join at this tick.
            std::cerr << "hrc_runtime: " << name << " joins the run at step " << step << " ("
                      << 1e-6 * static_cast<double>(utime) << " s)\n";
            for (auto& c : set.components) c->on_join(utime);
          }
          first = false;
          for (auto& c : set.components) c->on_tick(utime);
        },
        o.run_id);
  }
  std::string ended = "completed";
  int status = kExitOk;
  int64_t refused = 0;  // messages refused on this process's buses
  try {
    if (o.clock_owner) {
      bus::LcmBus clock_bus(cfg.lcm_url, "", nullptr, o.hub_wait_ms);
      std::vector<std::string> followers = o.expect;
      if (follower) followers.push_back(name);
      bus::LockstepOwner lockstep(clock_bus, followers, o.ack_timeout_ms, o.run_id);
      std::cerr << "hrc_runtime: clock owner: run id " << lockstep.run_id()
                << " (a follower started again joins with --run-id " << lockstep.run_id()
                << ")\n";
      if (bus) lockstep.set_pump([&] { bus->handle_pending(0); });
      try {
        lockstep.handshake(0);
        const auto end_us = static_cast<int64_t>(std::llround(cfg.duration_s * 1e6));
        const auto start = std::chrono::steady_clock::now();
        int64_t step = 1;
        for (int64_t t = cfg.tick_us; t <= end_us; t += cfg.tick_us, ++step) {
          if (o.pacing == Pacing::kWall) {
            lockstep.tick_paced(step, t, start + std::chrono::microseconds(t));
          } else {
            lockstep.tick(step, t);
          }
        }
        lockstep.finish(end_us);
        std::cerr << "hrc_runtime: clock owner: " << step - 1 << " ticks, " << lockstep.wait_s()
                  << " s waiting for acks\n";
        if (bus) {
          for (int i = 0; i < 50 && !follower->finished(); ++i) bus->handle_pending(10);
        }
      } catch (const bus::RunAborted&) {
        for (const auto& [ch, st] : clock_bus.stats()) refused += st.decode_errors + st.rejected;
        throw;
      }
      for (const auto& [ch, st] : clock_bus.stats()) refused += st.decode_errors + st.rejected;
      if (refused > 0) {
        std::cerr << "hrc_runtime: clock owner: " << refused
                  << " messages refused on the clock's connection\n";
      }
    } else if (follower) {
      follower->run(o.idle_timeout_ms);
    }
  } catch (const bus::RunAborted& e) {
    std::cerr << "hrc_runtime: " << e.what() << "\n";
    ended = "aborted: " + e.who() + " stopped answering";
    status = kExitAborted;
  }
  for (auto& c : set.components) c->on_stop(now);
  if (bus) {
    bus->flush_log();
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    TaskSummary s = summarize(cfg, set, *bus, *tally, 1e-6 * static_cast<double>(now), wall);
    s.ended = ended;
    s.partial = status == kExitAborted;
    if (set.robot && o.pacing == Pacing::kWall) s.command_latency_ms = set.robot->command_latencies_ms();
    write_summary(o.summary_path, s);
    refused += s.decode_errors + s.rejected;
  }
  if (status != kExitOk) return status;
  return refused > 0 ? kExitRefusedMessages : kExitOk;
}

}  // namespace hrc::runs
