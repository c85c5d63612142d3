// Repeatability reports: trial means equal the raw data's, the turn-on
// standard deviation follows the simulated turn-on biases, the JSON keys of
// the contract are there, and bad requests say what is missing.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "ratebench/core/units.h"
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
  EXPECT_THAT(render_html(*r), HasSubstr("<svg"));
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
  // The skip takes effect at whole chunks: the first chunk (one second of
  // samples, started at the first sample at least 1 s after the previous
  // chunk's start) that begins after the warm-up.
  auto lg = store->read_trial(r->trials[0].id);
  const auto& t = (*lg).data[log::Column::t];
  const auto& gx = (*lg).data[log::Column::gx];
  double chunk_start = t.front(), m = 0, n = 0;
  bool in = false;
  for (size_t i = 0; i < t.size(); ++i) {
    if (t[i] - chunk_start >= 1.0) chunk_start = t[i];
    if (chunk_start >= t.front() + 30.0 - 1e-9) in = true;
    if (in) m += gx[i], n += 1;
  }
  EXPECT_NEAR(n, 30.0 * 20.0, 20.0);
  EXPECT_NEAR(r->channels[0].trial_means[0], m / n, 1e-15);
  o.skip_s = 600.0;
  auto bad = build_repeatability(*store, o);
  ASSERT_FALSE(bad);
  EXPECT_THAT(bad.error().message, HasSubstr("shorter than the skip"));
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
