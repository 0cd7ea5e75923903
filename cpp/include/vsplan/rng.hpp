// The random streams of the engine: one fully specified generator (std::normal_distribution
// is implementation-defined), seeded from (seed, stream) so that each Monte Carlo run has its
// own stream and a run's numbers do not depend on the thread that runs it.
#pragma once

#include <cmath>
#include <cstdint>

namespace vsplan {

/// splitmix64 finaliser: a bijective 64-bit mix (Steele, Lea, Flood 2014).
inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

/// xoshiro256++ (Blackman, Vigna) with Marsaglia's polar method for normal draws, the same
/// numbers on every platform. Seeded from (seed, stream): one stream per run.
class Rng {
 public:
  Rng(std::uint64_t seed, std::uint64_t stream) { reseed(seed, stream); }
  void reseed(std::uint64_t seed, std::uint64_t stream) {
    std::uint64_t k = splitmix64(seed) ^ splitmix64(stream + 0x632BE59BD9B4E019ull);
    for (auto& s : s_) s = k = splitmix64(k);
    has_spare_ = false;
    spare_ = 0;
  }
  std::uint64_t next() {
    const std::uint64_t r = rotl(s_[0] + s_[3], 23) + s_[0];
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return r;
  }
  /// Uniform on (-1, 1), 53 bits.
  double symmetric_uniform() { return static_cast<double>(static_cast<std::int64_t>(next()) >> 10) * 0x1.0p-53; }
  /// Uniform on [0, 1), 53 bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// A standard normal draw.
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u, v, s;
    do {
      u = symmetric_uniform();
      v = symmetric_uniform();
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * f;
    has_spare_ = true;
    return u * f;
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4];
  double spare_ = 0;
  bool has_spare_ = false;
};

}  // namespace vsplan
