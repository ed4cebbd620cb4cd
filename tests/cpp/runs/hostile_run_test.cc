// The hostile messages the issue saw on the bus, each replayed: a zero-length string, a
// huge array count, a frame stamped in the future, a spoofed end-of-run tick, a forged
// ack; one by one on a bus, then all together into a whole cell run on memq://.
#include <gtest/gtest.h>

#include <functional>
#include <hrc/selection_decision_t.hpp>
#include <hrc/sim_clock_t.hpp>
#include <hrc/skeleton_t.hpp>

#include "bus/clock.h"
#include "cell/perception.h"
#include "runs/run.h"
#include "support/counting_new.h"  // the one definition of the allocation counter in runs_test
#include "support/hostile_messages.h"
#include "support/skeleton_frames.h"
#include "support/station_model.h"

namespace hrc::runs {
namespace {

using testing::bytes_allocated_on_this_thread;
using testing::encode;
using testing::skeleton_header;
using testing::zero_length_last_string;

void publish(bus::Bus& bus, const std::string& channel, const std::vector<uint8_t>& b) {
  bus.publish(channel, b.data(), static_cast<int>(b.size()));
}

TEST(SeenTest, ZeroLengthStringsAreCountedNotThrown) {
  bus::LcmBus bus("memq://");
  int delivered = 0;
  bus.subscribe_msg<hrc::sim_clock_t>(
      bus::kChannelSimAck, [&](const std::string&, const hrc::sim_clock_t&) { ++delivered; });
  bus.subscribe_msg<hrc::selection_decision_t>(
      bus::kChannelDecision,
      [&](const std::string&, const hrc::selection_decision_t&) { ++delivered; });
  const auto clock = zero_length_last_string(encode(hrc::sim_clock_t{}));
  const auto decision = zero_length_last_string(encode(hrc::selection_decision_t{}));
  publish(bus, bus::kChannelSimAck, clock);
  publish(bus, bus::kChannelDecision, decision);
  EXPECT_NO_THROW(bus.handle_pending());
  EXPECT_EQ(delivered, 0);
  EXPECT_EQ(bus.stats()[bus::kChannelSimAck].decode_errors, 1);
  EXPECT_EQ(bus.stats()[bus::kChannelDecision].decode_errors, 1);
}

TEST(SeenTest, HugeSkeletonCountIsRefusedBeforeAnythingIsAllocated) {
  bus::LcmBus bus("memq://");
  int delivered = 0;
  bus.subscribe_msg<hrc::skeleton_t>(
      bus::kChannelSkeleton, [&](const std::string&, const hrc::skeleton_t&) { ++delivered; });
  // 2^20 joints in a 32-byte message: the generated decoder would resize to 24 MiB of
  // vectors before finding no payload (the 3.5 GB used ~1.5e8).
  const auto header = skeleton_header<hrc::skeleton_t>(1 << 20);
  ASSERT_EQ(header.size(), 32u);
  const auto negative = skeleton_header<hrc::skeleton_t>(-7);
  publish(bus, bus::kChannelSkeleton, header);
  publish(bus, bus::kChannelSkeleton, negative);
  const int64_t before = bytes_allocated_on_this_thread();
  EXPECT_NO_THROW(bus.handle_pending());
  // memq copies each message (< 100 bytes) and the handler makes a Msg: a few hundred
  // bytes, nothing near the claimed size.
  EXPECT_LT(bytes_allocated_on_this_thread() - before, 4096);
  EXPECT_EQ(delivered, 0);
  EXPECT_EQ(bus.stats()[bus::kChannelSkeleton].decode_errors, 2);
}

const Eigen::Vector3d kAway(0.0, -0.4, 1.1);  // the wrist near no station

// Runs the recognizer on a dwell at WS1, with @p extra published before frame @p at;
// returns the access events.
std::vector<hrc::access_event_t> dwell(const std::function<void(bus::Bus&, int64_t)>& extra,
                                       cell::RecognizerCounts* counts = nullptr,
                                       int64_t* rejected = nullptr) {
  const model::CellModel model =
      model::load_cell_model(testing::write_station_model("hostile_recognizer"));
  bus::LcmBus bus("memq://");
  cell::AccessRecognizer dut(model);
  dut.on_start(bus, 0);
  std::vector<hrc::access_event_t> events;
  bus.subscribe_msg<hrc::access_event_t>(
      bus::kChannelAccess,
      [&](const std::string&, const hrc::access_event_t& e) { events.push_back(e); });
  const Eigen::Vector3d ws1 = CellLayout().position(Station::kWs1);
  for (int i = 0; i < 90; ++i) {
    const int64_t t = 1000000 + 33333 * i;
    extra(bus, t);
    bus.publish_msg(bus::kChannelSkeleton, frame(t, i >= 10 && i < 70 ? ws1 : kAway));
    bus.handle_pending();
    dut.on_tick(t);  // the clock's time: the frame was captured now
    bus.handle_pending();
  }
  if (counts) *counts = dut.counts();
  if (rejected) *rejected = bus.stats()[bus::kChannelSkeleton].rejected;
  return events;
}

TEST(SeenTest, FrameStampedInTheFutureIsRejectedAndDoesNotPoisonLaterFrames) {
  const auto clean = dwell([](bus::Bus&, int64_t) {});
  ASSERT_EQ(clean.size(), 2u);  // enter, exit
  cell::RecognizerCounts counts;
  int64_t rejected = 0;
  const auto hostile = dwell(
      [](bus::Bus& bus, int64_t t) {
        if (t == 1000000 + 33333 * 5) {
          bus.publish_msg(bus::kChannelSkeleton, frame(t + 60000000, kAway));
        }
      },
      &counts, &rejected);
  ASSERT_EQ(hostile.size(), clean.size());
  for (size_t i = 0; i < clean.size(); ++i) {
    EXPECT_EQ(encode(hostile[i]), encode(clean[i])) << "event " << i;
  }
  EXPECT_EQ(counts.future_time, 1);
  EXPECT_EQ(counts.backwards_time, 0);
  EXPECT_EQ(rejected, 1);
}

TEST(SeenTest, FrameWithinTheToleranceIsAccepted) {
  cell::RecognizerCounts counts;
  dwell(
      [](bus::Bus& bus, int64_t t) {
        if (t == 1000000) bus.publish_msg(bus::kChannelSkeleton, frame(t - 1000, kAway));
      },
      &counts);
  EXPECT_EQ(counts.future_time, 0);
  EXPECT_EQ(counts.frames, 91);
  // A frame stamped exactly the tolerance ahead is still a frame; the real frames of that
  // tick and the next (both before it) are skipped as backwards, no more.
  counts = {};
  dwell(
      [](bus::Bus& bus, int64_t t) {
        if (t == 1000000) {
          bus.publish_msg(bus::kChannelSkeleton, frame(t + cell::kFrameFutureToleranceUs, kAway));
        }
      },
      &counts);
  EXPECT_EQ(counts.future_time, 0);
  EXPECT_EQ(counts.backwards_time, 2);
}

TEST(SeenTest, SpoofedEndOfRunTickIsRejectedAndTheRunGoesOn) {
  bus::LcmBus bus("memq://");
  std::vector<int64_t> steps;
  bus::LockstepFollower f(bus, "f", [&](int64_t s, int64_t) { steps.push_back(s); });
  bus::LockstepOwner owner(bus, {"f"}, 1000);
  owner.handshake(0, 1000);
  owner.tick(1, 10000);
  hrc::sim_clock_t spoof{};
  spoof.step = -1;
  spoof.utime = 37000000;
  spoof.run_id = owner.run_id() + 1;
  bus.publish_msg(bus::kChannelSimClock, spoof);
  owner.tick(2, 20000);
  EXPECT_FALSE(f.finished());
  owner.tick(3, 30000);
  owner.finish(40000);
  bus.handle_pending();
  EXPECT_TRUE(f.finished());
  EXPECT_EQ(steps, (std::vector<int64_t>{0, 1, 2, 3}));
  EXPECT_EQ(bus.stats()[bus::kChannelSimClock].rejected, 1);
}

TEST(SeenTest, ForgedAckDoesNotStandInForAMissingFollower) {
  bus::LcmBus bus("memq://");
  bus::LockstepFollower a(bus, "a", [](int64_t, int64_t) {});
  bus::LockstepOwner owner(bus, {"a", "ghost"}, 300);
  hrc::sim_clock_t forged{};
  forged.step = 1;
  forged.utime = 10;
  forged.component = "ghost";
  forged.run_id = owner.run_id() ^ 1;
  bus.publish_msg(bus::kChannelSimAck, forged);
  EXPECT_THROW(owner.tick(1, 10), Error);
  EXPECT_EQ(bus.stats()[bus::kChannelSimAck].rejected, 1);
}

// The cell as hrc_runtime's processes run it, every component following the lockstep
// clock, here on one memq:// bus. @p inject(bus, step, utime, run_id) may publish before
// each tick.
using Injector = std::function<void(bus::Bus&, int64_t, int64_t)>;
TaskSummary run_cell(const RunConfig& config, const Injector& inject, bool* finished_early) {
  bus::LcmBus bus(config.lcm_url);
  DecisionTally tally(bus);
  ComponentSet set = make_components(config, {"all"});
  for (auto& c : set.components) c->on_start(bus, 0);
  int64_t now = 0;
  bus::LockstepFollower follower(bus, "cell", [&](int64_t, int64_t t) {
    now = t;
    for (auto& c : set.components) c->on_tick(t);
  });
  bus::LockstepOwner owner(bus, {"cell"}, 10000);
  owner.handshake(0, 5000);
  const auto end_us = static_cast<int64_t>(config.duration_s * 1e6);
  int64_t step = 1;
  *finished_early = false;
  for (int64_t t = config.tick_us; t <= end_us; t += config.tick_us, ++step) {
    inject(bus, step, t);
    owner.tick(step, t);
    if (follower.finished()) *finished_early = true;
  }
  owner.finish(end_us);
  bus.handle_pending();
  return summarize(config, set, bus, tally, 1e-6 * static_cast<double>(now), 0.0);
}

TEST(HostileRunTest, EverySeenMessageLeavesTheDecisionsOfACleanRun) {
  RunConfig c;
  c.seed = 9;
  c.mode = selection::Mode::kRuleBased;
  c.model_dir = testing::write_station_model("hostile_run_model");
  c.duration_s = 40.0;
  c.stop_when_finished = false;
  bool early = false;
  const TaskSummary clean = run_cell(c, [](bus::Bus&, int64_t, int64_t) {}, &early);
  ASSERT_FALSE(early);
  ASSERT_GT(clean.decisions, 5);
  EXPECT_EQ(clean.decode_errors, 0);
  EXPECT_EQ(clean.rejected, 0);

  std::mt19937_64 rng(4242);
  const std::vector<uint8_t> good_frame = encode(frame(0, kAway));
  int64_t random_bodies = 0;
  const TaskSummary hostile = run_cell(
      c,
      [&](bus::Bus& bus, int64_t step, int64_t t) {
        if (step == 100) {
          publish(bus, bus::kChannelSimClock, zero_length_last_string(encode(hrc::sim_clock_t{})));
          publish(bus, bus::kChannelSimAck, zero_length_last_string(encode(hrc::sim_clock_t{})));
          publish(bus, bus::kChannelDecision,
                  zero_length_last_string(encode(hrc::selection_decision_t{})));
        } else if (step == 300) {
          bus.publish_msg(bus::kChannelSkeleton, frame(t + 30000000, {0.4, 0.2, 0.8}));
        } else if (step == 500) {
          publish(bus, bus::kChannelSkeleton, skeleton_header<hrc::skeleton_t>(150000000));
        } else if (step > 600 && step <= 700) {  // random bodies after a valid fingerprint
          std::vector<uint8_t> b = good_frame;
          for (size_t i = 8; i < b.size(); ++i) b[i] = static_cast<uint8_t>(rng());
          publish(bus, bus::kChannelSkeleton, b);
          ++random_bodies;
        } else if (step == 800) {
          hrc::sim_clock_t end{};
          end.step = -1;
          end.utime = t;
          end.run_id = 1;  // the owner draws a random 64-bit id: not this one
          bus.publish_msg(bus::kChannelSimClock, end);
        }
      },
      &early);
  EXPECT_FALSE(early);
  EXPECT_DOUBLE_EQ(hostile.sim_duration_s, clean.sim_duration_s);
  EXPECT_EQ(hostile.decisions, clean.decisions);
  EXPECT_EQ(hostile.decisions_per_task, clean.decisions_per_task);
  EXPECT_EQ(hostile.wrong_decisions, clean.wrong_decisions);
  EXPECT_EQ(hostile.robot_tasks_done, clean.robot_tasks_done);
  EXPECT_EQ(hostile.access.recognized, clean.access.recognized);
  // Counted where they arrived: three zero-length strings, the huge header, the random
  // bodies (a random num_joints matches the body's length with odds 2^-32).
  EXPECT_EQ(hostile.messages.at(bus::kChannelSimClock).decode_errors, 1);
  EXPECT_EQ(hostile.messages.at(bus::kChannelSimAck).decode_errors, 1);
  EXPECT_EQ(hostile.messages.at(bus::kChannelDecision).decode_errors, 1);
  EXPECT_EQ(hostile.messages.at(bus::kChannelSkeleton).decode_errors, 1 + random_bodies);
  EXPECT_EQ(hostile.messages.at(bus::kChannelSimClock).rejected, 1);  // the spoofed end
  EXPECT_EQ(hostile.messages.at(bus::kChannelSkeleton).rejected, 1);  // the future frame
  EXPECT_EQ(hostile.recognizer.future_time, hostile.messages.at(bus::kChannelSkeleton).rejected);
  EXPECT_GT(hostile.rejected + hostile.decode_errors, 0);
  std::cerr << "clean:   " << clean.to_string() << "\nhostile: " << hostile.to_string() << "\n";
}

}  // namespace
}  // namespace hrc::runs
