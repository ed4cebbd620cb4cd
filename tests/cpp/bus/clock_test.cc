// Simulated clock and the lockstep protocol, owner and followers on one memq:// bus.
#include "bus/clock.h"

#include <gtest/gtest.h>

#include <chrono>
#include <hrc/sim_clock_t.hpp>
#include <memory>
#include <vector>

namespace hrc::bus {
namespace {

TEST(SimClockTest, StepsForwardOnly) {
  SimClock dut(100);
  EXPECT_EQ(dut.now_utime(), 100);
  dut.advance(50);
  EXPECT_EQ(dut.now_utime(), 150);
  dut.set(150);
  dut.set(1000);
  EXPECT_EQ(dut.now_utime(), 1000);
  EXPECT_THROW(dut.set(999), InputError);
  EXPECT_THROW(dut.advance(0), InputError);
  EXPECT_THROW(dut.advance(-5), InputError);
}

TEST(WallClockTest, IsUnixMicroseconds) {
  WallClock dut;
  EXPECT_GT(dut.now_utime(), int64_t{1700000000} * 1000000);  // after 2023
}

TEST(LockstepTest, FollowersRunEachTickOnceAndInOrder) {
  LcmBus bus("memq://");
  std::vector<std::pair<int64_t, int>> published;  // (step, phase) of the owner's ticks
  bus.subscribe_msg<hrc::sim_clock_t>(kChannelSimClock,
                                      [&](const std::string&, const hrc::sim_clock_t& t) {
                                        published.emplace_back(t.step, t.phase);
                                      });
  std::vector<std::pair<int64_t, int64_t>> a_ticks, b_ticks;
  LockstepFollower a(bus, "a", [&](int64_t s, int64_t t) { a_ticks.emplace_back(s, t); });
  LockstepFollower b(bus, "b", [&](int64_t s, int64_t t) { b_ticks.emplace_back(s, t); });
  LockstepOwner dut(bus, {"a", "b"}, 1000);
  dut.handshake(0, 1000);
  for (int64_t k = 1; k <= 5; ++k) dut.tick(k, k * 10000);
  dut.finish(60000);
  bus.handle_pending();
  const std::vector<std::pair<int64_t, int64_t>> want{
      {0, 0}, {1, 10000}, {2, 20000}, {3, 30000}, {4, 40000}, {5, 50000}};
  EXPECT_EQ(a_ticks, want);
  EXPECT_EQ(b_ticks, want);
  EXPECT_TRUE(a.finished());
  EXPECT_TRUE(b.finished());
  constexpr int P = hrc::sim_clock_t::PREPARE, R = hrc::sim_clock_t::RUN;
  EXPECT_EQ(published, (std::vector<std::pair<int64_t, int>>{
                           {0, P}, {0, R}, {1, P}, {1, R}, {2, P}, {2, R}, {3, P}, {3, R},
                           {4, P}, {4, R}, {5, P}, {5, R}, {-1, R}}));
}

// What arrives between PREPARE k and RUN k is another process's output of tick k, which
// reached this one before its own tick (a hub orders one publisher's messages only): the
// tick must not see it, the next one must. Seen: under load the lockstep cell's decisions
// differed from the embedded run's.
TEST(LockstepTest, ATickSeesOnlyWhatArrivedBeforeItsPrepare) {
  LcmBus bus("memq://");
  std::vector<std::string> inbox;
  bus.subscribe("DATA", [&](const std::string&, const void* d, int n) {
    inbox.emplace_back(static_cast<const char*>(d), static_cast<size_t>(n));
  });
  std::vector<std::vector<std::string>> seen;  // the inbox at each tick
  LockstepFollower f(bus, "f", [&](int64_t, int64_t) { seen.push_back(inbox); }, 9);
  hrc::sim_clock_t tick{};
  tick.run_id = 9;
  auto send = [&](int64_t step, int8_t phase) {
    tick.step = step;
    tick.utime = 10 * step;
    tick.phase = phase;
    bus.publish_msg(kChannelSimClock, tick);
  };
  constexpr int8_t P = hrc::sim_clock_t::PREPARE, R = hrc::sim_clock_t::RUN;
  bus.publish("DATA", "before", 6);
  send(1, P);
  bus.publish("DATA", "early", 5);  // another process's output of tick 1
  send(1, P);                       // repeated while the owner waits: still held
  send(1, R);
  send(1, R);  // repeated: acked again, not run again
  send(2, P);
  send(2, R);
  bus.handle_pending();
  EXPECT_EQ(seen, (std::vector<std::vector<std::string>>{{"before"}, {"before", "early"}}));
  EXPECT_EQ(bus.stats()[kChannelSimAck].published, 6);
}

// Followers sharing one bus hold together: the first to run its tick must not release
// what the second's tick must not see yet (seen: the second follower's tick 1 saw it).
TEST(LockstepTest, FollowersSharingABusAllRunBeforeWhatTheyHeldIsReleased) {
  LcmBus bus("memq://");
  int inbox = 0;
  bus.subscribe("DATA", [&](const std::string&, const void*, int) { ++inbox; });
  std::vector<int> seen_a, seen_b;
  LockstepFollower a(bus, "a", [&](int64_t, int64_t) { seen_a.push_back(inbox); }, 9);
  LockstepFollower b(bus, "b", [&](int64_t, int64_t) { seen_b.push_back(inbox); }, 9);
  hrc::sim_clock_t tick{};
  tick.run_id = 9;
  tick.step = 1;
  tick.phase = hrc::sim_clock_t::PREPARE;
  bus.publish_msg(kChannelSimClock, tick);
  bus.publish("DATA", "x", 1);
  tick.phase = hrc::sim_clock_t::RUN;
  bus.publish_msg(kChannelSimClock, tick);
  bus.handle_pending();
  EXPECT_EQ(seen_a, std::vector<int>{0});
  EXPECT_EQ(seen_b, std::vector<int>{0});
  EXPECT_EQ(inbox, 1);  // released once both ran
}

// An abort between PREPARE and RUN: what arrived is still counted (and logged).
TEST(LockstepFaultTest, WhatArrivedBeforeAnAbortIsCountedNotLost) {
  LcmBus bus("memq://");
  LockstepFollower f(bus, "f", [](int64_t, int64_t) {}, 9);
  hrc::sim_clock_t tick{};
  tick.run_id = 9;
  tick.step = 1;
  tick.phase = hrc::sim_clock_t::PREPARE;
  bus.publish_msg(kChannelSimClock, tick);
  bus.publish("DATA", "x", 1);
  tick.step = -2;
  tick.phase = hrc::sim_clock_t::RUN;
  tick.component = "robot";
  bus.publish_msg(kChannelSimClock, tick);
  EXPECT_THROW(f.run(1000), RunAborted);
  EXPECT_EQ(bus.stats()["DATA"].received, 1);
}

TEST(LockstepTest, FollowerTakesTheFirstHandshakesRunAndRejectsOthers) {
  LcmBus bus("memq://");
  std::vector<int64_t> steps;
  LockstepFollower f(bus, "f", [&](int64_t s, int64_t) { steps.push_back(s); });
  hrc::sim_clock_t tick{};
  tick.step = 3;
  tick.run_id = 5;
  bus.publish_msg(kChannelSimClock, tick);  // before any handshake: nothing to follow
  tick.step = 0;
  tick.run_id = 0;
  bus.publish_msg(kChannelSimClock, tick);  // a handshake without a run
  tick.run_id = 5;
  bus.publish_msg(kChannelSimClock, tick);  // the handshake: run 5 from now on
  tick.run_id = 6;
  tick.step = 0;
  bus.publish_msg(kChannelSimClock, tick);  // a second owner's handshake
  tick.step = -1;
  bus.publish_msg(kChannelSimClock, tick);  // its end of run
  bus.handle_pending();
  EXPECT_EQ(f.run_id(), 5);
  EXPECT_EQ(steps, (std::vector<int64_t>{0}));
  EXPECT_FALSE(f.finished());
  EXPECT_EQ(bus.stats()[kChannelSimClock].rejected, 4);
  EXPECT_EQ(bus.stats()[kChannelSimAck].published, 1);
}

TEST(LockstepTest, FollowerGivenARunIdIgnoresEveryOtherHandshake) {
  LcmBus bus("memq://");
  int runs = 0;
  LockstepFollower f(bus, "f", [&](int64_t, int64_t) { ++runs; }, 42);
  LockstepOwner stranger(bus, {"f"}, 200, 41);
  EXPECT_THROW(stranger.handshake(0, 300), Error);  // f never answers run 41
  EXPECT_EQ(runs, 0);
  LockstepOwner owner(bus, {"f"}, 200, 42);
  owner.handshake(0, 300);
  owner.tick(1, 10);
  EXPECT_EQ(runs, 2);
  EXPECT_GT(bus.stats()[kChannelSimClock].rejected, 0);
}

TEST(LockstepTest, OwnersDrawDifferentRunIds) {
  LcmBus bus("memq://");
  LockstepOwner a(bus, {}), b(bus, {});
  EXPECT_NE(a.run_id(), 0);
  EXPECT_NE(a.run_id(), b.run_id());
}

TEST(LockstepTest, MissingFollowerTimesOutNamingIt) {
  LcmBus bus("memq://");
  LockstepFollower a(bus, "a", [](int64_t, int64_t) {}, 7);  // run 7 without a handshake
  LockstepOwner dut(bus, {"a", "ghost"}, 200, 7);
  try {
    dut.tick(1, 10);
    FAIL() << "expected a timeout";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("ghost"), std::string::npos);
    EXPECT_EQ(std::string(e.what()).find(" a,"), std::string::npos);
  }
}

TEST(LockstepTest, RepeatedHandshakeTickRunsOnceAndStepsMustIncrease) {
  LcmBus bus("memq://");
  int runs = 0;
  LockstepFollower f(bus, "f", [&](int64_t, int64_t) { ++runs; });
  hrc::sim_clock_t tick{};
  tick.run_id = 77;
  for (int i = 0; i < 3; ++i) bus.publish_msg(kChannelSimClock, tick);
  bus.handle_pending();
  EXPECT_EQ(runs, 1);
  EXPECT_EQ(bus.stats()[kChannelSimAck].published, 3);
  EXPECT_EQ(f.run_id(), 77);
  LockstepOwner dut(bus, {"f"}, 500, 77);
  dut.tick(4, 100);
  EXPECT_THROW(dut.tick(4, 200), InputError);
  tick.step = 9;
  tick.utime = 50;  // back in time, in this run: the owner broke the protocol
  bus.publish_msg(kChannelSimClock, tick);
  EXPECT_THROW(bus.handle_pending(), InputError);
}

}  // namespace
}  // namespace hrc::bus

namespace hrc::bus {
namespace {

TEST(LockstepFaultTest, ASilentFollowerEndsTheRunForEveryoneNamingIt) {
  LcmBus bus("memq://");
  LockstepFollower a(bus, "a", [](int64_t, int64_t) {}, 7);
  LockstepOwner dut(bus, {"a", "ghost"}, 200, 7);
  try {
    dut.tick(1, 10);
    FAIL() << "expected the run to be aborted";
  } catch (const RunAborted& e) {
    EXPECT_EQ(e.who(), "ghost");
  }
  EXPECT_TRUE(a.finished());  // the abort tick reached the follower that answered
  try {
    a.run(100);
    FAIL() << "expected the follower to end with RunAborted";
  } catch (const RunAborted& e) {
    EXPECT_EQ(e.who(), "ghost");
    EXPECT_NE(std::string(e.what()).find("ghost stopped answering"), std::string::npos);
  }
}

TEST(LockstepFaultTest, AnAbortTickOfAnotherRunIsRefused) {
  LcmBus bus("memq://");
  LockstepFollower a(bus, "a", [](int64_t, int64_t) {}, 7);
  hrc::sim_clock_t abort_tick{};
  abort_tick.step = -2;
  abort_tick.run_id = 8;
  abort_tick.component = "a";
  bus.publish_msg(kChannelSimClock, abort_tick);
  bus.handle_pending();
  EXPECT_FALSE(a.finished());
}

TEST(LockstepFaultTest, AFollowerWithoutTicksBlamesTheOwner) {
  LcmBus bus("memq://");
  LockstepFollower a(bus, "a", [](int64_t, int64_t) {}, 7);
  try {
    a.run(150);
    FAIL() << "expected RunAborted";
  } catch (const RunAborted& e) {
    EXPECT_EQ(e.who(), "the clock owner");
  }
}

TEST(LockstepFaultTest, AFollowerStartedAgainJoinsAtTheTickTheOwnerRepeats) {
  LcmBus bus("memq://");
  LockstepFollower a(bus, "a", [](int64_t, int64_t) {}, 7);
  std::unique_ptr<LockstepFollower> b;
  std::vector<int64_t> b_steps;
  LockstepOwner dut(bus, {"a", "b"}, 2000, 7);
  int passes = 0;
  // "b" comes up only while the owner already waits for tick 5.
  dut.set_pump([&] {
    if (++passes == 5) {
      b = std::make_unique<LockstepFollower>(
          bus, "b", [&](int64_t step, int64_t) { b_steps.push_back(step); }, 7);
    }
  });
  dut.tick(5, 50);
  dut.tick(6, 60);
  EXPECT_EQ(b_steps, (std::vector<int64_t>{5, 6}));
}

TEST(LockstepFaultTest, PacedTicksKeepWallTimeAndAbortOnASilentFollower) {
  LcmBus bus("memq://");
  int runs = 0;
  LockstepFollower a(bus, "a", [&](int64_t, int64_t) { ++runs; }, 7);
  LockstepOwner dut(bus, {"a"}, 150, 7);
  dut.handshake(0);
  const auto start = std::chrono::steady_clock::now();
  for (int k = 1; k <= 5; ++k) dut.tick_paced(k, 10000 * k, start + std::chrono::milliseconds(10 * k));
  EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(50));
  EXPECT_EQ(runs, 6);  // the handshake and five ticks
  LockstepOwner lonely(bus, {"a", "gone"}, 100, 7);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    for (int k = 10;; ++k) lonely.tick_paced(k, 10000 * k, t0 + std::chrono::milliseconds(10 * (k - 9)));
  } catch (const RunAborted& e) {
    EXPECT_EQ(e.who(), "gone");
  }
}

}  // namespace
}  // namespace hrc::bus
