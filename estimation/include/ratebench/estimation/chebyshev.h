#pragma once
// Chebyshev type II low-pass filter as second-order sections (the paper's
// 6-pole filter is 3 biquads). Designed from the analog prototype: for order
// n and stopband attenuation As (dB), eps = 1 / sqrt(10^(As/10) - 1),
// mu = asinh(1/eps) / n, and with theta_k = (2k - 1) pi / (2n)
//   Chebyshev I poles  s_k = -sinh(mu) sin(theta_k) + j cosh(mu) cos(theta_k)
//   type II poles      p_k = Omega_s / s_k
//   type II zeros      z_k = j Omega_s / cos(theta_k)   (none for the middle
//                                                        k of odd n)
// where Omega_s = 2 fs tan(pi f_stop / fs) pre-warps the stopband edge, then
// the bilinear transform s = 2 fs (z - 1)/(z + 1) maps each pair into one
// biquad with unit gain at DC. The design frequency is the STOPBAND edge (where
// the attenuation first reaches As), not a -3 dB point.
//
// Filtering: causal (direct form II transposed, state started at the steady
// state of the first sample so a constant input passes without a transient)
// and zero-phase (forward then backward, the same start on each pass).

#include <array>
#include <complex>
#include <span>
#include <string>
#include <vector>

namespace ratebench::estimation {

struct Biquad {
  // y = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2) x
  double b0 = 1, b1 = 0, b2 = 0, a1 = 0, a2 = 0;
};

struct ChebyshevOptions {
  int order = 6;
  double stopband_db = 40.0;
  double stopband_hz = 1.0;
  double sample_hz = 100.0;
  bool IsValid(std::string* why) const;
};

class SosFilter {
 public:
  // Designs the filter; options must be valid (check IsValid first).
  static SosFilter chebyshev2(const ChebyshevOptions& options);

  const std::vector<Biquad>& sections() const { return sections_; }
  // Frequency response at f_hz.
  std::complex<double> response(double f_hz) const;
  std::vector<double> filter(std::span<const double> x) const;
  std::vector<double> filtfilt(std::span<const double> x) const;

 private:
  std::vector<Biquad> sections_;
  double sample_hz_ = 1.0;
};

}  // namespace ratebench::estimation
