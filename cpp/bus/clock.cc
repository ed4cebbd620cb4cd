#include "bus/clock.h"

#include <hrc/sim_clock_t.hpp>
#include <algorithm>
#include <random>

namespace hrc::bus {

void SimClock::set(int64_t utime) {
  if (utime < now_) {
    throw InputError("simulated time cannot go back: asked for " + std::to_string(utime) +
                     " us, it is already " + std::to_string(now_) + " us");
  }
  now_ = utime;
}

void SimClock::advance(int64_t dt_us) {
  if (dt_us <= 0) {
    throw InputError("a simulated clock step must be positive, got " + std::to_string(dt_us) +
                     " us");
  }
  now_ += dt_us;
}

namespace {
// A run id nobody can guess from the seed or the time: it only has to differ between
// runs, so that a tick of another run (or an invented one) is told apart.
int64_t draw_run_id() {
  std::random_device rd;
  for (;;) {
    const uint64_t id = (uint64_t{rd()} << 32) | rd();
    if (id != 0) return static_cast<int64_t>(id);
  }
}
}  // namespace

LockstepOwner::LockstepOwner(Bus& bus, std::vector<std::string> followers, int ack_timeout_ms,
                             int64_t run_id)
    : bus_(bus),
      followers_(std::move(followers)),
      ack_timeout_ms_(ack_timeout_ms),
      run_id_(run_id != 0 ? run_id : draw_run_id()) {
  if (ack_timeout_ms_ <= 0) {
    throw InputError("the lockstep ack timeout must be positive [ms]");
  }
  for (const auto& f : followers_) last_ack_[f] = std::chrono::steady_clock::now();
  bus_.subscribe_msg<hrc::sim_clock_t>(
      kChannelSimAck, [this](const std::string& channel, const hrc::sim_clock_t& ack) {
        if (ack.run_id != run_id_) {
          bus_.count_rejected(channel, "an ack of another run");
          return;
        }
        if (ack.step == waiting_step_ && ack.phase == waiting_phase_) {
          acked_.insert(ack.component);
        }
        last_ack_[ack.component] = std::chrono::steady_clock::now();
      });
}

void LockstepOwner::publish_tick(int64_t step, int64_t utime, int8_t phase,
                                 const std::string& component) {
  hrc::sim_clock_t tick;
  tick.utime = utime;
  tick.step = step;
  tick.run_id = run_id_;
  tick.phase = phase;
  tick.component = component;
  bus_.publish_msg(kChannelSimClock, tick);
}

void LockstepOwner::pump_once(int timeout_ms) {
  if (pump_) {
    pump_();
    bus_.handle_pending(std::min(timeout_ms, 1));
  } else {
    bus_.handle_pending(timeout_ms);
  }
}

void LockstepOwner::abort(int64_t utime, const std::string& who) {
  const std::string why = who + " stopped answering";
  // Repeated, as a tick: one copy may be lost while the hub restarts.
  for (int i = 0; i < 3; ++i) {
    publish_tick(-2, utime, hrc::sim_clock_t::RUN, who);
    pump_once(20);
  }
  throw RunAborted(who, "lockstep: " + why + " (no ack for " + std::to_string(ack_timeout_ms_) +
                            " ms); the run was ended for everyone: check that process and "
                            "the hub");
}

void LockstepOwner::phase(int8_t phase, int64_t step, int64_t utime, int timeout_ms) {
  using Steady = std::chrono::steady_clock;
  waiting_step_ = step;
  waiting_phase_ = phase;
  acked_.clear();
  publish_tick(step, utime, phase);
  const auto start = Steady::now();
  const auto deadline = start + std::chrono::milliseconds(timeout_ms);
  auto next_repeat = start + std::chrono::milliseconds(100);
  auto all_acked = [&] {
    for (const auto& f : followers_) {
      if (!acked_.count(f)) return false;
    }
    return true;
  };
  while (!all_acked()) {
    const auto now = Steady::now();
    if (now > deadline) {
      std::string missing;
      for (const auto& f : followers_) {
        if (!acked_.count(f)) missing += (missing.empty() ? "" : ", ") + f;
      }
      if (step == 0 && phase == hrc::sim_clock_t::PREPARE) {
        throw Error("lockstep: no ack for the handshake from " + missing + " within " +
                    std::to_string(timeout_ms) +
                    " ms: check those components run on the same LCM URL");
      }
      abort(utime, missing);
    }
    // Repeated: a tick lost while the hub restarted, or a follower that was restarted.
    if (now > next_repeat) {
      publish_tick(step, utime, phase);
      next_repeat = now + std::chrono::milliseconds(100);
    }
    pump_once(10);
  }
  wait_s_ += std::chrono::duration<double>(Steady::now() - start).count();
}

void LockstepOwner::handshake(int64_t utime, int timeout_ms) {
  phase(hrc::sim_clock_t::PREPARE, 0, utime, timeout_ms);
  const auto now = std::chrono::steady_clock::now();
  for (const auto& f : followers_) last_ack_[f] = now;
  phase(hrc::sim_clock_t::RUN, 0, utime, std::max(timeout_ms, ack_timeout_ms_));
}

void LockstepOwner::tick(int64_t step, int64_t utime) {
  if (step <= waiting_step_) {
    throw InputError("lockstep steps must increase: " + std::to_string(step) + " after " +
                     std::to_string(waiting_step_));
  }
  phase(hrc::sim_clock_t::PREPARE, step, utime, ack_timeout_ms_);
  phase(hrc::sim_clock_t::RUN, step, utime, ack_timeout_ms_);
}

void LockstepOwner::tick_paced(int64_t step, int64_t utime,
                               std::chrono::steady_clock::time_point until) {
  if (step <= waiting_step_) {
    throw InputError("lockstep steps must increase: " + std::to_string(step) + " after " +
                     std::to_string(waiting_step_));
  }
  waiting_step_ = step;
  waiting_phase_ = hrc::sim_clock_t::RUN;
  publish_tick(step, utime, hrc::sim_clock_t::RUN);
  for (;;) {
    const auto now = std::chrono::steady_clock::now();
    std::string missing;
    for (const auto& f : followers_) {
      if (now - last_ack_[f] > std::chrono::milliseconds(ack_timeout_ms_)) {
        missing += (missing.empty() ? "" : ", ") + f;
      }
    }
    if (!missing.empty()) abort(utime, missing);
    if (now >= until) break;
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - now).count();
    pump_once(static_cast<int>(std::clamp<int64_t>(left, 0, 10)));
  }
}

void LockstepOwner::finish(int64_t utime) {
  waiting_step_ = -1;
  publish_tick(-1, utime, hrc::sim_clock_t::RUN);
  bus_.handle_pending(0);
}

LockstepFollower::LockstepFollower(Bus& bus, std::string name, TickFn on_tick, int64_t run_id)
    : bus_(bus), name_(std::move(name)), on_tick_(std::move(on_tick)), run_id_(run_id) {
  bus_.subscribe_msg<hrc::sim_clock_t>(
      kChannelSimClock,
      [this](const std::string&, const hrc::sim_clock_t& tick) { on_clock(tick); });
}

void LockstepFollower::on_clock(const hrc::sim_clock_t& tick) {
  if (tick.step == -2 && run_id_ != 0 && tick.run_id == run_id_) {
    aborted_by_ = tick.component.empty() ? "the clock owner" : tick.component;
    finished_ = true;
    return;
  }
  if (!tick.component.empty()) return;  // an ack on the wrong channel: not a tick
  if (run_id_ == 0 && tick.step == 0 && tick.run_id != 0) run_id_ = tick.run_id;
  if (tick.run_id != run_id_ || run_id_ == 0) {
    bus_.count_rejected(kChannelSimClock, run_id_ == 0 ? "a tick before the handshake"
                                                       : "a tick of another run");
    return;
  }
  last_tick_ = std::chrono::steady_clock::now();
  if (tick.step < 0) {
    finished_ = true;
    return;
  }
  if (tick.step > last_step_ && tick.utime < utime_) {
    throw InputError("lockstep tick " + std::to_string(tick.step) +
                     " goes back in time: check only one clock owner runs");
  }
  if (tick.phase == hrc::sim_clock_t::PREPARE) {
    if (tick.step > last_step_ && !holding_) {
      bus_.hold_arrivals({kChannelSimClock, kChannelSimAck});  // the protocol's own
      holding_ = true;
    }
  } else if (tick.step > last_step_) {
    utime_ = tick.utime;
    on_tick_(tick.step, tick.utime);
    last_step_ = tick.step;
    release();
  }
  hrc::sim_clock_t ack;
  ack.utime = tick.utime;
  ack.step = tick.step;
  ack.run_id = run_id_;
  ack.phase = tick.phase;
  ack.component = name_;
  bus_.publish_msg(kChannelSimAck, ack);
}

void LockstepFollower::release() {
  if (holding_) bus_.release_arrivals();
  holding_ = false;
}

void LockstepFollower::run(int idle_timeout_ms) {
  using Steady = std::chrono::steady_clock;
  last_tick_ = Steady::now();
  while (!finished_) {
    bus_.handle_pending(100);
    if (!finished_ && Steady::now() - last_tick_ > std::chrono::milliseconds(idle_timeout_ms)) {
      release();  // what arrived last is logged and counted
      throw RunAborted("the clock owner",
                       "lockstep follower " + name_ + ": no tick for " +
                           std::to_string(idle_timeout_ms) +
                           " ms: the clock owner stopped answering (is it running, on the "
                           "same LCM URL?)");
    }
  }
  release();  // an abort can come between PREPARE and RUN
  if (!aborted_by_.empty()) {
    throw RunAborted(aborted_by_, "lockstep follower " + name_ +
                                      ": the clock owner ended the run: " + aborted_by_ +
                                      " stopped answering");
  }
}

}  // namespace hrc::bus
