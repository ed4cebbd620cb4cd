// decode_fuzz: hostile variants of every bus message type through the guarded decoders
// (bus/guarded_decode.h), for scripts/fuzz_decoders.sh under AddressSanitizer and
// UndefinedBehaviorSanitizer. Prints one line per type; exits 1 if any check failed.
//
//   decode_fuzz [N per type, default 100000] [seed, default 1]
#include <cstdio>
#include <cstdlib>
#include <string>

#include "support/counting_new.h"
#include "support/hostile_messages.h"

namespace {

using hrc::testing::FuzzCounts;
using hrc::testing::RandomMessages;

template <typename Msg>
bool run(int64_t n, uint64_t seed) {
  RandomMessages gen(seed);
  const FuzzCounts c = hrc::testing::fuzz_type<Msg>(gen, n);
  const int64_t bad = c.bad_valid_refused + c.bad_allocated + c.bad_not_round_trip;
  std::printf("%-22s %9lld hostile: %8lld accepted %8lld foreign %8lld malformed %5lld "
              "decoder-refused | %lld failed checks (valid refused %lld, refused but "
              "allocated %lld, not round-trip %lld)\n",
              Msg::getTypeName(), static_cast<long long>(c.messages),
              static_cast<long long>(c.accepted), static_cast<long long>(c.foreign),
              static_cast<long long>(c.malformed), static_cast<long long>(c.decoder_failed),
              static_cast<long long>(bad), static_cast<long long>(c.bad_valid_refused),
              static_cast<long long>(c.bad_allocated),
              static_cast<long long>(c.bad_not_round_trip));
  return bad == 0 && c.decoder_failed == 0;
}

}  // namespace

int main(int argc, char** argv) {
  const int64_t n = argc > 1 ? std::stoll(argv[1]) : 100000;
  const uint64_t seed = argc > 2 ? std::stoull(argv[2]) : 1;
  if (n <= 0) {
    std::fprintf(stderr, "decode_fuzz: N must be positive\n");
    return 2;
  }
  bool ok = true;
  ok &= run<hrc::access_event_t>(n, seed);
  ok &= run<hrc::cell_state_t>(n, seed + 1);
  ok &= run<hrc::feedback_t>(n, seed + 2);
  ok &= run<hrc::robot_cmd_t>(n, seed + 3);
  ok &= run<hrc::robot_state_t>(n, seed + 4);
  ok &= run<hrc::selection_decision_t>(n, seed + 5);
  ok &= run<hrc::sim_clock_t>(n, seed + 6);
  ok &= run<hrc::skeleton_t>(n, seed + 7);
  ok &= run<hrc::task_estimate_t>(n, seed + 8);
  std::printf("%s\n", ok ? "decode_fuzz: every check passed" : "decode_fuzz: FAILED");
  return ok ? 0 : 1;
}
