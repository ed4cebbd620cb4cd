#include "bus/bus.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <utility>
#include <lcm/lcm-cpp.hpp>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>

namespace hrc::bus {

struct LcmBus::Sub {
  RawHandler handler;
  std::exception_ptr* error;  ///< the bus's; set by the first handler that throws
  // A C++ exception must not unwind through liblcm's C dispatch loop (it leaks and skips
  // its clean-up): keep it and let handle_pending rethrow it once LCM has returned.
  static void dispatch(const lcm::ReceiveBuffer* rbuf, const std::string& channel, Sub* self) {
    try {
      self->handler(channel, rbuf->data, static_cast<int>(rbuf->data_size));
    } catch (...) {
      if (!*self->error) *self->error = std::current_exception();
    }
  }
};

LcmBus::LcmBus(const std::string& url, const std::string& log_path, TimeSource log_time)
    : url_(url), log_time_(std::move(log_time)) {
  if (url.find("://") == std::string::npos) {
    throw InputError("LCM URL '" + url +
                     "' has no provider: use memq://, file://PATH?mode=r, "
                     "tcpq://127.0.0.1:PORT or udpm://GROUP:PORT");
  }
  lcm_ = std::make_unique<lcm::LCM>(url);
  if (!lcm_->good()) {
    throw InputError("could not open LCM on '" + url +
                     "': check the provider and, for tcpq://, that the hub is running");
  }
  // HRC_NO_QUICKACK=1 keeps LCM's own socket options (to measure the difference).
  const char* plain = std::getenv("HRC_NO_QUICKACK");
  if (plain && std::string(plain) == "1") quickack_ = false;
  if (url.rfind("tcpq://", 0) == 0 && quickack_) {
    // LCM's tcpq client and hub write each message as several small segments with Nagle
    // on, and the peer delays its ACKs: ~40 ms per hop. Our side of the socket can send
    // without Nagle and ACK at once (TCP_QUICKACK, re-armed before every read), which
    // releases the hub's held-back segments; the hub's own socket options are not ours
    // to change.
    tcp_fd_ = lcm_->getFileno();
    const int one = 1;
    if (tcp_fd_ >= 0) setsockopt(tcp_fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
  }
  if (!log_path.empty()) {
    log_ = std::make_unique<lcm::LogFile>(log_path, "w");
    if (!log_->good()) {
      throw Error("could not open the LCM log '" + log_path +
                  "' for writing: check the directory exists and is writable");
    }
    if (!log_time_) {
      throw InputError("an LCM log needs a time source for its event timestamps");
    }
  }
  subscribe(".*", [this](const std::string& channel, const void* data, int size) {
    on_any(channel, data, size);
  });
}

LcmBus::~LcmBus() {
  // Reverse creation order: the log closes before LCM, subscriptions die with LCM.
  log_.reset();
  lcm_.reset();
}

void LcmBus::publish(const std::string& channel, const void* data, int size) {
  if (lcm_->publish(channel, data, static_cast<unsigned>(size)) != 0) {
    throw Error("LCM could not publish on " + channel + " (" + url_ +
                "): is the tcpq hub still running?");
  }
  ++stats_[channel].published;
}

void LcmBus::subscribe(const std::string& channel_regex, RawHandler handler) {
  auto sub = std::make_unique<Sub>();
  sub->handler = std::move(handler);
  sub->error = &handler_error_;
  if (lcm_->subscribeFunction(channel_regex, &Sub::dispatch, sub.get()) == nullptr) {
    throw InputError("LCM refused the subscription '" + channel_regex +
                     "': is it a valid POSIX regular expression?");
  }
  subs_.push_back(std::move(sub));
}

int LcmBus::handle_pending(int timeout_ms) {
  int handled = 0;
  int wait = timeout_ms;
  for (;;) {
    if (tcp_fd_ >= 0 && quickack_) {
      const int one = 1;
      setsockopt(tcp_fd_, IPPROTO_TCP, TCP_QUICKACK, &one, sizeof(one));
    }
    const int r = lcm_->handleTimeout(wait);
    if (handler_error_) std::rethrow_exception(std::exchange(handler_error_, nullptr));
    if (r < 0) throw Error("LCM handle failed on " + url_ + ": the connection was lost");
    if (r == 0) break;
    ++handled;
    wait = 0;
  }
  return handled;
}

std::map<std::string, ChannelStats> LcmBus::stats() const { return stats_; }

void LcmBus::count_decode_error(const std::string& channel, const char* why) {
  ChannelStats& st = stats_[channel];
  auto [at, first] = decode_error_at_.try_emplace(channel, st.received);
  if (!first && at->second == st.received) return;  // this message is counted already
  at->second = st.received;
  if (st.decode_errors++ == 0) {
    std::fprintf(stderr,
                 "hrc: a message on %s could not be decoded (%s); further ones on this "
                 "channel are counted silently\n",
                 channel.c_str(), why);
  }
}

void LcmBus::count_rejected(const std::string& channel, const std::string& why) {
  if (stats_[channel].rejected++ == 0) {
    std::fprintf(stderr,
                 "hrc: a message on %s was rejected (%s); further ones on this channel are "
                 "counted silently\n",
                 channel.c_str(), why.c_str());
  }
}

void LcmBus::flush_log() {
  if (log_) std::fflush(log_->getFilePtr());
}

void LcmBus::on_any(const std::string& channel, const void* data, int size) {
  ++stats_[channel].received;
  if (!log_) return;
  lcm::LogEvent ev;
  ev.eventnum = log_events_++;
  ev.timestamp = log_time_();
  ev.channel = channel;
  ev.datalen = size;
  ev.data = const_cast<void*>(data);
  if (log_->writeEvent(&ev) != 0) {
    throw Error("could not write to the LCM log: is the disk full?");
  }
}

}  // namespace hrc::bus
