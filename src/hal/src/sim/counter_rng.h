#pragma once
// Counter-based random numbers: every draw is a pure function of (seed, stream, counters),
// so a frame or force sample gets the same noise whatever was computed before it.

#include <cmath>
#include <cstdint>

namespace palpation::hal::sim {

// SplitMix64 finaliser: a good 64-bit mixing function.
inline std::uint64_t mix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

inline std::uint64_t hash_key(std::uint64_t seed, std::uint64_t stream, std::uint64_t a = 0, std::uint64_t b = 0) {
  return mix64(mix64(mix64(seed ^ mix64(stream)) ^ a) + b);
}

// Uniform in [0, 1) from a key.
inline double uniform01(std::uint64_t key) { return static_cast<double>(mix64(key) >> 11) * 0x1.0p-53; }

// Standard normal from a key (Box-Muller on two derived uniforms).
inline double standard_normal(std::uint64_t key) {
  const double u1 = 1.0 - uniform01(key ^ 0x5851F42D4C957F2Dull);  // (0, 1]
  const double u2 = uniform01(key + 0x14057B7EF767814Full);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

// Sequential draws from one key (for scene set-up, where order is fixed by the code).
class KeyedSequence {
 public:
  explicit KeyedSequence(std::uint64_t key) : key_(key) {}
  double uniform() { return uniform01(hash_key(key_, ++n_)); }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  double normal() { return standard_normal(hash_key(key_, ++n_)); }
  std::uint64_t next_key() { return hash_key(key_, ++n_, 0xABCDu); }

 private:
  std::uint64_t key_;
  std::uint64_t n_ = 0;
};

// Streams: one per use, so adding a use never shifts another's numbers.
enum class RngStream : std::uint64_t {
  PhantomTexture = 1,
  Inclusion = 2,
  PressScript = 3,
  ImageNoise = 4,
  ForceNoise = 5,
  LungTexture = 6,
  LungMotion = 7,
  Landmarks = 8,
  StageTexture = 9,
  Drift = 10,
  PressVariability = 11,
};

inline std::uint64_t stream_key(std::uint64_t seed, RngStream s) { return hash_key(seed, static_cast<std::uint64_t>(s)); }

}  // namespace palpation::hal::sim
