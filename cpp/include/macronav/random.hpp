/// @file random.hpp
/// @brief A portable random stream, identical on every platform and compiler (unlike `std::` distributions).
#pragma once

#include <cmath>
#include <cstdint>

namespace macronav {

/// SplitMix64 (Steele, Lea & Flood 2014): tiny, fast, and defined bit for bit, so that a seed gives the
/// same stream everywhere. Integer draws use rejection, so they carry no modulo bias.
class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) noexcept : state_(seed) {}
  /// Next 64 random bits.
  std::uint64_t next() noexcept {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  /// Uniform integer in `[0, n)` for `n >= 1` (rejection of the incomplete top range).
  std::uint64_t below(std::uint64_t n) noexcept {
    const std::uint64_t limit = (~std::uint64_t{0}) - (~std::uint64_t{0}) % n;  // a multiple of n
    std::uint64_t x;
    do x = next();
    while (x >= limit);
    return x % n;
  }
  /// Uniform double in `[0, 1)` from the top 53 bits.
  double uniform() noexcept { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// Standard normal draw by Box-Muller on exactly two uniform draws (the second variate is not kept, so each
  /// call consumes a fixed amount of the stream). Equal across platforms up to libm rounding of log and cos.
  double normal() noexcept {
    const double u1 = 1.0 - uniform();  // in (0, 1], so log is finite
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  std::uint64_t state_;
};

}  // namespace macronav
