// Repeatability reports: trial means equal the raw data's, the turn-on
// standard deviation follows the simulated turn-on biases, the JSON keys of
// the contract are there, and bad requests say what is missing.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "ratebench/core/units.h"
#include "ratebench/drivers_sim/truth.h"
#include "ratebench/procedures/repeatability.h"
#include "ratebench/testutil/sim_trials.h"
#include "ratebench/testutil/testutil.h"

namespace ratebench::procedures {
namespace {

using ::testing::HasSubstr;

TEST(Repeatability, TrialsFromTheSimulatedLabAreLeftOutUnlessAskedFor) {
  testutil::TempDir dir;
  auto store = db::Store::open(dir.file("r.sqlite"));
  ASSERT_TRUE(store);
  testutil::SimTrialsOptions so;
  so.serial = "SN1";
  so.trials = 3;
  so.seconds = 60.0;
  ASSERT_TRUE(testutil::add_simulated_trials(*store, so));
  so.trials = 4;
  so.seed = 7;
  so.mark_simulated = true;
  ASSERT_TRUE(testutil::add_simulated_trials(*store, so));
  RepeatabilityOptions o;
  o.imu_serial = "SN1";
  o.convergence = false;
  auto r = build_repeatability(*store, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->trials.size(), 3u);
  EXPECT_EQ(r->simulated_left_out, 4);
  ASSERT_FALSE(r->notes.empty());
  EXPECT_THAT(r->notes, ::testing::Contains(HasSubstr("4 trial(s) recorded on the simulated lab left out")));
  EXPECT_EQ(nlohmann::json::parse(render_json(*r))["simulated_left_out"], 4);
  o.include_simulated = true;
  r = build_repeatability(*store, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->trials.size(), 7u);
  EXPECT_EQ(r->simulated_left_out, 0);
}

TEST(Repeatability, TrialMeansAreTheRawMeansAndTurnOnStdFollowsTheTruth) {
  testutil::TempDir dir;
  auto store = db::Store::open(dir.file("r.sqlite"));
  ASSERT_TRUE(store);
  testutil::SimTrialsOptions so;
  so.serial = "SN1";
  so.trials = 12;
  so.seconds = 200.0;
  so.rate_hz = 20.0;
  auto truth = testutil::add_simulated_trials(*store, so);
  ASSERT_TRUE(truth) << truth.error().message;
  RepeatabilityOptions o;
  o.imu_serial = "SN1";
  o.convergence = false;
  auto r = build_repeatability(*store, o);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->trials.size(), 12u);
  ASSERT_EQ(r->channels.size(), 6u);
  // Exact against the raw samples (skip 0).
  for (size_t i = 0; i < r->trials.size(); ++i) {
    auto lg = store->read_trial(r->trials[i].id);
    ASSERT_TRUE(lg);
    double m = 0;
    for (double v : lg->data[log::Column::gy]) m += v;
    m /= static_cast<double>(lg->data.rows());
    EXPECT_NEAR(r->channels[1].trial_means[i], m, 1e-15) << i;
  }
  // Trial-to-trial differences of the means are those of the true turn-on
  // biases, up to the mean noise of each trial (N / sqrt(T) = 0.21 deg/h for
  // 0.05 deg/rt-h over 200 s, plus 0.05 deg/h of drift); and the truth's
  // spread lies inside the reported 95 % interval.
  const double noise = units::degph_to_radps(std::hypot(0.05 / std::sqrt(200.0 / 3600.0), 0.05));
  for (int k = 0; k < 3; ++k) {
    const auto& c = r->channels[static_cast<size_t>(k)];
    for (size_t i = 1; i < truth->size(); ++i) {
      EXPECT_NEAR(c.trial_means[i] - c.trial_means[0], (*truth)[i][k] - (*truth)[0][k], 4 * std::sqrt(2.0) * noise)
          << k << " " << i;
    }
    double mean = 0, sd = 0;
    for (const auto& b : *truth) mean += b[k];
    mean /= static_cast<double>(truth->size());
    for (const auto& b : *truth) sd += (b[k] - mean) * (b[k] - mean);
    sd = std::sqrt(sd / static_cast<double>(truth->size() - 1));
    EXPECT_LT(c.turn_on_ci.lo, sd) << k;
    EXPECT_GT(c.turn_on_ci.hi, sd) << k;
  }
  // Shutdown instability dominates for accelerometers with 100 ug turn-on sigma.
  EXPECT_LT(r->channels[3].anova.p_value, 1e-6);
  // The JSON contract.
  const auto j = nlohmann::json::parse(render_json(*r));
  EXPECT_EQ(j["trials"], 12);
  for (const char* ch : {"gx", "gy", "gz", "ax", "ay", "az"}) {
    ASSERT_TRUE(j["channels"].contains(ch)) << ch;
    EXPECT_EQ(j["channels"][ch]["trial_means"].size(), 12u);
    EXPECT_TRUE(j["channels"][ch]["turn_on_std"].is_number());
  }
  EXPECT_THAT(j["method"]["text"].get<std::string>(), HasSubstr("Turn-on repeatability: sample standard deviation"));
  // The other formats carry the same numbers.
  EXPECT_THAT(render_markdown(*r), HasSubstr("| gx |"));
  const std::string csv = render_csv(*r);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 13);
  EXPECT_THAT(render_html(*r), HasSubstr("new Dygraph"));
}

TEST(Repeatability, SkipLeavesOutTheWarmUp) {
  testutil::TempDir dir;
  auto store = db::Store::open(dir.file("r.sqlite"));
  testutil::SimTrialsOptions so;
  so.trials = 3;
  so.seconds = 60.0;
  ASSERT_TRUE(testutil::add_simulated_trials(*store, so));
  RepeatabilityOptions o;
  o.skip_s = 30.0;
  o.convergence = false;
  auto r = build_repeatability(*store, o);
  ASSERT_TRUE(r);
  // The skip is exact: samples from 30 s after the trial's first one.
  auto lg = store->read_trial(r->trials[0].id);
  const auto& t = (*lg).data[log::Column::t];
  const auto& gx = (*lg).data[log::Column::gx];
  double m = 0, n = 0;
  for (size_t i = 0; i < t.size(); ++i) {
    if (t[i] >= t.front() + 30.0 - 1e-9) m += gx[i], n += 1;
  }
  EXPECT_NEAR(n, 30.0 * 20.0, 1.0);
  EXPECT_NEAR(r->channels[0].trial_means[0], m / n, 1e-15);
  o.skip_s = 600.0;
  auto bad = build_repeatability(*store, o);
  ASSERT_FALSE(bad);
  EXPECT_THAT(bad.error().message, HasSubstr("shorter than the skip"));
}

// The turn-on procedure's trials: static records before and after a 90 deg
// turn, and the rotation method's estimates stored with each.
struct RotationTrials {
  testutil::TempDir dir;
  Result<db::Store> store = db::Store::open(dir.file("rot.sqlite"));
  Result<std::vector<Eigen::Vector3d>> truth = Error::fault("not made");
  explicit RotationTrials(const testutil::SimTrialsOptions& so) { truth = testutil::add_simulated_trials(*store, so); }
  // The report over them (no convergence plot: there is no alignment).
  Result<RepeatabilityReport> report() {
    RepeatabilityOptions o;
    o.convergence = false;
    return build_repeatability(*store, o);
  }
};

testutil::SimTrialsOptions rotation_trials(int n, double heading_deg, bool turn_in_record = false) {
  testutil::SimTrialsOptions so;
  so.serial = "SN-ROT";
  so.trials = n;
  so.seconds = 120.0;
  so.rate_hz = 20.0;
  so.rotation = true;
  so.heading_deg = heading_deg;
  so.turn_in_record = turn_in_record;
  return so;
}

double sample_std(const std::vector<double>& v) {
  double m = 0, ss = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  for (double x : v) ss += (x - m) * (x - m);
  return std::sqrt(ss / static_cast<double>(v.size() - 1));
}

TEST(Repeatability, StaticStatisticsArePerRecordLabelAndLeaveTheTurnOut) {
  // The turn is inside the "after" record: only the static detector keeps it
  // out of that label's means (the table turns at 9 deg/s = 32400 deg/h).
  RotationTrials rt(rotation_trials(8, 40.0, true));
  ASSERT_TRUE(rt.truth) << rt.truth.error().message;
  auto r = rt.report();
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->labels.size(), 2u);
  EXPECT_EQ(r->labels[0].label, "before");
  EXPECT_EQ(r->labels[1].label, "after");
  EXPECT_EQ(r->channels.front().label, "before");
  // Trial-to-trial differences follow the true turn-on biases at both
  // headings, to the mean noise over about 110 s (0.05 deg/rt-h white,
  // 0.05 deg/h drift).
  const double noise = units::degph_to_radps(std::hypot(0.05 / std::sqrt(110.0 / 3600.0), 0.05));
  for (const LabelRepeatability& l : r->labels) {
    ASSERT_EQ(l.channels.size(), 6u) << l.label;
    for (int k = 0; k < 3; ++k) {
      const auto& c = l.channels[static_cast<size_t>(k)];
      for (size_t i = 1; i < rt.truth->size(); ++i) {
        EXPECT_NEAR(c.trial_means[i] - c.trial_means[0], (*rt.truth)[i][k] - (*rt.truth)[0][k],
                    4 * std::sqrt(2.0) * noise)
            << l.label << " " << k << " " << i;
      }
      // In-run stability is the noise of 10 s windows, not the turn.
      EXPECT_LT(c.in_run_std, units::degph_to_radps(3.0)) << l.label << " " << k;
      // Allan deviation of a static interval: near 1 s it is the white noise's
      // N / sqrt(tau) (0.05 deg/rt-h = 3 deg/h rt-s); its scatter there, over
      // about 110 s of 20 Hz samples, is under 8 % (1-sigma).
      ASSERT_FALSE(c.allan_adev.empty());
      size_t at = 0;
      for (size_t i = 0; i < c.allan_tau_s.size(); ++i) {
        if (std::abs(std::log(c.allan_tau_s[i])) < std::abs(std::log(c.allan_tau_s[at]))) at = i;
      }
      const double white = 3.0 / std::sqrt(c.allan_tau_s[at]);
      EXPECT_NEAR(c.allan_adev[at] * c.to_display, white, 0.3 * white) << l.label << " " << k;
    }
    for (double s : l.static_s) EXPECT_GT(s, 100.0) << l.label;
  }
  // The turn and its guard bands are what the detector left out of "after".
  EXPECT_GT(r->labels[1].left_out_s, 8 * 10.0);
  EXPECT_LT(r->labels[1].left_out_s, 8 * 16.0);
  const auto j = nlohmann::json::parse(render_json(*r));
  EXPECT_EQ(j["labels"]["after"]["channels"]["gz"]["trial_means"].size(), 8u);
  EXPECT_EQ(j["channels"]["gz"]["label"], "before");
  // Eight trials an hour apart: under a day, no trend.
  EXPECT_FALSE(r->trend_shown);
  EXPECT_TRUE(j["channels"]["gz"]["trend_per_day"].is_null());
  EXPECT_THAT(r->notes, ::testing::Contains(HasSubstr("trend left out")));
}

TEST(Repeatability, EstimatesComeFirstWithTheirTurnOnStdAndChiSquareInterval) {
  RotationTrials rt(rotation_trials(10, 40.0));
  ASSERT_TRUE(rt.truth) << rt.truth.error().message;
  auto r = rt.report();
  ASSERT_TRUE(r) << r.error().message;
  const auto j = nlohmann::json::parse(render_json(*r));
  for (int k = 0; k < 3; ++k) {
    const std::string name = std::string("rotation.gyro_bias_") + "xyz"[k];
    ASSERT_TRUE(j["measurements"].contains(name)) << name;
    const auto& m = j["measurements"][name];
    EXPECT_EQ(m["n"], 10);
    EXPECT_EQ(m["unit"], "deg/h");
    ASSERT_EQ(m["values"].size(), 10u);
    ASSERT_EQ(m["sigmas"].size(), 10u);
    const std::vector<double> v = m["values"].get<std::vector<double>>();
    const double sd = sample_std(v);
    EXPECT_NEAR(m["std"].get<double>(), sd, 1e-12);
    const estimation::Interval95 ci = estimation::std_interval(sd, 10);
    EXPECT_NEAR(m["std_ci95"][0].get<double>(), ci.lo, 1e-12);
    EXPECT_NEAR(m["std_ci95"][1].get<double>(), ci.hi, 1e-12);
    // Each estimate lies within 4.5 of its own sigma of the truth (the
    // trial's total bias: the fixed one plus that turn-on's).
    const sim::ImuErrorModel model = sim::ImuErrorModel::tactical();
    double mean_var = 0.0;
    for (size_t i = 0; i < v.size(); ++i) {
      const double truth_degph = units::radps_to_degph((*rt.truth)[i][k]);
      const double sigma = m["sigmas"][i].get<double>();
      EXPECT_NEAR(v[i], truth_degph, 4.5 * sigma) << name << " " << i;
      mean_var += sigma * sigma / static_cast<double>(v.size());
    }
    // The spread the estimates should show: the model's turn-on sigma with the
    // estimation noise on top; the 95 % interval holds it.
    const double expected = std::hypot(units::radps_to_degph(model.gyro.turn_on_sigma[k]), std::sqrt(mean_var));
    EXPECT_LT(ci.lo, expected) << name;
    EXPECT_GT(ci.hi, expected) << name;
    EXPECT_EQ(m["verdicts"]["INFO"], 10);
  }
  // The HTML puts the estimates first.
  const std::string html = render_html(*r);
  const size_t est = html.find("<h2>Estimates</h2>"), stat = html.find("<h2>Static data");
  ASSERT_NE(est, std::string::npos);
  ASSERT_NE(stat, std::string::npos);
  EXPECT_LT(est, stat);
  EXPECT_THAT(html, HasSubstr("rotation.gyro_bias_x per turn-on"));
  EXPECT_THAT(render_markdown(*r), HasSubstr("| rotation.gyro_bias_x | 10 |"));
}

TEST(Repeatability, AzimuthNearNorthIsAveragedOnTheCircle) {
  RotationTrials rt(rotation_trials(4, 359.9));
  ASSERT_TRUE(rt.truth) << rt.truth.error().message;
  auto r = rt.report();
  ASSERT_TRUE(r) << r.error().message;
  const auto j = nlohmann::json::parse(render_json(*r));
  const auto& az = j["measurements"]["rotation.azimuth"];
  EXPECT_TRUE(az["circular"].get<bool>());
  // Some estimates land just past 0, some just short of 360: the spread is
  // degrees, not 180, and the mean is north.
  EXPECT_LT(az["std"].get<double>(), 10.0);
  const double mean = az["mean"].get<double>();
  EXPECT_LT(std::min(mean, 360.0 - mean), 10.0) << mean;
}

TEST(Repeatability, NeedsAtLeastTwoTurnOns) {
  testutil::TempDir dir;
  auto store = db::Store::open(dir.file("r.sqlite"));
  testutil::SimTrialsOptions so;
  so.trials = 1;
  ASSERT_TRUE(testutil::add_simulated_trials(*store, so));
  RepeatabilityOptions o;
  auto r = build_repeatability(*store, o);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::kBadInput);
  EXPECT_THAT(r.error().message, HasSubstr("at least 2 turn-ons"));
  o.imu_serial = "NOPE";
  EXPECT_THAT(build_repeatability(*store, o).error().message, HasSubstr("of IMU NOPE"));
}

}  // namespace
}  // namespace ratebench::procedures
