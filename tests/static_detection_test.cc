// Static-interval detection finds the holds of a scripted scenario, for
// tactical and MEMS grades, including turns about the vertical (which leave
// the accelerometers unchanged).

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace ratebench::estimation
