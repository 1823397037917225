// Explicit, portable randomness. Every random draw in safed takes an Rng passed in, seeded by
// the caller and recorded in every output (Drake systems/analysis/monte_carlo.h).
//
// std::mt19937_64 is fully specified by the C++ standard, but std::uniform_real_distribution
// is not (libstdc++ and libc++ differ), so the variates are computed here from the raw 64-bit
// words: the same seed gives the same numbers, bit for bit, with any conforming compiler.
#pragma once

#include <cstdint>
#include <random>

namespace safed {

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}

  // Uniform on [0, 1): the top 53 bits of one 64-bit word, times 2^-53.
  double Uniform01() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }

  // Uniform on [lo, hi). Requires lo <= hi.
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform01(); }

  // Uniform integer in [0, n) by rejection (no modulo bias). Requires n > 0.
  std::uint64_t UniformIndex(std::uint64_t n) {
    const std::uint64_t limit = UINT64_MAX - UINT64_MAX % n;
    std::uint64_t r;
    do {
      r = engine_();
    } while (r >= limit);
    return r % n;
  }

  std::uint64_t NextWord() { return engine_(); }

 private:
  std::mt19937_64 engine_;
};

// A seed for the `index`-th draw of stream `stream` under a run's `seed` (SplitMix64 finaliser
// over the three words): parallel work seeds one Rng per item with it, so results do not
// depend on how items are split across threads.
inline std::uint64_t StreamSeed(std::uint64_t seed, std::uint64_t stream, std::uint64_t index) {
  auto mix = [](std::uint64_t z) {
    z += 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  };
  return mix(mix(mix(seed) ^ stream) ^ index);
}

}  // namespace safed
