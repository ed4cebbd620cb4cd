#pragma once
/// @file Clocks: simulated (stepped, deterministic) and wall; the lockstep protocol that
/// steps several processes on one simulated clock over the bus.
///
/// Lockstep: every tick k (utime t_k) is published by the clock owner on HRC_SIM_CLOCK
/// in two phases, and each follower acks each on HRC_SIM_ACK (step, phase, its name):
///  - PREPARE k: the follower has now heard everything published before tick k (LCM
///    keeps one publisher's order through one hub, and every output of tick k-1 was
///    published before its publisher's ack of RUN k-1); from here on it holds what
///    arrives (Bus::hold_arrivals), but for ticks and acks.
///  - RUN k, sent once every follower acked PREPARE k: the follower runs its components'
///    on_tick(t_k), publishes their output, releases what it held, and acks.
/// So a follower's tick k sees exactly the output of ticks before k, as in the embedded
/// run, on any hub that relays a message to every subscriber before it relays the next
/// message of the same publisher (LCM's Java TCPService, hrc hub): the order between
/// different publishers may be anything. With one phase, a process whose tick arrived
/// late (TCPService relays each publisher from its own thread) heard a faster one's
/// output of the same tick first and acted on it a tick early. Step 0 is the handshake: the owner repeats
/// PREPARE 0 until every follower has acked it. A tick with step < 0 ends the run.
///
/// Every tick and ack carries the run's id, which the owner draws (or is given) and
/// announces in the handshake; a follower takes the id of the first handshake it hears
/// (or is given one), and from then on both sides reject and count (Bus::count_rejected)
/// ticks and acks of any other run: a stray or spoofed end-of-run tick does not end the
/// run, a forged ack does not stand in for a missing follower.
///
/// Faults: while it waits, the owner repeats the tick every 100 ms, so a tick lost while
/// the hub restarted arrives again, and a follower killed and started again (with the
/// run's id, which the owner prints) joins at the tick being waited for. A follower
/// silent for the ack timeout ends the run for everyone: the owner publishes an abort
/// tick (step -2, `component` naming who stopped answering) and throws RunAborted; the
/// followers end on it with RunAborted too, and a follower that hears no tick for its
/// idle timeout throws RunAborted naming the owner.
///
/// Paced (wall-clock) mode: the owner publishes RUN k at wall time start + k·tick and
/// does not wait for acks, which then serve as heartbeats: a follower whose last ack is
/// older than the ack timeout ends the run as above. Such a run is not reproducible.

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <hrc/sim_clock_t.hpp>

#include "bus/bus.h"

namespace hrc::bus {

/// A run ended early because a participant stopped answering; who() names it.
class RunAborted : public Error {
 public:
  RunAborted(std::string who, const std::string& what) : Error(what), who_(std::move(who)) {}
  const std::string& who() const { return who_; }

 private:
  std::string who_;
};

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

  /// Repeats PREPARE 0 at @p utime [us] until every follower acked it, for up to
  /// @p timeout_ms [ms] (throws Error naming the followers that never answered), then
  /// runs tick 0.
  void handshake(int64_t utime, int timeout_ms = 30000);
  /// Publishes PREPARE @p step at @p utime [us], waits for every ack, then RUN and waits
  /// again. Messages that arrive meanwhile are dispatched to this bus's other handlers.
  void tick(int64_t step, int64_t utime);
  /// Paced mode: publishes tick @p step at @p utime [us], then handles messages until
  /// the wall time @p until; throws RunAborted when a follower has not acked any tick for
  /// the ack timeout.
  void tick_paced(int64_t step, int64_t utime, std::chrono::steady_clock::time_point until);
  /// Publishes the end-of-run tick (step -1).
  void finish(int64_t utime);
  /// Publishes the abort tick (step -2) naming @p who stopped answering, and throws
  /// RunAborted.
  [[noreturn]] void abort(int64_t utime, const std::string& who);

  /// The id of this run, announced in the handshake and carried by every tick.
  int64_t run_id() const { return run_id_; }
  /// Wall time spent waiting for acks so far [s].
  double wait_s() const { return wait_s_; }
  /// Called on every pass of the ack wait (e.g. to service a second bus in this
  /// process whose components follow the clock).
  void set_pump(std::function<void()> pump) { pump_ = std::move(pump); }

 private:
  /// Publishes @p phase of tick @p step and waits up to @p timeout_ms for every ack.
  void phase(int8_t phase, int64_t step, int64_t utime, int timeout_ms);
  void publish_tick(int64_t step, int64_t utime, int8_t phase, const std::string& component = "");
  void pump_once(int timeout_ms);

  Bus& bus_;
  std::vector<std::string> followers_;
  int ack_timeout_ms_;
  int64_t run_id_ = 0;
  int64_t waiting_step_ = -2;
  int8_t waiting_phase_ = 0;  // of the acks that count
  std::set<std::string> acked_;
  std::map<std::string, std::chrono::steady_clock::time_point> last_ack_;  // paced mode
  double wait_s_ = 0.0;
  std::function<void()> pump_;
};

/// A follower's side of lockstep: on PREPARE holds what arrives on @p bus, on RUN calls
/// @p on_tick(step, utime) once per tick (a repeated tick is acked again but not re-run)
/// and releases it; acks both as @p name. @p run_id: the
/// run to follow; 0 follows the first handshake heard.
class LockstepFollower {
 public:
  using TickFn = std::function<void(int64_t step, int64_t utime)>;
  LockstepFollower(Bus& bus, std::string name, TickFn on_tick, int64_t run_id = 0);

  /// Handles messages until the end-of-run tick. Throws RunAborted on the owner's abort
  /// tick, or when no tick arrives for @p idle_timeout_ms [ms] (the owner died; it
  /// repeats a tick every 100 ms while it waits).
  void run(int idle_timeout_ms = 15000);
  /// True once the end-of-run tick arrived.
  bool finished() const { return finished_; }
  /// Last simulated time seen [us].
  int64_t utime() const { return utime_; }
  /// The run followed; 0 until the first handshake.
  int64_t run_id() const { return run_id_; }

 private:
  void on_clock(const hrc::sim_clock_t& tick);
  /// Ends this follower's hold on the bus, if it holds.
  void release();

  Bus& bus_;
  std::chrono::steady_clock::time_point last_tick_ = std::chrono::steady_clock::now();
  std::string aborted_by_;  // who the owner's abort tick named
  std::string name_;
  TickFn on_tick_;
  int64_t run_id_;
  int64_t last_step_ = -1;
  bool holding_ = false;  // between PREPARE and RUN
  int64_t utime_ = 0;
  bool finished_ = false;
};

}  // namespace hrc::bus
