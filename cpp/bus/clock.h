#pragma once
/// @file Clocks: simulated (stepped, deterministic) and wall; the lockstep protocol that
/// steps several processes on one simulated clock over the bus.
///
/// Lockstep: the clock owner publishes a sim_clock_t tick (step k, utime t_k, empty
/// component) on HRC_SIM_CLOCK. A follower, on the tick, has already handled every
/// message published before the tick (LCM delivers in order through one hub); it runs
/// its components' on_tick(t_k), publishes their output, and acks with a sim_clock_t
/// (step k, utime t_k, its name) on HRC_SIM_ACK. The owner waits for every expected
/// ack before tick k + 1. Step 0 is the handshake: the owner repeats it until every
/// follower has acked it. A tick with step < 0 ends the run.
///
/// Every tick and ack carries the run's id, which the owner draws (or is given) and
/// announces in the handshake; a follower takes the id of the first handshake it hears
/// (or is given one), and from then on both sides reject and count (Bus::count_rejected)
/// ticks and acks of any other run: a stray or spoofed end-of-run tick does not end the
/// run, a forged ack does not stand in for a missing follower.

#include <chrono>
#include <cstdint>
#include <functional>
#include <set>
#include <string>
#include <vector>

#include <hrc/sim_clock_t.hpp>

#include "bus/bus.h"

namespace hrc::bus {

/// A source of time [us].
class Clock {
 public:
  virtual ~Clock() = default;
  /// Current time [us].
  virtual int64_t now_utime() const = 0;
};

/// Simulated time, advanced only by its owner; starts at @p start_utime [us].
class SimClock final : public Clock {
 public:
  explicit SimClock(int64_t start_utime = 0) : now_(start_utime) {}
  int64_t now_utime() const override { return now_; }
  /// Moves time to @p utime [us]; throws InputError if that is earlier than now.
  void set(int64_t utime);
  /// Moves time forward by @p dt_us [us] (> 0).
  void advance(int64_t dt_us);

 private:
  int64_t now_;
};

/// Wall time: microseconds since the Unix epoch, as LCM's timestamps.
class WallClock final : public Clock {
 public:
  int64_t now_utime() const override {
    return std::chrono::duration_cast<std::chrono::microseconds>(
               std::chrono::system_clock::now().time_since_epoch())
        .count();
  }
};

/// The clock owner's side of lockstep.
class LockstepOwner {
 public:
  /// @p followers: the names that must ack every tick. @p ack_timeout_ms [ms]: how long
  /// to wait for the acks of one tick before giving up with an Error naming the missing
  /// followers. @p run_id: this run's id; 0 draws a random one.
  LockstepOwner(Bus& bus, std::vector<std::string> followers, int ack_timeout_ms = 10000,
                int64_t run_id = 0);

  /// Repeats the step-0 tick at @p utime [us] until every follower acked it, for up to
  /// @p timeout_ms [ms]; throws Error naming the followers that never answered.
  void handshake(int64_t utime, int timeout_ms = 30000);
  /// Publishes tick @p step at @p utime [us] and waits for every ack. Messages that
  /// arrive meanwhile are dispatched to this bus's other handlers.
  void tick(int64_t step, int64_t utime);
  /// Publishes the end-of-run tick (step -1).
  void finish(int64_t utime);

  /// The id of this run, announced in the handshake and carried by every tick.
  int64_t run_id() const { return run_id_; }
  /// Wall time spent waiting for acks so far [s].
  double wait_s() const { return wait_s_; }
  /// Called on every pass of the ack wait (e.g. to service a second bus in this
  /// process whose components follow the clock).
  void set_pump(std::function<void()> pump) { pump_ = std::move(pump); }

 private:
  void wait_acks(int64_t step, int timeout_ms, bool republish, int64_t utime);
  void publish_tick(int64_t step, int64_t utime);

  Bus& bus_;
  std::vector<std::string> followers_;
  int ack_timeout_ms_;
  int64_t run_id_ = 0;
  int64_t waiting_step_ = -2;
  std::set<std::string> acked_;
  double wait_s_ = 0.0;
  std::function<void()> pump_;
};

/// A follower's side of lockstep: calls @p on_tick(step, utime) once per tick (a repeated
/// handshake tick is acked again but not re-run), then acks as @p name. @p run_id: the
/// run to follow; 0 follows the first handshake heard.
class LockstepFollower {
 public:
  using TickFn = std::function<void(int64_t step, int64_t utime)>;
  LockstepFollower(Bus& bus, std::string name, TickFn on_tick, int64_t run_id = 0);

  /// Handles messages until the end-of-run tick; throws Error if nothing at all arrives
  /// for @p idle_timeout_ms [ms] (the owner died).
  void run(int idle_timeout_ms = 60000);
  /// True once the end-of-run tick arrived.
  bool finished() const { return finished_; }
  /// Last simulated time seen [us].
  int64_t utime() const { return utime_; }
  /// The run followed; 0 until the first handshake.
  int64_t run_id() const { return run_id_; }

 private:
  void on_clock(const hrc::sim_clock_t& tick);

  Bus& bus_;
  std::string name_;
  TickFn on_tick_;
  int64_t run_id_;
  int64_t last_step_ = -1;
  int64_t utime_ = 0;
  bool finished_ = false;
};

}  // namespace hrc::bus
