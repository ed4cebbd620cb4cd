#pragma once
/// @file Decoding lcm-gen messages from untrusted bytes. lcm-gen's C++ decoders resize
/// every variable array to its count before they look at the payload (a 32-byte
/// skeleton_t claiming 1.5e8 joints allocates 3.5 GB) and throw std::length_error on a
/// zero-length string. guarded_decode() first walks the encoding (lcm-gen's: an 8-byte
/// fingerprint, then the fields big-endian in declaration order, a string as an int32
/// length counting its NUL and the bytes, a variable array as its elements, sized by
/// its num_* field) checking every count and length against the bytes that remain, and
/// only then lets the generated decoder run, so nothing is allocated for a message that
/// does not fit its own payload exactly.
///
/// Each type's layout is written once below, in the order of its .lcm file; the tests
/// check it against the generated encoder for every type.

#include <cstdint>
#include <cstring>
#include <exception>
#include <hrc/access_event_t.hpp>
#include <hrc/cell_state_t.hpp>
#include <hrc/feedback_t.hpp>
#include <hrc/robot_cmd_t.hpp>
#include <hrc/robot_state_t.hpp>
#include <hrc/selection_decision_t.hpp>
#include <hrc/sim_clock_t.hpp>
#include <hrc/skeleton_t.hpp>
#include <hrc/task_estimate_t.hpp>

namespace hrc::bus {

/// Walks an lcm encoding, checking each field against the bytes that remain. A failed
/// check latches: later calls do nothing and count() returns 0.
class WireWalk {
 public:
  WireWalk(const uint8_t* data, int64_t size) : data_(data), size_(size) {}

  /// @p n bytes of fixed-size fields.
  void fixed(int64_t n) {
    if (ok_ && n <= size_ - pos_) {
      pos_ += n;
    } else {
      ok_ = false;
    }
  }
  /// An int32 array count (a num_* field); a negative one fails.
  int64_t count() {
    const int64_t n = int32();
    if (n < 0) ok_ = false;
    return ok_ ? n : 0;
  }
  /// @p n elements of @p elem_bytes each (n, elem_bytes >= 0 and < 2^31: no overflow).
  void array(int64_t n, int64_t elem_bytes) { fixed(n * elem_bytes); }
  /// A string as lcm's encoder writes a C string: its length counts the terminating NUL,
  /// so it is at least 1, the last byte is 0 and no other is (the decoder would keep an
  /// inner NUL that re-encoding drops).
  void string() {
    const int64_t n = int32();
    if (!ok_ || n < 1 || n > size_ - pos_ || data_[pos_ + n - 1] != 0 ||
        std::memchr(data_ + pos_, 0, static_cast<size_t>(n - 1)) != nullptr) {
      ok_ = false;
      return;
    }
    pos_ += n;
  }
  /// The 8-byte fingerprint, compared with @p hash.
  void fingerprint(int64_t hash) {
    if (!ok_ || size_ < 8) {
      ok_ = false;
      return;
    }
    uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v = (v << 8) | data_[i];
    if (v != static_cast<uint64_t>(hash)) foreign_ = true;
    ok_ = !foreign_;
    pos_ = 8;
  }
  /// Every check passed and the walk used every byte.
  bool complete() const { return ok_ && pos_ == size_; }
  /// The fingerprint was another type's.
  bool foreign() const { return foreign_; }

 private:
  int64_t int32() {
    if (!ok_ || size_ - pos_ < 4) {
      ok_ = false;
      return 0;
    }
    const uint32_t v = (uint32_t{data_[pos_]} << 24) | (uint32_t{data_[pos_ + 1]} << 16) |
                       (uint32_t{data_[pos_ + 2]} << 8) | uint32_t{data_[pos_ + 3]};
    pos_ += 4;
    return static_cast<int32_t>(v);
  }

  const uint8_t* data_;
  int64_t size_;
  int64_t pos_ = 0;
  bool ok_ = true;
  bool foreign_ = false;
};

/// The layout of one message type after its fingerprint; specialised for every type on
/// the bus (a type without one does not compile with Bus::subscribe_msg).
template <typename Msg>
struct WireLayout;

template <>
struct WireLayout<hrc::access_event_t> {
  // utime, skt, kind, duration_s, position[3], mahalanobis
  static void walk(WireWalk& w) { w.fixed(8 + 4 + 1 + 8 + 3 * 8 + 8); }
};

template <>
struct WireLayout<hrc::cell_state_t> {
  // utime, 7 int32 counts, achievement_rate, finished
  static void walk(WireWalk& w) { w.fixed(8 + 7 * 4 + 8 + 1); }
};

template <>
struct WireLayout<hrc::feedback_t> {
  // utime, decision_id, robot_task, correct_task, revision
  static void walk(WireWalk& w) { w.fixed(8 + 8 + 4 + 4 + 1); }
};

template <>
struct WireLayout<hrc::robot_cmd_t> {
  // utime, decision_id, task, run_id
  static void walk(WireWalk& w) { w.fixed(8 + 8 + 4 + 8); }
};

template <>
struct WireLayout<hrc::robot_state_t> {
  static void walk(WireWalk& w) {
    w.fixed(8);                      // utime
    const int64_t n = w.count();     // num_joints
    for (int i = 0; i < 3; ++i) w.array(n, 8);  // q, qd, tau
    // y[3], y_ref[3], wrench[3], task, motion, holding, speed_scale, separation_m
    w.fixed(9 * 8 + 4 + 4 + 1 + 8 + 8);
  }
};

template <>
struct WireLayout<hrc::selection_decision_t> {
  static void walk(WireWalk& w) {
    // utime, decision_id, mode, task, current_skt, estimated_next_skt, human_error, asking
    w.fixed(8 + 8 + 1 + 4 + 4 + 4 + 1 + 1);
    const int64_t n = w.count();  // num_tasks
    w.array(n, 1);                // executable
    w.array(n, 8);                // priority
    w.string();                   // reason
  }
};

template <>
struct WireLayout<hrc::sim_clock_t> {
  static void walk(WireWalk& w) {
    w.fixed(8 + 8 + 8 + 1);  // utime, step, run_id, phase
    w.string();              // component
  }
};

template <>
struct WireLayout<hrc::skeleton_t> {
  static void walk(WireWalk& w) {
    w.fixed(8 + 8 + 4);           // utime, frame, person_id
    const int64_t n = w.count();  // num_joints
    w.array(n, 3 * 8);            // position[n][3]
    w.array(n, 4);                // confidence
  }
};

template <>
struct WireLayout<hrc::task_estimate_t> {
  static void walk(WireWalk& w) {
    // utime, current_skt, previous_skt, work_time_class, elapsed_s,
    // expected_work_time_s, human_error, estimated_next_skt
    w.fixed(8 + 4 + 4 + 4 + 8 + 8 + 1 + 4);
    const int64_t n = w.count();  // num_skts
    w.array(n, 8);                // next_skt_prob
    w.array(n, 8);                // completed_accesses
  }
};

/// Why guarded_decode() refused a message.
enum class DecodeStatus {
  kOk,
  kForeign,        ///< another type's fingerprint
  kMalformed,      ///< too short, a count or length does not fit, or bytes left over
  kDecoderFailed,  ///< the generated decoder refused or threw (after the walk passed)
};

/// A few words for @p s, for messages.
inline const char* describe(DecodeStatus s) {
  switch (s) {
    case DecodeStatus::kOk: return "decoded";
    case DecodeStatus::kForeign: return "another type's fingerprint";
    case DecodeStatus::kMalformed: return "counts or lengths do not fit the payload";
    case DecodeStatus::kDecoderFailed: return "the generated decoder refused it";
  }
  return "?";
}

/// Whether @p size bytes at @p data are exactly one encoding of Msg. Allocates nothing.
template <typename Msg>
DecodeStatus check_wire(const void* data, int size) {
  if (size < 0 || (size > 0 && data == nullptr)) return DecodeStatus::kMalformed;
  WireWalk w(static_cast<const uint8_t*>(data), size);
  w.fingerprint(Msg::getHash());
  if (w.foreign()) return DecodeStatus::kForeign;
  WireLayout<Msg>::walk(w);
  return w.complete() ? DecodeStatus::kOk : DecodeStatus::kMalformed;
}

/// Decodes @p size bytes at @p data into @p msg once check_wire() passed; a generated
/// decoder's exception is caught and reported, never thrown. On failure @p msg is
/// unspecified.
template <typename Msg>
DecodeStatus guarded_decode(const void* data, int size, Msg& msg) {
  const DecodeStatus s = check_wire<Msg>(data, size);
  if (s != DecodeStatus::kOk) return s;
  try {
    return msg.decode(data, 0, size) == size ? DecodeStatus::kOk : DecodeStatus::kDecoderFailed;
  } catch (const std::exception&) {
    return DecodeStatus::kDecoderFailed;
  }
}

}  // namespace hrc::bus
