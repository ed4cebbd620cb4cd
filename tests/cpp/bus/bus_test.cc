// Bus round trips on memq:// for every message type, decode-error counting, the LCM log.
#include "bus/bus.h"

#include <arpa/inet.h>
#include <csignal>
#include <sys/time.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <hrc/access_event_t.hpp>
#include <hrc/cell_state_t.hpp>
#include <hrc/feedback_t.hpp>
#include <hrc/robot_cmd_t.hpp>
#include <hrc/robot_state_t.hpp>
#include <hrc/selection_decision_t.hpp>
#include <hrc/sim_clock_t.hpp>
#include <hrc/skeleton_t.hpp>
#include <hrc/task_estimate_t.hpp>
#include <lcm/lcm-cpp.hpp>
#include <random>

namespace hrc::bus {
namespace {

template <typename Msg>
std::vector<uint8_t> encode(const Msg& m) {
  std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

// Publishes @p sent on a fresh memq bus and returns what a typed handler received.
template <typename Msg>
std::vector<Msg> round_trip(const Msg& sent, int copies = 1) {
  LcmBus dut("memq://");
  std::vector<Msg> got;
  dut.subscribe_msg<Msg>("CH", [&](const std::string&, const Msg& m) { got.push_back(m); });
  for (int i = 0; i < copies; ++i) dut.publish_msg("CH", sent);
  EXPECT_EQ(dut.handle_pending(), copies);
  EXPECT_EQ(dut.stats()["CH"].published, copies);
  EXPECT_EQ(dut.stats()["CH"].received, copies);
  EXPECT_EQ(dut.stats()["CH"].decode_errors, 0);
  return got;
}

template <typename Msg>
void expect_same_bytes(const Msg& a, const Msg& b) {
  EXPECT_EQ(encode(a), encode(b));
}

TEST(LcmBusTest, SkeletonRoundTripKeepsNaNJointsAndConfidence) {
  hrc::skeleton_t s;
  s.utime = 1234567;
  s.frame = 42;
  s.person_id = 0;
  s.num_joints = 18;
  s.position.assign(18, std::vector<double>{0.1, -0.2, 0.9});
  s.position[4][0] = std::nan("");
  s.confidence.assign(18, 0.75f);
  const auto got = round_trip(s);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].frame, 42);
  EXPECT_TRUE(std::isnan(got[0].position[4][0]));
  EXPECT_DOUBLE_EQ(got[0].position[3][2], 0.9);
  EXPECT_FLOAT_EQ(got[0].confidence[17], 0.75f);
}

TEST(LcmBusTest, EveryTypeRoundTripsByteForByte) {
  hrc::access_event_t a;
  a.utime = 5;
  a.skt = 2;
  a.kind = hrc::access_event_t::EXIT;
  a.duration_s = 3.5;
  a.position[0] = 0.4;
  a.mahalanobis = 1.2;
  expect_same_bytes(a, round_trip(a).at(0));

  hrc::cell_state_t c{};
  c.utime = 9;
  c.blocks_ws1 = 13;
  c.assemblies_total = 4;
  c.achievement_rate = 0.375;
  c.finished = true;
  expect_same_bytes(c, round_trip(c).at(0));

  hrc::feedback_t f{};
  f.utime = 11;
  f.decision_id = 7;
  f.correct_task = hrc::robot_cmd_t::RETRIEVE_WS4;
  expect_same_bytes(f, round_trip(f).at(0));

  hrc::robot_cmd_t r{};
  r.utime = 12;
  r.decision_id = 7;
  r.task = hrc::robot_cmd_t::REFILL_BLOCKS;
  expect_same_bytes(r, round_trip(r).at(0));

  hrc::robot_state_t st{};
  st.utime = 13;
  st.num_joints = 3;
  st.q = {0.1, 0.2, 0.3};
  st.qd = {0.0, -1.0, 2.0};
  st.tau = {5.0, 4.0, 3.0};
  st.task = 3;
  st.motion = 1;
  st.speed_scale = 0.5;
  expect_same_bytes(st, round_trip(st).at(0));

  hrc::selection_decision_t d{};
  d.utime = 14;
  d.decision_id = 3;
  d.mode = hrc::selection_decision_t::RULE_BASED;
  d.task = 2;
  d.num_tasks = 4;
  d.executable = {true, true, false, false};
  d.priority = {0.5, 0.25, 0.0, -1.0};
  d.reason = "WS1 low on containers";
  const auto got_d = round_trip(d).at(0);
  expect_same_bytes(d, got_d);
  EXPECT_EQ(got_d.reason, d.reason);

  hrc::sim_clock_t k{};
  k.utime = 15;
  k.step = 2;
  k.phase = hrc::sim_clock_t::PREPARE;
  k.component = "worker";
  expect_same_bytes(k, round_trip(k).at(0));

  hrc::task_estimate_t e{};
  e.utime = 16;
  e.current_skt = 1;
  e.previous_skt = 0;
  e.num_skts = 3;
  e.next_skt_prob = {0.2, 0.0, 0.8};
  e.completed_accesses = {3, 0, 1};
  e.estimated_next_skt = 2;
  expect_same_bytes(e, round_trip(e).at(0));
}

TEST(LcmBusTest, ForeignAndTruncatedMessagesAreCountedNotDelivered) {
  LcmBus dut("memq://");
  int delivered = 0;
  dut.subscribe_msg<hrc::skeleton_t>(kChannelSkeleton,
                                     [&](const std::string&, const hrc::skeleton_t&) {
                                       ++delivered;
                                     });
  hrc::skeleton_t s{};
  s.num_joints = 18;
  s.position.assign(18, std::vector<double>(3, 0.0));
  s.confidence.assign(18, 1.0f);
  auto good = encode(s);
  hrc::feedback_t foreign{};
  foreign.correct_task = 1;
  auto foreign_bytes = encode(foreign);
  std::vector<uint8_t> truncated(good.begin(), good.begin() + good.size() / 2);
  std::vector<uint8_t> trailing = good;
  trailing.push_back(0);
  dut.publish(kChannelSkeleton, good.data(), static_cast<int>(good.size()));
  dut.publish(kChannelSkeleton, foreign_bytes.data(), static_cast<int>(foreign_bytes.size()));
  dut.publish(kChannelSkeleton, truncated.data(), static_cast<int>(truncated.size()));
  dut.publish(kChannelSkeleton, trailing.data(), static_cast<int>(trailing.size()));
  dut.publish(kChannelSkeleton, nullptr, 0);
  EXPECT_EQ(dut.handle_pending(), 5);
  EXPECT_EQ(delivered, 1);
  EXPECT_EQ(dut.stats()[kChannelSkeleton].received, 5);
  EXPECT_EQ(dut.stats()[kChannelSkeleton].decode_errors, 4);
}

TEST(LcmBusTest, AMessageEveryHandlerRefusesIsOneDecodeError) {
  LcmBus dut("memq://");
  int delivered = 0;
  for (int i = 0; i < 3; ++i) {
    dut.subscribe_msg<hrc::robot_cmd_t>(
        "CMD", [&](const std::string&, const hrc::robot_cmd_t&) { ++delivered; });
  }
  const auto bad = encode(hrc::feedback_t{});
  for (int i = 0; i < 2; ++i) dut.publish("CMD", bad.data(), static_cast<int>(bad.size()));
  dut.publish_msg("CMD", hrc::robot_cmd_t{});
  dut.handle_pending();
  EXPECT_EQ(delivered, 3);
  EXPECT_EQ(dut.stats()["CMD"].received, 3);
  EXPECT_EQ(dut.stats()["CMD"].decode_errors, 2);
}

TEST(LcmBusTest, RandomBytesNeverCrashAndAreCounted) {
  LcmBus dut("memq://");
  int delivered = 0;
  dut.subscribe_msg<hrc::task_estimate_t>(
      "X", [&](const std::string&, const hrc::task_estimate_t&) { ++delivered; });
  std::mt19937_64 rng(20261212);
  std::uniform_int_distribution<int> len(0, 200), byte(0, 255);
  const int n = 300;
  for (int i = 0; i < n; ++i) {
    std::vector<uint8_t> b(static_cast<size_t>(len(rng)));
    for (auto& x : b) x = static_cast<uint8_t>(byte(rng));
    dut.publish("X", b.data(), static_cast<int>(b.size()));
  }
  dut.handle_pending();
  EXPECT_EQ(delivered + dut.stats()["X"].decode_errors, n);
  EXPECT_EQ(delivered, 0);  // a random 64-bit fingerprint match is out of reach
}

TEST(LcmBusTest, BadUrlIsAnInputError) {
  EXPECT_THROW(LcmBus("nonsense"), InputError);
  EXPECT_THROW(LcmBus("bogus://"), InputError);
}

// Followers started before their hub used to abort inside select() on liblcm's closed
// socket (glibc: "bit out of range 0 - FD_SETSIZE"); now they wait, and give up naming it.
TEST(LcmBusTest, TcpqWithoutAHubWaitsThenGivesUpNamingIt) {
  int port = 0;
  {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
    socklen_t len = sizeof(a);
    getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    port = ntohs(a.sin_port);
    close(fd);  // nothing listens there now
  }
  const std::string url = "tcpq://127.0.0.1:" + std::to_string(port);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    LcmBus bus(url, "", nullptr, 400);
    FAIL() << "expected an Error without a hub";
  } catch (const InputError&) {
    FAIL() << "no hub is not bad input";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no LCM hub at " + url), std::string::npos) << e.what();
  }
  EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(400));
}

TEST(LcmBusTest, LogHoldsEveryMessageStampedByTheTimeSource) {
  const std::string path = ::testing::TempDir() + "/bus_test.lcmlog";
  int64_t now = 1000;
  {
    LcmBus dut("memq://", path, [&] { return now; });
    hrc::robot_cmd_t r{};
    for (int i = 0; i < 3; ++i) {
      r.decision_id = i;
      dut.publish_msg(kChannelRobotCmd, r);
      dut.handle_pending();
      now += 500;
    }
    dut.publish("RAW", "abc", 3);
    dut.handle_pending();
    EXPECT_EQ(dut.logged_events(), 4);
  }
  lcm::LogFile log(path, "r");
  ASSERT_TRUE(log.good());
  std::vector<int64_t> stamps;
  std::vector<std::string> channels;
  while (const lcm::LogEvent* ev = log.readNextEvent()) {
    stamps.push_back(ev->timestamp);
    channels.push_back(ev->channel);
  }
  EXPECT_EQ(stamps, (std::vector<int64_t>{1000, 1500, 2000, 2500}));
  EXPECT_EQ(channels.back(), "RAW");
  EXPECT_EQ(channels.front(), kChannelRobotCmd);
  std::remove(path.c_str());
}

TEST(LcmBusTest, HeldArrivalsAreDispatchedLaterInArrivalOrderAndLoggedThen) {
  const std::string path = ::testing::TempDir() + "/bus_hold_test.lcmlog";
  int64_t now = 10;
  std::vector<std::string> got;
  {
    LcmBus dut("memq://", path, [&] { return now; });
    dut.subscribe("A", [&](const std::string& ch, const void*, int) { got.push_back(ch); });
    dut.subscribe("A|B", [&](const std::string& ch, const void* d, int n) {
      got.push_back(ch + "+" + std::string(static_cast<const char*>(d), static_cast<size_t>(n)));
    });
    dut.subscribe("KEEP", [&](const std::string& ch, const void*, int) { got.push_back(ch); });
    dut.hold_arrivals({"KEEP"});
    dut.publish("B", "1", 1);
    dut.publish("KEEP", "", 0);
    dut.publish("A", "2", 1);
    EXPECT_EQ(dut.handle_pending(), 3);
    EXPECT_EQ(got, (std::vector<std::string>{"KEEP"}));  // only the exempt channel, at once
    EXPECT_EQ(dut.stats()["B"].received, 0);  // counted when dispatched
    now = 20;
    dut.release_arrivals();
    EXPECT_EQ(got, (std::vector<std::string>{"KEEP", "B+1", "A", "A+2"}));
    EXPECT_EQ(dut.stats()["B"].received, 1);
    dut.publish("B", "3", 1);
    dut.handle_pending();  // released: at once again
    EXPECT_EQ(got.back(), "B+3");
  }
  lcm::LogFile log(path, "r");
  std::vector<std::pair<std::string, int64_t>> events;
  while (const lcm::LogEvent* ev = log.readNextEvent()) events.emplace_back(ev->channel, ev->timestamp);
  // Logged when dispatched: a lockstep follower stamps a held message with the tick it
  // acts on, not the instant it happened to arrive.
  EXPECT_EQ(events, (std::vector<std::pair<std::string, int64_t>>{
                        {"KEEP", 10}, {"B", 20}, {"A", 20}, {"B", 20}}));
  std::remove(path.c_str());
}

// Seen: Ctrl-C during `hrc study` under load ended the running task with "LCM handle
// failed on memq://: the connection was lost" (select() returned EINTR) instead of
// letting it finish.
TEST(LcmBusTest, ASignalWhileWaitingIsNotALostConnection) {
  struct sigaction quiet {};
  quiet.sa_handler = [](int) {};
  sigemptyset(&quiet.sa_mask);
  quiet.sa_flags = 0;  // no SA_RESTART: the wait is interrupted, as under Python's handler
  struct sigaction previous {};
  ASSERT_EQ(sigaction(SIGALRM, &quiet, &previous), 0);
  LcmBus dut("memq://");
  itimerval in50ms{};
  in50ms.it_value.tv_usec = 50000;
  setitimer(ITIMER_REAL, &in50ms, nullptr);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(dut.handle_pending(200), 0);
  EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(45));
  sigaction(SIGALRM, &previous, nullptr);
}

TEST(LcmBusTest, UnwritableLogIsAnError) {
  EXPECT_THROW(LcmBus("memq://", "/nonexistent_dir/x.lcmlog", [] { return int64_t{0}; }),
               Error);
}

}  // namespace
}  // namespace hrc::bus
