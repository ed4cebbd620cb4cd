#pragma once
/// @file xoshiro256++, a small fast 64-bit random engine for the Q-learning step.
/// Reference: D. Blackman, S. Vigna, "Scrambled linear pseudorandom number generators",
/// ACM Trans. Math. Softw. 47(4), 2021; code https://prng.di.unimi.it/xoshiro256plusplus.c
/// (public domain). The state is seeded from one 64-bit seed by splitmix64, as the
/// reference recommends (https://prng.di.unimi.it/splitmix64.c).

#include <cstdint>
#include <limits>

namespace hrc::learning {

/// A UniformRandomBitGenerator (usable with <random> distributions) of 64-bit outputs.
class Xoshiro256pp {
 public:
  using result_type = uint64_t;

  explicit Xoshiro256pp(uint64_t seed) {
    for (uint64_t& word : s_) {  // splitmix64: never the all-zero state
      seed += 0x9e3779b97f4a7c15ULL;
      uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
      word = z ^ (z >> 31);
    }
  }

  static constexpr result_type min() { return 0; }
  static constexpr result_type max() { return std::numeric_limits<result_type>::max(); }

  result_type operator()() {
    const uint64_t result = rotl(s_[0] + s_[3], 23) + s_[0];
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

 private:
  static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
};

}  // namespace hrc::learning
