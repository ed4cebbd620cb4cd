#pragma once
// Hostile and broken lcm-gen encodings for the bus tests and the decoder fuzzer: the
// messages of the "seen" list, built byte by byte, and a seeded mutator.
#include <cstdint>
#include <algorithm>
#include <cstring>
#include <memory>
#include <hrc/access_event_t.hpp>
#include <hrc/cell_state_t.hpp>
#include <hrc/feedback_t.hpp>
#include <hrc/robot_cmd_t.hpp>
#include <hrc/robot_state_t.hpp>
#include <hrc/selection_decision_t.hpp>
#include <hrc/sim_clock_t.hpp>
#include <hrc/skeleton_t.hpp>
#include <hrc/task_estimate_t.hpp>
#include <random>
#include <string>
#include <vector>

#include "bus/guarded_decode.h"

namespace hrc::testing {

int64_t bytes_allocated_on_this_thread();

template <typename Msg>
std::vector<uint8_t> encode(const Msg& m) {
  std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

/// Writes @p v big-endian at @p at (lcm's byte order); nothing if it does not fit.
inline void put_be32(std::vector<uint8_t>& b, size_t at, uint32_t v) {
  if (b.size() < 4 || at > b.size() - 4) return;
  for (size_t i = 0; i < 4; ++i) b[at + i] = static_cast<uint8_t>(v >> (24 - 8 * i));
}
inline void put_be64(std::vector<uint8_t>& b, size_t at, uint64_t v) {
  if (b.size() < 8 || at > b.size() - 8) return;
  for (size_t i = 0; i < 8; ++i) b[at + i] = static_cast<uint8_t>(v >> (56 - 8 * i));
}

/// @p encoded ends in an empty string (length 1, then its NUL): drops the NUL and writes
/// length 0, the zero-length string lcm-gen's C++ decoder throws std::length_error on.
inline std::vector<uint8_t> zero_length_last_string(std::vector<uint8_t> encoded) {
  if (encoded.size() < 13 || encoded.back() != 0) return encoded;  // not such a message
  encoded.pop_back();
  put_be32(encoded, encoded.size() - 4, 0);
  return encoded;
}

/// A skeleton_t encoding cut after its header (fingerprint, utime, frame, person_id,
/// num_joints: 32 bytes) claiming @p num_joints joints.
template <typename Skeleton>
std::vector<uint8_t> skeleton_header(int32_t num_joints) {
  Skeleton s{};
  s.num_joints = 0;
  std::vector<uint8_t> b = encode(s);  // 32 bytes: no arrays
  put_be32(b, 28, static_cast<uint32_t>(num_joints));
  return b;
}

/// One hostile variant of a valid @p encoded message, drawn from @p rng: truncated,
/// bit-flipped, an int32 (a count or a string length) set to zero, negative or huge,
/// a foreign fingerprint, random bytes after the fingerprint, or extra bytes.
inline std::vector<uint8_t> mutate(const std::vector<uint8_t>& encoded, std::mt19937_64& rng) {
  std::vector<uint8_t> b = encoded;
  auto pick = [&](size_t n) { return std::uniform_int_distribution<size_t>(0, n - 1)(rng); };
  std::uniform_int_distribution<int> byte(0, 255);
  switch (pick(7)) {
    case 0:  // truncated
      b.resize(pick(b.size()));
      break;
    case 1: {  // 1 to 8 bit flips
      const size_t flips = 1 + pick(8);
      for (size_t i = 0; i < flips; ++i) b[pick(b.size())] ^= static_cast<uint8_t>(1u << pick(8));
      break;
    }
    case 2: {  // an int32 anywhere after the fingerprint: zero, -1, negative, huge
      if (b.size() < 12) break;
      static const uint32_t kValues[] = {0u, 0xffffffffu, 0x80000000u, 0x7fffffffu,
                                         0x08000000u, 0x00100000u};
      put_be32(b, 8 + pick(b.size() - 11), kValues[pick(6)]);
      break;
    }
    case 3:  // foreign fingerprint
      put_be64(b, 0, rng());
      break;
    case 4:  // random body after a valid fingerprint, of random length
      b.resize(8 + pick(4 * encoded.size() + 64));
      for (size_t i = 8; i < b.size(); ++i) b[i] = static_cast<uint8_t>(byte(rng));
      break;
    case 5:  // trailing bytes
      for (size_t i = 0, n = 1 + pick(16); i < n; ++i) b.push_back(static_cast<uint8_t>(byte(rng)));
      break;
    default:  // a run of random bytes overwritten in place
      for (size_t i = pick(b.size()), n = 1 + pick(16); i < b.size() && n > 0; ++i, --n) {
        b[i] = static_cast<uint8_t>(byte(rng));
      }
      break;
  }
  return b;
}

/// Random valid messages of each type: any bit pattern in the scalars, counts 0..40,
/// strings 0..40 bytes (any byte but NUL, which a C string cannot hold).
class RandomMessages {
 public:
  explicit RandomMessages(uint64_t seed) : rng_(seed) {}

  void fill(hrc::access_event_t& m) {
    m.utime = i64();
    m.skt = i32();
    m.kind = static_cast<int8_t>(i32());
    m.duration_s = f64();
    for (double& p : m.position) p = f64();
    m.mahalanobis = f64();
  }
  void fill(hrc::cell_state_t& m) {
    m.utime = i64();
    for (int32_t* f : {&m.blocks_ws1, &m.containers_ws1, &m.products_ws3, &m.products_ws4,
                       &m.stored, &m.assemblies_made, &m.assemblies_total}) {
      *f = i32();
    }
    m.achievement_rate = f64();
    m.finished = static_cast<int8_t>(i32());
  }
  void fill(hrc::feedback_t& m) {
    m.utime = i64();
    m.decision_id = i64();
    m.robot_task = i32();
    m.correct_task = i32();
    m.revision = static_cast<int8_t>(i32());
  }
  void fill(hrc::robot_cmd_t& m) {
    m.utime = i64();
    m.decision_id = i64();
    m.task = i32();
  }
  void fill(hrc::robot_state_t& m) {
    m.utime = i64();
    m.num_joints = count();
    for (auto* v : {&m.q, &m.qd, &m.tau}) v->assign(static_cast<size_t>(m.num_joints), f64());
    for (double* a : {m.y, m.y_ref, m.wrench}) {
      for (int i = 0; i < 3; ++i) a[i] = f64();
    }
    m.task = i32();
    m.motion = i32();
    m.holding = static_cast<int8_t>(i32());
    m.speed_scale = f64();
    m.separation_m = f64();
  }
  void fill(hrc::selection_decision_t& m) {
    m.utime = i64();
    m.decision_id = i64();
    m.mode = static_cast<int8_t>(i32());
    m.task = i32();
    m.current_skt = i32();
    m.estimated_next_skt = i32();
    m.human_error = static_cast<int8_t>(i32());
    m.asking = static_cast<int8_t>(i32());
    m.num_tasks = count();
    m.executable.resize(static_cast<size_t>(m.num_tasks));
    m.priority.resize(static_cast<size_t>(m.num_tasks));
    for (int i = 0; i < m.num_tasks; ++i) {
      m.executable[static_cast<size_t>(i)] = static_cast<int8_t>(i32());
      m.priority[static_cast<size_t>(i)] = f64();
    }
    m.reason = str();
  }
  void fill(hrc::sim_clock_t& m) {
    m.utime = i64();
    m.step = i64();
    m.run_id = i64();
    m.component = str();
  }
  void fill(hrc::skeleton_t& m) {
    m.utime = i64();
    m.frame = i64();
    m.person_id = i32();
    m.num_joints = count();
    m.position.resize(static_cast<size_t>(m.num_joints));
    m.confidence.resize(static_cast<size_t>(m.num_joints));
    for (int j = 0; j < m.num_joints; ++j) {
      m.position[static_cast<size_t>(j)] = {f64(), f64(), f64()};
      m.confidence[static_cast<size_t>(j)] = static_cast<float>(f64());
    }
  }
  void fill(hrc::task_estimate_t& m) {
    m.utime = i64();
    m.current_skt = i32();
    m.previous_skt = i32();
    m.work_time_class = i32();
    m.elapsed_s = f64();
    m.expected_work_time_s = f64();
    m.human_error = static_cast<int8_t>(i32());
    m.estimated_next_skt = i32();
    m.num_skts = count();
    m.next_skt_prob.resize(static_cast<size_t>(m.num_skts));
    for (double& p : m.next_skt_prob) p = f64();
    m.completed_accesses.resize(static_cast<size_t>(m.num_skts));
    for (int64_t& n : m.completed_accesses) n = i64();
  }

  template <typename Msg>
  Msg next() {
    Msg m{};
    fill(m);
    return m;
  }
  std::mt19937_64& rng() { return rng_; }

 private:
  int64_t i64() { return static_cast<int64_t>(rng_()); }
  int32_t i32() { return static_cast<int32_t>(rng_()); }
  double f64() {  // any bit pattern: NaNs, infinities, denormals round-trip bit for bit
    const uint64_t bits = rng_();
    double d;
    std::memcpy(&d, &bits, sizeof d);
    return d;
  }
  int32_t count() { return std::uniform_int_distribution<int32_t>(0, 40)(rng_); }
  std::string str() {
    std::string s(static_cast<size_t>(count()), 'x');
    for (char& c : s) c = static_cast<char>(std::uniform_int_distribution<int>(1, 255)(rng_));
    return s;
  }

  std::mt19937_64 rng_;
};

/// What a fuzz run of one type saw. Every "bad_*" must stay 0.
struct FuzzCounts {
  int64_t messages = 0;        ///< hostile variants decoded
  int64_t accepted = 0;        ///< of those, decoded (a mutation can leave a valid encoding)
  int64_t foreign = 0;         ///< refused: another type's fingerprint
  int64_t malformed = 0;       ///< refused: sizes do not fit
  int64_t decoder_failed = 0;  ///< refused by the generated decoder after the walk passed
  int64_t bad_valid_refused = 0;     ///< a valid encoding refused
  int64_t bad_allocated = 0;         ///< a refused message allocated memory
  int64_t bad_not_round_trip = 0;    ///< an accepted message does not re-encode to its bytes
  int64_t max_accepted_alloc_per_byte = 0;  ///< bytes allocated per payload byte, accepted
};

/// Feeds @p n hostile variants of random valid Msg encodings (a fresh one every 8)
/// through guarded_decode and checks: valid ones decode, refused ones allocate nothing,
/// accepted ones re-encode to exactly their bytes.
template <typename Msg>
FuzzCounts fuzz_type(RandomMessages& gen, int64_t n) {
  FuzzCounts c;
  std::vector<uint8_t> valid;
  for (int64_t i = 0; i < n; ++i) {
    if (i % 8 == 0) {
      valid = encode(gen.next<Msg>());
      Msg m;
      const auto s = bus::guarded_decode(valid.data(), static_cast<int>(valid.size()), m);
      if (s != bus::DecodeStatus::kOk || encode(m) != valid) {
        ++c.bad_valid_refused;
      }
    }
    // An exact-size heap copy, so that AddressSanitizer sees any read past the end.
    const std::vector<uint8_t> hostile = mutate(valid, gen.rng());
    const std::unique_ptr<uint8_t[]> bytes(new uint8_t[hostile.size()]);
    std::memcpy(bytes.get(), hostile.data(), hostile.size());
    const int size = static_cast<int>(hostile.size());
    Msg m;
    const int64_t before = bytes_allocated_on_this_thread();
    const bus::DecodeStatus s = bus::guarded_decode(bytes.get(), size, m);
    const int64_t allocated = bytes_allocated_on_this_thread() - before;
    ++c.messages;
    switch (s) {
      case bus::DecodeStatus::kOk:
        ++c.accepted;
        if (encode(m) != hostile) ++c.bad_not_round_trip;
        c.max_accepted_alloc_per_byte =
            std::max(c.max_accepted_alloc_per_byte, allocated / std::max(size, 1));
        break;
      case bus::DecodeStatus::kForeign: ++c.foreign; break;
      case bus::DecodeStatus::kMalformed: ++c.malformed; break;
      case bus::DecodeStatus::kDecoderFailed: ++c.decoder_failed; break;
    }
    if (s != bus::DecodeStatus::kOk && allocated != 0) ++c.bad_allocated;
  }
  return c;
}

}  // namespace hrc::testing
