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

/// The layers of the ziggurat for standard normal draws (Marsaglia and Tsang 2000, 256 layers of
/// equal area under f(x) = exp(-x^2/2)): x[0] = v / f(r) is the width of the base layer (the
/// rectangle under f(r) and the tail beyond r), x[1] = r, x[i+1] = f^-1(f(x[i]) + v / x[i]),
/// x[256] = 0; fx[i] = f(x[i]). Built once (docs/method.md s.14, random draws).
struct ZigguratTable {
  static constexpr int kLayers = 256;
  static constexpr double kR = 3.6541528853610088;   ///< where the tail starts
  double x[kLayers + 1];
  double fx[kLayers + 1];
  double v;                                           ///< the area of each layer
  ZigguratTable() {
    const double r = kR;
    const double fr = std::exp(-0.5 * r * r);
    // The base layer: the rectangle r f(r) and the tail's area sqrt(pi/2) erfc(r / sqrt 2).
    v = r * fr + 1.2533141373155002512 /* sqrt(pi / 2) */ * std::erfc(r / std::sqrt(2.0));
    x[0] = v / fr;
    x[1] = r;
    for (int i = 1; i < kLayers - 1; ++i) x[i + 1] = std::sqrt(-2.0 * std::log(v / x[i] + std::exp(-0.5 * x[i] * x[i])));
    x[kLayers] = 0.0;
    for (int i = 0; i <= kLayers; ++i) fx[i] = std::exp(-0.5 * x[i] * x[i]);
  }
};

/// The one table of the process (built on first use, thread-safe).
inline const ZigguratTable& ziggurat_table() {
  static const ZigguratTable table;
  return table;
}

/// xoshiro256++ (Blackman, Vigna) with a ziggurat for normal draws, the same numbers wherever
/// the platform's exp, log and sqrt agree. Seeded from (seed, stream): one stream per run.
class Rng {
 public:
  Rng(std::uint64_t seed, std::uint64_t stream) { reseed(seed, stream); }
  void reseed(std::uint64_t seed, std::uint64_t stream) {
    std::uint64_t k = splitmix64(seed) ^ splitmix64(stream + 0x632BE59BD9B4E019ull);
    for (auto& s : s_) s = k = splitmix64(k);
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
  /// A standard normal draw: one 64-bit word in all but about 1 % of the draws (a layer
  /// index from the low 8 bits, the sign from bit 8, the abscissa from the top 53 bits).
  double normal() {
    const ZigguratTable& z = *zig_;
    for (;;) {
      const std::uint64_t bits = next();
      const int i = static_cast<int>(bits & 0xFF);
      const double sign = (bits & 0x100) ? -1.0 : 1.0;
      const double x = static_cast<double>(bits >> 11) * 0x1.0p-53 * z.x[i];
      if (x < z.x[i + 1]) return sign * x;   // inside the part of the layer under the curve
      if (i == 0) {
        // The tail beyond r (Marsaglia 1964): r + a with a ~ Exp(r), accepted with e^{-a^2/2}.
        double a, b;
        do {
          a = -std::log1p(-uniform()) / ZigguratTable::kR;
          b = -std::log1p(-uniform());
        } while (2 * b < a * a);
        return sign * (ZigguratTable::kR + a);
      }
      // The wedge between the curve and the layer's rectangle.
      const double y = z.fx[i] + uniform() * (z.fx[i + 1] - z.fx[i]);
      if (y < std::exp(-0.5 * x * x)) return sign * x;
    }
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4];
  const ZigguratTable* zig_ = &ziggurat_table();
};

}  // namespace vsplan
