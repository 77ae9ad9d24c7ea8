// Deterministic randomness. Every random draw in AffordBench comes from a seed derived from
// (scenario seed, object, affordance, pose index, ...), so results do not depend on thread
// count or scheduling. The generator and distributions are our own (not <random>'s
// distributions, whose output is implementation-defined) so that a seed means the same
// numbers with any standard library.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <string_view>

namespace affordbench {

// 64-bit FNV-1a of a string; stable across platforms.
uint64_t HashString(std::string_view text);

// SplitMix64 finaliser: a bijective mix of 64 bits.
uint64_t Mix64(uint64_t x);

// Derives a child seed from a base seed and a path of keys (indices or HashString values).
uint64_t DeriveSeed(uint64_t base, std::initializer_list<uint64_t> keys);

// xoshiro256** seeded through SplitMix64.
class Rng {
 public:
  explicit Rng(uint64_t seed);
  uint64_t NextU64();
  double Uniform();                      // [0, 1)
  double Uniform(double lo, double hi);  // [lo, hi)
  uint64_t UniformInt(uint64_t n);       // [0, n), n > 0, unbiased
  double Normal();                       // N(0, 1), Box-Muller (cached pair)

 private:
  uint64_t s_[4];
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace affordbench
