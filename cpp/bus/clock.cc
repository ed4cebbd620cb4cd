#include "bus/clock.h"

#include <hrc/sim_clock_t.hpp>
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
  bus_.subscribe_msg<hrc::sim_clock_t>(
      kChannelSimAck, [this](const std::string& channel, const hrc::sim_clock_t& ack) {
        if (ack.run_id != run_id_) {
          bus_.count_rejected(channel, "an ack of another run");
          return;
        }
        if (ack.step == waiting_step_) acked_.insert(ack.component);
      });
}

void LockstepOwner::publish_tick(int64_t step, int64_t utime) {
  hrc::sim_clock_t tick;
  tick.utime = utime;
  tick.step = step;
  tick.run_id = run_id_;
  bus_.publish_msg(kChannelSimClock, tick);
}

void LockstepOwner::wait_acks(int64_t step, int timeout_ms, bool republish, int64_t utime) {
  using Steady = std::chrono::steady_clock;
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
      throw Error("lockstep: no ack for step " + std::to_string(step) + " from " + missing +
                  " within " + std::to_string(timeout_ms) +
                  " ms: check those components run on the same LCM URL");
    }
    if (republish && now > next_repeat) {
      publish_tick(step, utime);
      next_repeat = now + std::chrono::milliseconds(100);
    }
    if (pump_) {
      pump_();
      bus_.handle_pending(1);
    } else {
      bus_.handle_pending(10);
    }
  }
  wait_s_ += std::chrono::duration<double>(Steady::now() - start).count();
}

void LockstepOwner::handshake(int64_t utime, int timeout_ms) {
  waiting_step_ = 0;
  acked_.clear();
  publish_tick(0, utime);
  wait_acks(0, timeout_ms, true, utime);
}

void LockstepOwner::tick(int64_t step, int64_t utime) {
  if (step <= waiting_step_) {
    throw InputError("lockstep steps must increase: " + std::to_string(step) + " after " +
                     std::to_string(waiting_step_));
  }
  waiting_step_ = step;
  acked_.clear();
  publish_tick(step, utime);
  wait_acks(step, ack_timeout_ms_, false, utime);
}

void LockstepOwner::finish(int64_t utime) {
  waiting_step_ = -1;
  publish_tick(-1, utime);
  bus_.handle_pending(0);
}

LockstepFollower::LockstepFollower(Bus& bus, std::string name, TickFn on_tick, int64_t run_id)
    : bus_(bus), name_(std::move(name)), on_tick_(std::move(on_tick)), run_id_(run_id) {
  bus_.subscribe_msg<hrc::sim_clock_t>(
      kChannelSimClock,
      [this](const std::string&, const hrc::sim_clock_t& tick) { on_clock(tick); });
}

void LockstepFollower::on_clock(const hrc::sim_clock_t& tick) {
  if (!tick.component.empty()) return;  // an ack on the wrong channel: not a tick
  if (run_id_ == 0 && tick.step == 0 && tick.run_id != 0) run_id_ = tick.run_id;
  if (tick.run_id != run_id_ || run_id_ == 0) {
    bus_.count_rejected(kChannelSimClock, run_id_ == 0 ? "a tick before the handshake"
                                                       : "a tick of another run");
    return;
  }
  if (tick.step < 0) {
    finished_ = true;
    return;
  }
  if (tick.step > last_step_) {
    if (tick.utime < utime_) {
      throw InputError("lockstep tick " + std::to_string(tick.step) +
                       " goes back in time: check only one clock owner runs");
    }
    utime_ = tick.utime;
    on_tick_(tick.step, tick.utime);
    last_step_ = tick.step;
  }
  hrc::sim_clock_t ack;
  ack.utime = tick.utime;
  ack.step = tick.step;
  ack.run_id = run_id_;
  ack.component = name_;
  bus_.publish_msg(kChannelSimAck, ack);
}

void LockstepFollower::run(int idle_timeout_ms) {
  using Steady = std::chrono::steady_clock;
  auto last = Steady::now();
  while (!finished_) {
    if (bus_.handle_pending(100) > 0) {
      last = Steady::now();
    } else if (Steady::now() - last > std::chrono::milliseconds(idle_timeout_ms)) {
      throw Error("lockstep follower " + name_ + ": no message for " +
                  std::to_string(idle_timeout_ms) + " ms: is the clock owner running?");
    }
  }
}

}  // namespace hrc::bus
