// Static-interval detection finds the holds of a scripted scenario, for
// tactical and MEMS grades, including turns about the vertical (which leave
// the accelerometers unchanged); and, on a multi-position log generated here
// independently of the simulated lab (uncalibrated MEMS unit, 36 holds of
// 1-6 s at random orientations), every hold and no motion.

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <random>

#include "ratebench/core/units.h"
#include "ratebench/drivers_sim/truth.h"
#include "ratebench/estimation/static_detection.h"

namespace ratebench::estimation {
namespace {

using sim::Segment;
using units::deg_to_rad;

class StaticDetection : public ::testing::TestWithParam<int> {};

TEST_P(StaticDetection, FindsEveryHold) {
  const sim::ImuErrorModel model = GetParam() == 0 ? sim::ImuErrorModel::tactical() : sim::ImuErrorModel::mems();
  sim::Scenario sc(
      Eigen::Matrix3d::Identity(),
      {Segment::hold(30.0), Segment::turn(10.0, Eigen::Vector3d::UnitZ(), deg_to_rad(90.0)), Segment::hold(30.0),
       Segment::turn(6.0, Eigen::Vector3d::UnitX(), deg_to_rad(180.0)), Segment::hold(30.0),
       Segment::turn(20.0, Eigen::Vector3d::UnitZ(), deg_to_rad(-30.0)), Segment::hold(20.0)});
  sim::ImuSimulator imu(sim::Site{deg_to_rad(45.0)}, sc, model, 100.0, 7);
  const auto s = imu.all();
  const auto iv = detect_static(s, {});
  ASSERT_TRUE(iv) << iv.error().message;
  ASSERT_EQ(iv->size(), 4u);
  const double starts[] = {0.0, 40.0, 76.0, 126.0}, ends[] = {30.0, 70.0, 106.0, 146.0};
  for (size_t k = 0; k < 4; ++k) {
    // Edges within a window (1 s) plus the slow start of a smooth turn.
    EXPECT_NEAR((*iv)[k].t_begin_s, starts[k], 2.5) << k;
    EXPECT_NEAR((*iv)[k].t_end_s, ends[k], 2.5) << k;
    EXPECT_GE((*iv)[k].t_begin_s, starts[k] - 0.05) << "a static interval must not include motion";
    EXPECT_LE((*iv)[k].t_end_s, ends[k] + 0.05);
  }
  const auto gaps = gaps_between(*iv, s);
  EXPECT_EQ(gaps.size(), 3u);
}

INSTANTIATE_TEST_SUITE_P(Grades, StaticDetection, ::testing::Values(0, 1));

TEST(StaticDetectionErrors, SaysWhatToRecord) {
  sim::Scenario sc(Eigen::Matrix3d::Identity(), {Segment::hold(5.0)});
  sim::ImuSimulator imu(sim::Site{}, sc, sim::ImuErrorModel::tactical(), 100.0, 1);
  const auto s = imu.all();
  const auto iv = detect_static(s, {});
  ASSERT_FALSE(iv);
  EXPECT_NE(iv.error().message.find("initial rest"), std::string::npos);
}

// ------------------------------------------- independent multi-position log

struct TruthLog {
  std::vector<ImuSample> samples;
  std::vector<std::pair<double, double>> holds;  // [begin, end] s of every rest, the initial one first
};

// An uncalibrated MEMS unit at 100 Hz: gyro bias up to 1 deg/s, accelerometer
// bias up to 0.3 m/s^2, scale errors up to 3 %, misalignment up to 1 %, white
// noise 0.01 deg/s/rt-Hz and 200 ug/rt-Hz. Initial rest `rest_s`, then
// `holds` moves (a random axis, 60 to 180 deg, 1 to 2.5 s, raised-cosine rate)
// each followed by a hold of 1 to 6 s. Earth rate included (45 deg latitude).
TruthLog multiposition_log(uint64_t seed, int holds, double rest_s, bool start_moving = false) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  const double fs = 100.0, dt = 1.0 / fs, pi = std::acos(-1.0);
  const double deg = pi / 180.0, grav = 9.80665;
  Eigen::Matrix3d Kg = Eigen::Matrix3d::Identity(), Ka = Eigen::Matrix3d::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      Kg(i, j) += i == j ? 0.03 * u(rng) : 0.01 * u(rng);
      Ka(i, j) += i == j ? 0.03 * u(rng) : 0.01 * u(rng);
    }
  }
  const Eigen::Vector3d bg(1.0 * deg * u(rng), 1.0 * deg * u(rng), 1.0 * deg * u(rng));
  const Eigen::Vector3d ba(0.3 * u(rng), 0.3 * u(rng), 0.3 * u(rng));
  const double sg = 0.01 * deg * std::sqrt(fs), sa = 200e-6 * grav * std::sqrt(fs);
  const double lat = 45.0 * deg, we = 7.292115e-5;
  const Eigen::Vector3d w_ie_n(we * std::cos(lat), 0.0, -we * std::sin(lat));
  const Eigen::Vector3d g_n(0.0, 0.0, grav);
  Eigen::Matrix3d C_n_b =
      Eigen::AngleAxisd(pi * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()).toRotationMatrix();
  TruthLog log;
  double t = 0.0;
  const auto emit = [&](const Eigen::Vector3d& w_nb_b) {
    const Eigen::Vector3d w_b = w_nb_b + C_n_b.transpose() * w_ie_n;
    const Eigen::Vector3d f_b = -(C_n_b.transpose() * g_n);
    ImuSample s;
    s.t_s = t;
    s.omega_b_radps = Kg * w_b + bg + sg * Eigen::Vector3d(g(rng), g(rng), g(rng));
    s.f_b_mps2 = Ka * f_b + ba + sa * Eigen::Vector3d(g(rng), g(rng), g(rng));
    log.samples.push_back(s);
    t += dt;
  };
  const auto move = [&](double T, double angle) {
    const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const int n = static_cast<int>(std::lround(T * fs));
    for (int k = 0; k < n; ++k) {
      const double x = (k + 0.5) / n;
      const double rate = angle / T * (1.0 - std::cos(2.0 * pi * x));  // integrates to angle over T
      emit(axis * rate);
      C_n_b = C_n_b * Eigen::AngleAxisd(rate * dt, axis).toRotationMatrix();
    }
  };
  const auto hold = [&](double T) {
    const double b = t;
    for (int k = 0; k < static_cast<int>(std::lround(T * fs)); ++k) emit(Eigen::Vector3d::Zero());
    log.holds.emplace_back(b, t - dt);
  };
  if (start_moving)
    move(rest_s, 270.0 * deg);
  else
    hold(rest_s);
  std::uniform_real_distribution<double> hold_s(1.0, 6.0), move_s(1.0, 2.5), angle(60.0, 180.0);
  for (int h = 0; h < holds; ++h) {
    move(move_s(rng), angle(rng) * deg * (u(rng) < 0 ? -1.0 : 1.0));
    hold(h % 6 == 0 ? 1.0 : hold_s(rng));  // every sixth hold exactly 1 s, the shortest asked for
  }
  move(1.5, 90.0 * deg);
  hold(2.0);
  return log;
}

TEST(StaticDetectionUncalibrated, FindsEveryHoldAndNoMotion) {
  int found_total = 0, holds_total = 0, motion_samples_static = 0;
  for (uint64_t seed : {101u, 102u, 103u, 104u, 105u}) {
    const TruthLog log = multiposition_log(seed, 36, 20.0);
    const auto iv = detect_static(log.samples, StaticDetectionOptions::short_holds());
    ASSERT_TRUE(iv) << iv.error().message;
    // Every rest (the initial one, 36 holds and the final one) holds exactly one interval.
    std::vector<int> hits(log.holds.size(), 0);
    for (const auto& d : *iv) {
      bool inside = false;
      for (size_t h = 0; h < log.holds.size(); ++h) {
        const auto [b, e] = log.holds[h];
        // A hold's edges: the raised-cosine rate is below 0.05 deg/s for the
        // first and last 10 ms of a move, which is rest by any measure.
        if (d.t_begin_s >= b - 0.011 && d.t_end_s <= e + 0.011) {
          inside = true;
          ++hits[h];
        }
      }
      if (!inside) {
        ADD_FAILURE() << "seed " << seed << ": static interval " << d.t_begin_s << " .. " << d.t_end_s
                      << " s overlaps a motion";
        motion_samples_static += static_cast<int>(d.size());
      }
    }
    for (size_t h = 0; h < log.holds.size(); ++h) {
      EXPECT_EQ(hits[h], 1) << "seed " << seed << ": hold " << h << " (" << log.holds[h].first << " .. "
                            << log.holds[h].second << " s)";
      found_total += hits[h] == 1;
      ++holds_total;
    }
  }
  std::printf("uncalibrated MEMS multi-position logs: %d of %d rests found, %d motion samples taken as static\n",
              found_total, holds_total, motion_samples_static);
}

TEST(StaticDetectionUncalibrated, MinStaticDropsShorterHolds) {
  const TruthLog log = multiposition_log(201, 36, 20.0);
  StaticDetectionOptions o = StaticDetectionOptions::short_holds();
  o.min_static_s = 4.0;
  const auto iv = detect_static(log.samples, o);
  ASSERT_TRUE(iv) << iv.error().message;
  size_t long_holds = 0;
  for (const auto& [b, e] : log.holds) long_holds += e - b >= 4.0;
  // Holds of 4 s and more are kept; those shorter than 4 s - 2 windows are dropped.
  size_t short_kept = 0;
  for (const auto& d : *iv) {
    for (const auto& [b, e] : log.holds)
      short_kept += d.t_begin_s >= b - 0.011 && d.t_end_s <= e + 0.011 && e - b < 3.5;
  }
  EXPECT_GE(iv->size(), long_holds);
  EXPECT_EQ(short_kept, 0u);
}

TEST(StaticDetectionUncalibrated, SaysWhenTheLogDoesNotStartAtRest) {
  const TruthLog log = multiposition_log(301, 12, 20.0, /*start_moving=*/true);
  const auto iv = detect_static(log.samples, StaticDetectionOptions::short_holds());
  ASSERT_FALSE(iv);
  EXPECT_EQ(iv.error().kind, ErrorKind::kBadInput);
  EXPECT_NE(iv.error().message.find("does not start at rest"), std::string::npos) << iv.error().message;
}

}  // namespace
}  // namespace ratebench::estimation
