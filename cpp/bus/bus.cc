#include "bus/bus.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <lcm/lcm-cpp.hpp>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <thread>
#include <utility>

namespace hrc::bus {

namespace {

int64_t steady_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

/// Host and port of a tcpq:// URL (liblcm's defaults: 127.0.0.1, 7700).
std::pair<std::string, std::string> tcpq_address(const std::string& url) {
  std::string rest = url.substr(std::string("tcpq://").size());
  rest = rest.substr(0, rest.find('?'));
  const auto colon = rest.find(':');
  std::string host = colon == std::string::npos ? rest : rest.substr(0, colon);
  std::string port = colon == std::string::npos ? "7700" : rest.substr(colon + 1);
  return {host.empty() ? "127.0.0.1" : host, port};
}

/// Whether something accepts TCP connections at host:port, within @p timeout_ms [ms].
/// Asked before liblcm is, because liblcm's own attempts print three lines each.
bool accepts(const std::string& host, const std::string& port, int timeout_ms) {
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  if (getaddrinfo(host.c_str(), port.c_str(), &hints, &res) != 0 || res == nullptr) return false;
  bool ok = false;
  const int fd = socket(res->ai_family, res->ai_socktype | SOCK_NONBLOCK, 0);
  if (fd >= 0) {
    if (connect(fd, res->ai_addr, res->ai_addrlen) == 0) {
      ok = true;
    } else if (errno == EINPROGRESS) {
      pollfd p{fd, POLLOUT, 0};
      int err = 0;
      socklen_t len = sizeof(err);
      ok = poll(&p, 1, timeout_ms) == 1 && getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len) == 0 &&
           err == 0;
    }
    close(fd);
  }
  freeaddrinfo(res);
  return ok;
}

void no_op(const lcm_recv_buf_t*, const char*, void*) {}

}  // namespace

struct LcmBus::Sub {
  RawHandler handler;
  LcmBus* bus;
  static void dispatch(const lcm::ReceiveBuffer* rbuf, const std::string& channel, Sub* self) {
    LcmBus& b = *self->bus;
    if (b.holds_ > 0 && !b.hold_except_.count(channel)) {
      // Bounded: a flood while the owner waits out a dead follower must not exhaust memory.
      constexpr int64_t kMaxHeldBytes = int64_t{64} << 20;
      b.held_bytes_ += rbuf->data_size;
      if (b.held_bytes_ > kMaxHeldBytes) {
        if (b.stats_[channel].lost++ == 0) {
          std::fprintf(stderr, "hrc: over 64 MiB arrived while the bus held messages for a "
                               "lockstep tick; messages on %s are counted lost\n", channel.c_str());
        }
        return;
      }
      const auto* bytes = static_cast<const uint8_t*>(rbuf->data);
      b.held_.push_back({self, channel, {bytes, bytes + rbuf->data_size}});
      return;
    }
    self->call(channel, rbuf->data, static_cast<int>(rbuf->data_size));
  }
  // A C++ exception must not unwind through liblcm's C dispatch loop (it leaks and skips
  // its clean-up): keep it and let handle_pending rethrow it once LCM has returned.
  void call(const std::string& channel, const void* data, int size) {
    try {
      handler(channel, data, size);
    } catch (...) {
      if (!bus->handler_error_) bus->handler_error_ = std::current_exception();
    }
  }
};

LcmBus::LcmBus(const std::string& url, const std::string& log_path, TimeSource log_time,
               int hub_wait_ms)
    : url_(url), log_time_(std::move(log_time)), hub_wait_ms_(hub_wait_ms) {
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
  tcpq_ = url.rfind("tcpq://", 0) == 0;
  if (tcpq_) {
    if (hub_wait_ms_ <= 0) throw InputError("the time to wait for the LCM hub must be positive [ms]");
    // liblcm tries once and leaves the socket closed when no hub is up yet; selecting on
    // that closed socket is what aborted followers started before their hub.
    if (!connected()) {
      std::fprintf(stderr, "hrc: waiting up to %.0f s for the LCM hub at %s\n",
                   1e-3 * hub_wait_ms_, url.c_str());
      while (!reconnect()) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ever_connected_ = true;
    lost_since_ms_ = -1;
    tune_socket();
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

bool LcmBus::connected() { return lcm_->getFileno() >= 0; }

void LcmBus::tune_socket() {
  tcp_fd_ = lcm_->getFileno();
  if (!quickack_ || tcp_fd_ < 0) return;
  // LCM's tcpq client and hub write each message as several small segments with Nagle
  // on, and the peer delays its ACKs: ~40 ms per hop. Our side of the socket can send
  // without Nagle and ACK at once (TCP_QUICKACK, re-armed before every read), which
  // releases the hub's held-back segments; the hub's own socket options are not ours
  // to change.
  const int one = 1;
  setsockopt(tcp_fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
}

bool LcmBus::reconnect() {
  const int64_t now = steady_ms();
  if (lost_since_ms_ < 0) lost_since_ms_ = now;
  if (now - lost_since_ms_ > hub_wait_ms_) {
    throw Error("no LCM hub at " + url_ + " for " + std::to_string((now - lost_since_ms_) / 1000) +
                " s: start it (hrc hub --port PORT, or java -cp /usr/share/java/lcm.jar "
                "lcm.lcm.TCPService PORT) and run the component again");
  }
  if (now - last_attempt_ms_ < 100) return false;
  last_attempt_ms_ = now;
  const auto [host, port] = tcpq_address(url_);
  if (!accepts(host, port, 200)) return false;
  // liblcm's tcpq provider connects again, re-sending every subscription, when asked to
  // subscribe while it is disconnected (lcm_tcpq.c, lcm_tcpq_subscribe).
  lcm_t* lc = lcm_->getUnderlyingLCM();
  lcm_subscription_t* probe = lcm_subscribe(lc, "HRC_BUS_RECONNECT", &no_op, nullptr);
  if (probe) lcm_unsubscribe(lc, probe);
  if (!connected()) return false;
  if (ever_connected_) {
    ++reconnects_;
    std::fprintf(stderr, "hrc: reconnected to the LCM hub at %s after %.1f s\n", url_.c_str(),
                 1e-3 * static_cast<double>(steady_ms() - lost_since_ms_));
  }
  ever_connected_ = true;
  lost_since_ms_ = -1;
  tune_socket();
  return true;
}

void LcmBus::lost_hub() {
  if (lost_since_ms_ >= 0) return;
  lost_since_ms_ = steady_ms();
  std::fprintf(stderr, "hrc: lost the LCM hub at %s; reconnecting for up to %.0f s\n",
               url_.c_str(), 1e-3 * hub_wait_ms_);
}

void LcmBus::publish(const std::string& channel, const void* data, int size) {
  if (tcpq_ && !connected() && !reconnect()) {
    ++stats_[channel].lost;
    return;
  }
  if (lcm_->publish(channel, data, static_cast<unsigned>(size)) != 0) {
    if (!tcpq_) throw Error("LCM could not publish on " + channel + " (" + url_ + ")");
    lost_hub();
    ++stats_[channel].lost;
    return;
  }
  ++stats_[channel].published;
}

void LcmBus::subscribe(const std::string& channel_regex, RawHandler handler) {
  auto sub = std::make_unique<Sub>();
  sub->handler = std::move(handler);
  sub->bus = this;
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
    if (tcpq_ && !connected() && !reconnect()) {
      // No hub: wait here as the caller asked, instead of selecting on a closed socket.
      if (wait > 0) std::this_thread::sleep_for(std::chrono::milliseconds(std::min(wait, 100)));
      return handled;
    }
    if (tcp_fd_ >= 0 && quickack_) {
      const int one = 1;
      setsockopt(tcp_fd_, IPPROTO_TCP, TCP_QUICKACK, &one, sizeof(one));
    }
    const int r = lcm_->handleTimeout(wait);
    if (handler_error_) std::rethrow_exception(std::exchange(handler_error_, nullptr));
    if (r < 0) {
      // A signal while waiting (Ctrl-C during a Python study): not a lost connection.
      if (errno == EINTR) continue;
      if (!tcpq_) throw Error("LCM handle failed on " + url_ + ": the connection was lost");
      lost_hub();
      continue;
    }
    if (r == 0) break;
    ++handled;
    wait = 0;
  }
  return handled;
}

void LcmBus::hold_arrivals(std::set<std::string> except_channels) {
  ++holds_;
  hold_except_ = std::move(except_channels);
}

void LcmBus::release_arrivals() {
  if (holds_ == 0 || --holds_ > 0) return;
  held_bytes_ = 0;
  std::vector<Held> held;
  held.swap(held_);
  for (const Held& h : held) h.sub->call(h.channel, h.data.data(), static_cast<int>(h.data.size()));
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
