// Chebyshev II low-pass: the designed response is what the definition says.

#include <gtest/gtest.h>

#include <cmath>

#include "ratebench/estimation/chebyshev.h"

namespace ratebench::estimation {
namespace {

TEST(Chebyshev2, SixPolesAreThreeBiquads) {
  const auto f = SosFilter::chebyshev2({6, 40.0, 1.0, 100.0});
  EXPECT_EQ(f.sections().size(), 3u);
  EXPECT_EQ(SosFilter::chebyshev2({5, 40.0, 1.0, 100.0}).sections().size(), 3u);
}

class Chebyshev2Response : public ::testing::TestWithParam<ChebyshevOptions> {};

TEST_P(Chebyshev2Response, MatchesTheDefinition) {
  const ChebyshevOptions o = GetParam();
  ASSERT_TRUE(o.IsValid(nullptr));
  const auto f = SosFilter::chebyshev2(o);
  const double floor = std::pow(10.0, -o.stopband_db / 20.0);
  EXPECT_NEAR(std::abs(f.response(0.0)), 1.0, 1e-8);
  // The stopband edge is where the attenuation first reaches As.
  EXPECT_NEAR(std::abs(f.response(o.stopband_hz)) / floor, 1.0, 1e-6);
  // Equiripple stopband: never above the floor beyond the edge.
  for (double fr = o.stopband_hz; fr < 0.5 * o.sample_hz; fr += 0.001 * o.sample_hz) {
    EXPECT_LE(std::abs(f.response(fr)), floor * (1.0 + 1e-6)) << fr;
  }
  // Monotone passband, no ripple (type II).
  double prev = 1.0 + 1e-8;
  for (double fr = 0.0; fr < 0.5 * o.stopband_hz; fr += 0.001 * o.stopband_hz) {
    const double m = std::abs(f.response(fr));
    EXPECT_LE(m, prev + 1e-8) << fr;  // rounding of poles near z = 1
    prev = m;
  }
  // Stable: every pole inside the unit circle.
  for (const Biquad& s : f.sections()) {
    EXPECT_LT(std::abs(s.a2), 1.0);
    EXPECT_LT(std::abs(s.a1), 1.0 + s.a2);
  }
}

INSTANTIATE_TEST_SUITE_P(Designs, Chebyshev2Response,
                         ::testing::Values(ChebyshevOptions{6, 40.0, 1.0, 100.0},
                                           ChebyshevOptions{6, 60.0, 0.05, 400.0},
                                           ChebyshevOptions{5, 30.0, 10.0, 200.0}, ChebyshevOptions{2, 20.0, 2.0, 50.0},
                                           ChebyshevOptions{1, 20.0, 2.0, 50.0}),
                         [](const ::testing::TestParamInfo<ChebyshevOptions>& p) {
                           return "order" + std::to_string(p.param.order) + "_" +
                                  std::to_string(static_cast<int>(p.param.stopband_db)) + "dB_" +
                                  std::to_string(static_cast<int>(1000 * p.param.stopband_hz)) + "mHz";
                         });

TEST(Chebyshev2, ConstantInputPassesWithoutTransient) {
  const auto f = SosFilter::chebyshev2({6, 40.0, 0.5, 100.0});
  const std::vector<double> x(1000, -9.81);
  for (double v : f.filter(x)) EXPECT_NEAR(v, -9.81, 1e-9);
  for (double v : f.filtfilt(x)) EXPECT_NEAR(v, -9.81, 1e-9);
}

TEST(Chebyshev2, ZeroPhaseHasNoLagAndRemovesHighFrequencies) {
  const double fs = 100.0;
  const auto f = SosFilter::chebyshev2({6, 50.0, 5.0, fs});
  std::vector<double> x(4000);
  for (size_t i = 0; i < x.size(); ++i) {
    const double t = static_cast<double>(i) / fs;
    x[i] = std::sin(2 * M_PI * 0.2 * t) + 0.5 * std::sin(2 * M_PI * 20.0 * t);
  }
  const auto y = f.filtfilt(x);
  const auto yc = f.filter(x);
  const double gain = std::abs(f.response(0.2));
  double err = 0, err_causal = 0;
  for (size_t i = 500; i < 3500; ++i) {
    const double t = static_cast<double>(i) / fs;
    err = std::max(err, std::abs(y[i] - gain * gain * std::sin(2 * M_PI * 0.2 * t)));
    err_causal = std::max(err_causal, std::abs(yc[i] - gain * std::sin(2 * M_PI * 0.2 * t)));
  }
  EXPECT_LT(err, 2e-3);         // 20 Hz gone (<= -50 dB twice), no phase lag
  EXPECT_GT(err_causal, 1e-2);  // the causal filter lags
}

TEST(Chebyshev2, RejectsBadDesigns) {
  std::string why;
  EXPECT_FALSE((ChebyshevOptions{0, 40.0, 1.0, 100.0}).IsValid(&why));
  EXPECT_FALSE((ChebyshevOptions{6, 40.0, 60.0, 100.0}).IsValid(&why));
  EXPECT_NE(why.find("half the sample rate"), std::string::npos);
  EXPECT_FALSE((ChebyshevOptions{6, -3.0, 1.0, 100.0}).IsValid(&why));
}

}  // namespace
}  // namespace ratebench::estimation
