// The guarded decoders: each type's wire layout against lcm-gen's encoder, hand-built
// hostile bytes with known answers, and a seeded fuzz of every type (the long run is
// scripts/fuzz_decoders.sh, under AddressSanitizer and UBSan).
#include "bus/guarded_decode.h"

#include <gtest/gtest.h>

#include "support/counting_new.h"  // the one definition of the allocation counter in bus_test
#include "support/hostile_messages.h"

namespace hrc::bus {
namespace {

using testing::encode;
using testing::put_be32;

template <typename Msg>
DecodeStatus check(const std::vector<uint8_t>& b) {
  Msg m;
  return guarded_decode(b.data(), static_cast<int>(b.size()), m);
}

TEST(WireLayoutTest, KnownSizesByHand) {
  hrc::sim_clock_t k{};
  k.component = "ab";
  // fingerprint 8, utime 8, step 8, run_id 8, phase 1, length 4, "ab\0" 3
  ASSERT_EQ(encode(k).size(), 40u);
  EXPECT_EQ(check<hrc::sim_clock_t>(encode(k)), DecodeStatus::kOk);
  hrc::skeleton_t s{};
  s.num_joints = 18;
  s.position.assign(18, std::vector<double>(3, 0.0));
  s.confidence.assign(18, 0.0f);
  // 8 + utime 8 + frame 8 + person 4 + count 4 + 18 * 3 * 8 + 18 * 4
  ASSERT_EQ(encode(s).size(), 536u);
  EXPECT_EQ(check<hrc::skeleton_t>(encode(s)), DecodeStatus::kOk);
  hrc::access_event_t a{};
  ASSERT_EQ(encode(a).size(), 8u + 53u);
  EXPECT_EQ(check<hrc::access_event_t>(encode(a)), DecodeStatus::kOk);
}

// Every layout agrees with lcm-gen's encoder on random valid messages: accepted, and the
// decoded message re-encodes to the same bytes. A field added to a .lcm file without its
// layout fails here.
template <typename Msg>
void expect_layout_matches_encoder(uint64_t seed) {
  testing::RandomMessages gen(seed);
  for (int i = 0; i < 200; ++i) {
    const auto b = encode(gen.next<Msg>());
    Msg m;
    ASSERT_EQ(guarded_decode(b.data(), static_cast<int>(b.size()), m), DecodeStatus::kOk)
        << Msg::getTypeName() << " #" << i;
    ASSERT_EQ(encode(m), b) << Msg::getTypeName() << " #" << i;
  }
}

TEST(WireLayoutTest, EveryTypeMatchesTheGeneratedEncoder) {
  expect_layout_matches_encoder<hrc::access_event_t>(1);
  expect_layout_matches_encoder<hrc::cell_state_t>(2);
  expect_layout_matches_encoder<hrc::feedback_t>(3);
  expect_layout_matches_encoder<hrc::robot_cmd_t>(4);
  expect_layout_matches_encoder<hrc::robot_state_t>(5);
  expect_layout_matches_encoder<hrc::selection_decision_t>(6);
  expect_layout_matches_encoder<hrc::sim_clock_t>(7);
  expect_layout_matches_encoder<hrc::skeleton_t>(8);
  expect_layout_matches_encoder<hrc::task_estimate_t>(9);
}

TEST(GuardedDecodeTest, HandBuiltHostileBytes) {
  hrc::selection_decision_t d{};
  d.num_tasks = 2;
  d.executable = {1, 0};
  d.priority = {0.5, 0.25};
  d.reason = "ok";
  const auto good = encode(d);
  ASSERT_EQ(check<hrc::selection_decision_t>(good), DecodeStatus::kOk);
  const size_t count_at = 8 + 30, reason_at = count_at + 4 + 2 + 16;

  auto b = good;  // a string length of 0 (lcm-gen's decoder throws std::length_error)
  put_be32(b, reason_at, 0);
  b.resize(reason_at + 4);
  EXPECT_EQ(check<hrc::selection_decision_t>(b), DecodeStatus::kMalformed);
  b = good;  // negative string length
  put_be32(b, reason_at, 0xfffffffbu);
  EXPECT_EQ(check<hrc::selection_decision_t>(b), DecodeStatus::kMalformed);
  b = good;  // no terminating NUL
  b.back() = 'x';
  EXPECT_EQ(check<hrc::selection_decision_t>(b), DecodeStatus::kMalformed);
  b = good;  // a count one larger than the arrays
  put_be32(b, count_at, 3);
  EXPECT_EQ(check<hrc::selection_decision_t>(b), DecodeStatus::kMalformed);
  put_be32(b, count_at, 0x7fffffffu);  // huge
  EXPECT_EQ(check<hrc::selection_decision_t>(b), DecodeStatus::kMalformed);
  put_be32(b, count_at, 0xffffffffu);  // -1: resize(SIZE_MAX) in the generated decoder
  EXPECT_EQ(check<hrc::selection_decision_t>(b), DecodeStatus::kMalformed);
  b = good;  // one byte short, one byte over
  b.pop_back();
  EXPECT_EQ(check<hrc::selection_decision_t>(b), DecodeStatus::kMalformed);
  b = good;
  b.push_back(0);
  EXPECT_EQ(check<hrc::selection_decision_t>(b), DecodeStatus::kMalformed);
  // Another type's bytes, nothing, a lone fingerprint.
  EXPECT_EQ(check<hrc::selection_decision_t>(encode(hrc::feedback_t{})), DecodeStatus::kForeign);
  EXPECT_EQ(check<hrc::selection_decision_t>({}), DecodeStatus::kMalformed);
  b.resize(8);
  EXPECT_EQ(check<hrc::selection_decision_t>(b), DecodeStatus::kMalformed);
  hrc::selection_decision_t m;
  EXPECT_EQ(guarded_decode(nullptr, 0, m), DecodeStatus::kMalformed);
  EXPECT_EQ(guarded_decode(good.data(), -1, m), DecodeStatus::kMalformed);
}

TEST(GuardedDecodeTest, HugeCountsAllocateNothing) {
  for (const int32_t n : {1 << 20, 150000000, 0x7fffffff, -1, -150000000}) {
    const auto b = testing::skeleton_header<hrc::skeleton_t>(n);
    hrc::skeleton_t m;
    const int64_t before = testing::bytes_allocated_on_this_thread();
    EXPECT_EQ(guarded_decode(b.data(), static_cast<int>(b.size()), m), DecodeStatus::kMalformed);
    EXPECT_EQ(testing::bytes_allocated_on_this_thread() - before, 0) << n;
  }
}

// ~10^3 hostile variants of every type (scripts/fuzz_decoders.sh runs 10^5 and more).
template <typename Msg>
void fuzz(uint64_t seed) {
  testing::RandomMessages gen(seed);
  const testing::FuzzCounts c = testing::fuzz_type<Msg>(gen, 1000);
  SCOPED_TRACE(Msg::getTypeName());
  EXPECT_EQ(c.bad_valid_refused, 0);
  EXPECT_EQ(c.bad_allocated, 0);
  EXPECT_EQ(c.bad_not_round_trip, 0);
  EXPECT_EQ(c.messages, 1000);
  EXPECT_GT(c.malformed, 100);  // the mutator reaches the size checks
  EXPECT_GT(c.foreign, 50);
  EXPECT_EQ(c.decoder_failed, 0);  // the walk leaves the generated decoder nothing to refuse
  // Decoding allocates at most a few bytes per payload byte (vector headers of position).
  EXPECT_LE(c.max_accepted_alloc_per_byte, 4);
}

TEST(DecodeFuzzTest, SeededHostileVariantsOfEveryType) {
  fuzz<hrc::access_event_t>(11);
  fuzz<hrc::cell_state_t>(12);
  fuzz<hrc::feedback_t>(13);
  fuzz<hrc::robot_cmd_t>(14);
  fuzz<hrc::robot_state_t>(15);
  fuzz<hrc::selection_decision_t>(16);
  fuzz<hrc::sim_clock_t>(17);
  fuzz<hrc::skeleton_t>(18);
  fuzz<hrc::task_estimate_t>(19);
}

}  // namespace
}  // namespace hrc::bus
