#pragma once
/// @file The message bus the components talk over: a small interface over LCM
/// (paper 000 §II, Figs 2-3, with LCM in place of OpenRTM). One implementation, LcmBus,
/// serves every LCM provider: memq:// in one process, file:// playback, tcpq:// through
/// LCM's TCP hub and udpm:// between machines.

#include <cstdint>
#include <functional>
#include <exception>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "bus/guarded_decode.h"
#include "common/error.h"

namespace lcm {
class LCM;
class LogFile;
}  // namespace lcm

namespace hrc::bus {

/// Channel names (DESIGN.md data flow).
inline constexpr const char* kChannelSkeleton = "HRC_SKELETON";
inline constexpr const char* kChannelAccess = "HRC_ACCESS";
inline constexpr const char* kChannelTaskEstimate = "HRC_TASK_ESTIMATE";
inline constexpr const char* kChannelDecision = "HRC_DECISION";
inline constexpr const char* kChannelRobotCmd = "HRC_ROBOT_CMD";
inline constexpr const char* kChannelRobotState = "HRC_ROBOT_STATE";
inline constexpr const char* kChannelCell = "HRC_CELL";
inline constexpr const char* kChannelFeedback = "HRC_FEEDBACK";
inline constexpr const char* kChannelSimClock = "HRC_SIM_CLOCK";
inline constexpr const char* kChannelSimAck = "HRC_SIM_ACK";

/// Per-channel traffic counters, as seen by one bus.
struct ChannelStats {
  int64_t published = 0;      ///< messages this bus published on the channel
  int64_t received = 0;       ///< messages this bus received on the channel
  /// Received messages the typed handlers could not decode (once per message, however
  /// many handlers tried).
  int64_t decode_errors = 0;
  /// Decoded messages a component refused: stamped beyond the clock, another run's tick.
  int64_t rejected = 0;
  /// Messages this bus could not publish because the hub was unreachable (tcpq://).
  int64_t lost = 0;
};

/// Publish bytes, subscribe handlers to channel regexes, handle what has arrived.
/// Typed helpers encode and decode lcm-gen types; a message a typed handler cannot
/// decode (wrong fingerprint, truncated, a count or string length that does not fit its
/// payload, a foreign type on our channel) is counted per channel and skipped, never
/// thrown, and nothing is allocated for it (guarded_decode.h).
class Bus {
 public:
  /// A raw message handler: channel, payload, payload size [bytes].
  using RawHandler = std::function<void(const std::string&, const void*, int)>;

  virtual ~Bus() = default;

  /// Publishes @p size bytes on @p channel. Throws hrc::Error if LCM refuses.
  virtual void publish(const std::string& channel, const void* data, int size) = 0;

  /// Calls @p handler for every message on a channel matching the POSIX regex
  /// @p channel_regex (anchored, LCM convention), from inside handle_pending().
  virtual void subscribe(const std::string& channel_regex, RawHandler handler) = 0;

  /// Dispatches the messages that have arrived; waits up to @p timeout_ms [ms] for the
  /// first one. Returns the number of messages dispatched.
  virtual int handle_pending(int timeout_ms = 0) = 0;

  /// From now on, keeps what arrives (on every channel but @p except_channels) instead of
  /// dispatching it, until release_arrivals() dispatches it in arrival order: a lockstep
  /// follower holds another process's output of a tick until it has run that tick itself.
  /// Holds nest (followers sharing a bus): what was kept goes out at the last release.
  virtual void hold_arrivals(std::set<std::string> except_channels) = 0;
  /// Ends one hold_arrivals(); the last one dispatches what was kept.
  virtual void release_arrivals() = 0;

  /// Counters per channel, for channels that saw any traffic.
  virtual std::map<std::string, ChannelStats> stats() const = 0;

  /// Records one decode failure on @p channel, @p why in a few words (printed for the
  /// first one per channel; the typed helpers call this).
  virtual void count_decode_error(const std::string& channel, const char* why) = 0;
  /// Records one decoded message on @p channel that a component refused, @p why in a few
  /// words (printed for the first one per channel).
  virtual void count_rejected(const std::string& channel, const std::string& why) = 0;

  /// Encodes and publishes an lcm-gen message.
  template <typename Msg>
  void publish_msg(const std::string& channel, const Msg& msg) {
    const int size = msg.getEncodedSize();
    std::vector<uint8_t> buf(static_cast<size_t>(size));
    if (msg.encode(buf.data(), 0, size) != size) {
      throw Error("could not encode a " + std::string(Msg::getTypeName()) +
                  " for channel " + channel + ": check array counts (num_*) match the arrays");
    }
    publish(channel, buf.data(), size);
  }

  /// Subscribes a typed handler; undecodable messages are counted, not delivered.
  template <typename Msg>
  void subscribe_msg(const std::string& channel_regex,
                     std::function<void(const std::string&, const Msg&)> handler) {
    subscribe(channel_regex, [this, handler = std::move(handler)](
                                 const std::string& channel, const void* data, int size) {
      Msg msg;
      const DecodeStatus status = guarded_decode(data, size, msg);
      if (status != DecodeStatus::kOk) {
        count_decode_error(channel, describe(status));
        return;
      }
      handler(channel, msg);
    });
  }
};

/// Returns the simulated or wall time [us] a bus stamps log events with.
using TimeSource = std::function<int64_t()>;

/// Bus on lcm::LCM. If a log path is given, every message it receives (it subscribes to
/// every channel for that) is written to an LCM log (lcm-logger format, readable by
/// lcm-logplayer, lcm-spy and lcm.EventLog) stamped by @p log_time, so a run on the
/// simulated clock writes the same bytes for the same seed (an embedded run; a lockstep
/// follower logs another process's messages of one tick in their order of arrival).
class LcmBus final : public Bus {
 public:
  /// Opens LCM on @p url ("memq://", "tcpq://127.0.0.1:PORT", "file://PATH?mode=r",
  /// "udpm://..."). Empty @p log_path: no log. Throws InputError on an unusable URL and
  /// Error if the log cannot be opened.
  ///
  /// On tcpq:// the bus waits up to @p hub_wait_ms [ms] for the hub to accept (a
  /// component may start before its hub), and when the hub goes away later it keeps
  /// reconnecting for as long again: liblcm then re-sends the subscriptions. A message
  /// published while the hub is away is counted as lost; after @p hub_wait_ms without a
  /// hub, handle_pending and publish throw Error naming the hub.
  explicit LcmBus(const std::string& url, const std::string& log_path = "",
                  TimeSource log_time = nullptr, int hub_wait_ms = 30000);
  ~LcmBus() override;
  LcmBus(const LcmBus&) = delete;
  LcmBus& operator=(const LcmBus&) = delete;

  void publish(const std::string& channel, const void* data, int size) override;
  void subscribe(const std::string& channel_regex, RawHandler handler) override;
  int handle_pending(int timeout_ms = 0) override;
  void hold_arrivals(std::set<std::string> except_channels) override;
  void release_arrivals() override;
  std::map<std::string, ChannelStats> stats() const override;
  void count_decode_error(const std::string& channel, const char* why) override;
  void count_rejected(const std::string& channel, const std::string& why) override;

  /// The URL the bus was opened on.
  const std::string& url() const { return url_; }
  /// Events written to the log so far.
  int64_t logged_events() const { return log_events_; }
  /// Flushes the log file to the OS.
  void flush_log();
  /// On tcpq://: whether to ACK at once before each read (default on; off measures the
  /// hub's plain latency).
  void set_quickack(bool on) { quickack_ = on; }
  /// Times the connection to the tcpq hub was lost and made again.
  int64_t reconnects() const { return reconnects_; }

 private:
  struct Sub;
  void on_any(const std::string& channel, const void* data, int size);
  bool connected();
  /// Tries (at most every 100 ms) to reach the hub again; throws Error once it has been
  /// away for longer than hub_wait_ms_.
  bool reconnect();
  void lost_hub();
  void tune_socket();

  std::string url_;
  TimeSource log_time_;
  std::unique_ptr<lcm::LCM> lcm_;
  std::unique_ptr<lcm::LogFile> log_;
  std::vector<std::unique_ptr<Sub>> subs_;
  std::exception_ptr handler_error_;  ///< thrown by a handler during handle_pending
  /// While holding: the channel still dispatched, and what arrived on the others (a copy
  /// per subscription a message matched, in dispatch order).
  int holds_ = 0;
  std::set<std::string> hold_except_;
  int64_t held_bytes_ = 0;  ///< beyond kMaxHeldBytes a message is counted lost, not kept
  struct Held {
    Sub* sub;
    std::string channel;
    std::vector<uint8_t> data;
  };
  std::vector<Held> held_;
  std::map<std::string, ChannelStats> stats_;
  /// Per channel, the received count when the last decode error was counted: the typed
  /// handlers of one message count it once (on_any runs first for every message).
  std::map<std::string, int64_t> decode_error_at_;
  int64_t log_events_ = 0;
  int tcp_fd_ = -1;
  bool quickack_ = true;
  bool tcpq_ = false;
  int hub_wait_ms_ = 30000;
  int64_t reconnects_ = 0;
  /// Since when the hub has been unreachable (steady clock [ms]); -1 while connected.
  int64_t lost_since_ms_ = -1;
  int64_t last_attempt_ms_ = -1000;
  bool ever_connected_ = false;
};

}  // namespace hrc::bus
