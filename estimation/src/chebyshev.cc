#include "ratebench/estimation/chebyshev.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numbers>

namespace ratebench::estimation {

bool ChebyshevOptions::IsValid(std::string* why) const {
  if (order < 1 || order > 20) {
    if (why) *why = "Chebyshev filter order must be 1..20";
    return false;
  }
  if (!(stopband_db > 0.0)) {
    if (why) *why = "stopband attenuation must be positive (dB)";
    return false;
  }
  if (!(sample_hz > 0.0 && stopband_hz > 0.0 && stopband_hz < 0.5 * sample_hz)) {
    if (why) *why = "stopband frequency must lie between 0 and half the sample rate";
    return false;
  }
  return true;
}

SosFilter SosFilter::chebyshev2(const ChebyshevOptions& o) {
  assert(o.IsValid(nullptr));
  using C = std::complex<double>;
  const double pi = std::numbers::pi;
  const int n = o.order;
  const double eps = 1.0 / std::sqrt(std::pow(10.0, o.stopband_db / 10.0) - 1.0);
  const double mu = std::asinh(1.0 / eps) / n;
  const double K = 2.0 * o.sample_hz;
  const double omega_s = K * std::tan(pi * o.stopband_hz / o.sample_hz);

  SosFilter f;
  f.sample_hz_ = o.sample_hz;
  for (int k = 1; k <= n / 2; ++k) {
    const double th = (2.0 * k - 1.0) * pi / (2.0 * n);
    const C s1(-std::sinh(mu) * std::sin(th), std::cosh(mu) * std::cos(th));
    const C p = omega_s / s1;
    const double w = omega_s / std::cos(th);  // zero at +-j w
    const double pr = p.real(), p2 = std::norm(p);
    // Bilinear transform of (s^2 + w^2) / (s^2 - 2 Re(p) s + |p|^2).
    const double n0 = K * K + w * w, n1 = 2.0 * (w * w - K * K);
    const double d0 = K * K - 2.0 * pr * K + p2, d1 = 2.0 * (p2 - K * K), d2 = K * K + 2.0 * pr * K + p2;
    const double g = p2 / (w * w);  // unit DC gain
    f.sections_.push_back({g * n0 / d0, g * n1 / d0, g * n0 / d0, d1 / d0, d2 / d0});
  }
  if (n % 2 == 1) {
    // The real pole of the middle k; its zero is at infinity.
    const double p = -omega_s / std::sinh(mu);
    // -p / (s - p)  ->  -p (z + 1) / ((K - p) z - (K + p))
    const double d0 = K - p;
    f.sections_.push_back({-p / d0, -p / d0, 0.0, -(K + p) / d0, 0.0});
  }
  // Poles close to z = 1 (stopband far below the sample rate) cost the DC gain
  // a few 1e-10 of rounding: rescale each section to exactly unit gain.
  for (Biquad& b : f.sections_) {
    const double g = (b.b0 + b.b1 + b.b2) / (1.0 + b.a1 + b.a2);
    b.b0 /= g;
    b.b1 /= g;
    b.b2 /= g;
  }
  return f;
}

std::complex<double> SosFilter::response(double f_hz) const {
  const std::complex<double> z1 = std::polar(1.0, -2.0 * std::numbers::pi * f_hz / sample_hz_);  // z^-1
  std::complex<double> h = 1.0;
  for (const Biquad& s : sections_) {
    h *= (s.b0 + s.b1 * z1 + s.b2 * z1 * z1) / (1.0 + s.a1 * z1 + s.a2 * z1 * z1);
  }
  return h;
}

namespace {

void run(const std::vector<Biquad>& sections, std::vector<double>& y) {
  if (y.empty()) return;
  for (const Biquad& s : sections) {
    // Steady state for a constant input equal to the first sample (unit DC gain).
    const double x0 = y.front();
    double z2 = (s.b2 - s.a2) * x0;
    double z1 = (s.b1 - s.a1) * x0 + z2;
    for (double& v : y) {
      const double x = v;
      const double out = s.b0 * x + z1;
      z1 = s.b1 * x - s.a1 * out + z2;
      z2 = s.b2 * x - s.a2 * out;
      v = out;
    }
  }
}

}  // namespace

std::vector<double> SosFilter::filter(std::span<const double> x) const {
  std::vector<double> y(x.begin(), x.end());
  run(sections_, y);
  return y;
}

std::vector<double> SosFilter::filtfilt(std::span<const double> x) const {
  std::vector<double> y(x.begin(), x.end());
  run(sections_, y);
  std::reverse(y.begin(), y.end());
  run(sections_, y);
  std::reverse(y.begin(), y.end());
  return y;
}

}  // namespace ratebench::estimation
