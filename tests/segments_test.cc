// Label segmentation and the rate test's line fit: one implementation each,
// used by the runner, the CLI and the report.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "ratebench/estimation/rate_test.h"
#include "ratebench/estimation/segments.h"

namespace ratebench::estimation {
namespace {

TEST(Segments, LabelRunsCoverTheRangeInOrder) {
  const std::vector<int32_t> ids{-1, -1, 0, 0, 0, -1, 1, 1, 0};
  const std::vector<LabelRun> runs = label_runs(ids);
  ASSERT_EQ(runs.size(), 5u);
  EXPECT_EQ(runs[0].begin, 0u);
  EXPECT_EQ(runs[0].end, 2u);
  EXPECT_EQ(runs[0].id, -1);
  EXPECT_EQ(runs[1].begin, 2u);
  EXPECT_EQ(runs[1].end, 5u);
  EXPECT_EQ(runs[1].id, 0);
  EXPECT_EQ(runs[3].begin, 6u);
  EXPECT_EQ(runs[3].end, 8u);
  EXPECT_EQ(runs[3].id, 1);
  EXPECT_EQ(runs[4].begin, 8u);
  EXPECT_EQ(runs[4].end, 9u);
  EXPECT_EQ(runs[4].id, 0);
  // A sub-range starts and ends runs at its own bounds.
  const std::vector<LabelRun> part = label_runs(ids, 3, 7);
  ASSERT_EQ(part.size(), 3u);
  EXPECT_EQ(part[0].begin, 3u);
  EXPECT_EQ(part[0].end, 5u);
  EXPECT_EQ(part[2].begin, 6u);
  EXPECT_EQ(part[2].end, 7u);
  EXPECT_TRUE(label_runs(std::vector<int32_t>{}).empty());
}

TEST(Segments, PositionSegmentsParseEveryLabelledRunAndNameTheFirstBadOne) {
  const std::vector<std::string> names{"+z", "rot:z:90", "-x@90", "rate:10"};
  const std::vector<int32_t> good{0, 0, -1, 1, 1, 1, -1, 2, 2};
  const PositionSegments s = position_segments(good, names);
  ASSERT_FALSE(s.bad);
  ASSERT_EQ(s.segments.size(), 3u);
  EXPECT_EQ(s.segments[0].kind, PositionSegment::Kind::kStatic);
  EXPECT_EQ(s.segments[0].begin, 0u);
  EXPECT_EQ(s.segments[0].end, 2u);
  EXPECT_EQ(s.segments[1].kind, PositionSegment::Kind::kTurn);
  EXPECT_NEAR(s.segments[1].turn_rad, M_PI / 2, 1e-12);
  EXPECT_EQ(s.segments[2].begin, 7u);
  EXPECT_EQ(s.segments[2].end, 9u);
  EXPECT_DOUBLE_EQ(s.segments[2].table_deg, 90.0);

  const std::vector<int32_t> bad{0, 0, -1, 3, 3, 2};
  const PositionSegments b = position_segments(bad, names);
  ASSERT_TRUE(b.bad);
  EXPECT_EQ(b.bad->begin, 3u);
  EXPECT_EQ(b.bad->id, 3);
  EXPECT_EQ(b.segments.size(), 1u);
}

TEST(RateTest, LabelsParseAsDegreesPerSecond) {
  EXPECT_EQ(parse_rate_label_degps("rate:10"), 10.0);
  EXPECT_EQ(parse_rate_label_degps("rate:-2.5"), -2.5);
  EXPECT_EQ(parse_rate_label_degps("rate:+30"), 30.0);
  EXPECT_FALSE(parse_rate_label_degps("rate:"));
  EXPECT_FALSE(parse_rate_label_degps("rate:10x"));
  EXPECT_FALSE(parse_rate_label_degps("+z"));
}

// Truth written out here: measured = (1 + k) commanded + b + white noise of a
// known sigma per point. The fit's stated 1-sigma of k and b must cover the
// truth at 68 % (Monte Carlo, a binomial band of 4 sigma).
TEST(RateTest, TheScaleFactorAndBiasSigmasCoverTheTruth) {
  std::mt19937_64 rng(20261217);
  std::normal_distribution<double> n01(0.0, 1.0);
  const double k = 90e-6, b = 1e-5;
  const std::vector<double> rates_degps{-100, -30, -10, 10, 30, 100};
  const int trials = 1000;
  int cover_k = 0, cover_b = 0;
  for (int t = 0; t < trials; ++t) {
    std::vector<RatePoint> pts;
    for (double r : rates_degps) {
      const double w = r * M_PI / 180.0, sigma = 2e-6 * (1.0 + std::abs(r) / 50.0);
      RatePoint pt{w, (1.0 + k) * w + b + sigma * n01(rng), sigma};
      pt.earth_radps = 0.0;  // no earth rate in this truth: the intercept is the bias
      pts.push_back(pt);
    }
    Result<RateScaleFit> f = fit_rate_scale(pts);
    ASSERT_TRUE(f) << f.error().message;
    ASSERT_GT(f->sigma_scale_factor, 0.0);
    cover_k += std::abs(f->scale_factor - k) <= f->sigma_scale_factor;
    cover_b += std::abs(f->bias_radps - b) <= f->sigma_bias_radps;
  }
  // The sigmas propagate the stated ones through the fit, uninflated (the
  // scatter beyond them is the nonlinearity): a Gaussian's 68.3 %.
  const double p = 0.683, band = 4.0 * std::sqrt(p * (1.0 - p) / trials);
  EXPECT_NEAR(cover_k / double(trials), p, band);
  EXPECT_NEAR(cover_b / double(trials), p, band);
}

TEST(RateTest, TwoPointsWithoutSigmasLeaveTheSigmaUndetermined) {
  const std::vector<RatePoint> pts{{0.1, 0.1001, 0.0}, {0.2, 0.2002, 0.0}};
  Result<RateScaleFit> f = fit_rate_scale(pts);
  ASSERT_TRUE(f);
  EXPECT_NEAR(f->scale_factor, 1e-3, 1e-12);
  EXPECT_TRUE(std::isnan(f->sigma_scale_factor));  // not 0: two points say nothing of the scatter
  const std::vector<RatePoint> one_rate{{0.1, 0.1001, 1e-6}, {0.1, 0.1002, 1e-6}};
  EXPECT_FALSE(fit_rate_scale(one_rate));
}

}  // namespace
}  // namespace ratebench::estimation
