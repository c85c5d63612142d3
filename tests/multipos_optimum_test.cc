// The orientation-free accelerometer calibration reaches the optimum of its
// cost, sum_i (|T (y_i - b)| - g)^2 over the static intervals' means y_i:
// the cost is written here anew (a full 3x3 T, 12 parameters: the norm cannot
// see a rotation, so this is the same family as the estimator's triangular
// T with 9), and neither perturbing the solution nor a generic Ceres solve of
// that cost from perturbed starts lowers it.

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "ratebench/drivers_sim/scenarios.h"
#include "ratebench/drivers_sim/truth.h"
#include "ratebench/estimation/multiposition.h"

namespace ratebench::estimation {
namespace {

struct FullNorm {
  Eigen::Vector3d y;
  double g;
  template <typename T>
  bool operator()(const T* const b, const T* const m, T* r) const {
    Eigen::Matrix<T, 3, 1> d;
    for (int i = 0; i < 3; ++i) d[i] = T(y[i]) - b[i];
    Eigen::Matrix<T, 3, 1> c;
    for (int i = 0; i < 3; ++i) c[i] = m[3 * i] * d[0] + m[3 * i + 1] * d[1] + m[3 * i + 2] * d[2];
    r[0] = c.norm() - T(g);
    return true;
  }
};

double cost(const std::vector<Eigen::Vector3d>& ys, double g, const Eigen::Vector3d& b, const Eigen::Matrix3d& T) {
  double j = 0.0;
  for (const Eigen::Vector3d& y : ys) j += std::pow((T * (y - b)).norm() - g, 2);
  return j;
}

TEST(OrientationFreeOptimum, NeitherPerturbationNorAGenericSolveLowersTheNormCost) {
  const sim::Site site{0.8};
  sim::ImuErrorModel m = sim::ImuErrorModel::mems();  // large errors and noise: a residual to see
  m.accel.M << 4e-3, 2e-3, -3e-3, 1e-3, -2.5e-3, 1.5e-3, 3e-3, -2e-3, 5e-3;
  const sim::Scenario sc = sim::tumble(16, 8.0, 3.0, 7, false);
  sim::ImuSimulator imu(site, sc, m, 100.0, 11);
  const std::vector<ImuSample> s = imu.all();
  MultiposOptions o;
  o.g_mps2 = site.gravity_mps2();
  o.fit_gyro = false;
  const auto r = multipos_orientation_free(s, o);
  ASSERT_TRUE(r) << r.error().message;
  // The static means, by plain averaging over the intervals the estimator used.
  std::vector<Eigen::Vector3d> ys;
  for (const Interval& iv : r->statics) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (size_t k = iv.begin; k < iv.end; ++k) sum += s[k].f_b_mps2;
    ys.push_back(sum / static_cast<double>(iv.size()));
  }
  const Eigen::Vector3d b0 = r->accel.bias;
  const Eigen::Matrix3d T0 = r->accel.matrix;
  const double j0 = cost(ys, o.g_mps2, b0, T0);
  double ss = 0.0;
  for (double v : r->accel.residuals) ss += v * v;
  EXPECT_NEAR(ss, j0, 1e-9 * j0);  // the residuals it reports are those of this cost
  ASSERT_GT(j0, 0.0);
  std::printf("norm cost at the estimator's solution: %.6g (m/s^2)^2, rms %.4g m/s^2 over %zu intervals\n", j0,
              std::sqrt(j0 / static_cast<double>(ys.size())), ys.size());
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n01(0.0, 1.0);
  // Perturbations of the size of the reported sigmas and smaller: none lowers the cost.
  for (int k = 0; k < 200; ++k) {
    const double scale = std::pow(10.0, -3.0 * (k % 4) / 3.0);  // 1, 0.1, 0.01, 0.001 sigma
    Eigen::Vector3d b = b0;
    Eigen::Matrix3d T = T0;
    for (int i = 0; i < 3; ++i) b[i] += scale * r->accel.sigma_bias[i] * n01(rng);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) T(i, j) += scale * 1e-4 * n01(rng);
    EXPECT_GE(cost(ys, o.g_mps2, b, T), j0 * (1.0 - 1e-9)) << k;
  }
  // A generic solve of the full cost from perturbed starts.
  for (int start = 0; start < 5; ++start) {
    double b[3], mm[9];
    for (int i = 0; i < 3; ++i) b[i] = b0[i] + 0.05 * n01(rng);
    for (int i = 0; i < 9; ++i) mm[i] = T0(i / 3, i % 3) + 0.01 * n01(rng);
    ceres::Problem p;
    for (const Eigen::Vector3d& y : ys)
      p.AddResidualBlock(new ceres::AutoDiffCostFunction<FullNorm, 1, 3, 9>(new FullNorm{y, o.g_mps2}), nullptr, b, mm);
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = 500;
    so.function_tolerance = so.parameter_tolerance = so.gradient_tolerance = 1e-16;
    ceres::Solver::Summary sum;
    ceres::Solve(so, &p, &sum);
    Eigen::Matrix3d T;
    for (int i = 0; i < 9; ++i) T(i / 3, i % 3) = mm[i];
    const double j = cost(ys, o.g_mps2, Eigen::Vector3d(b[0], b[1], b[2]), T);
    std::printf("generic solve from start %d: cost %.9g (estimator %.9g)\n", start, j, j0);
    EXPECT_GE(j, j0 * (1.0 - 1e-7)) << start;
  }
}

// Slow motions (20 s each) of a navigation-grade unit: the earth turns the
// gravity direction by Omega T = 1.5e-3 rad during each, far above the
// gyro's noise (N sqrt(T) = 3e-6 rad). Modelled, the gyro matrix lands within
// its reported sigma of the truth (relative to the accelerometer frame, as
// the norm fixes it).
TEST(OrientationFreeOptimum, TheEarthsTurnDuringSlowMotionsIsModelled) {
  const double lat = 0.75;
  const sim::Site site{lat};
  sim::ImuErrorModel m = sim::ImuErrorModel::navigation();
  m.gyro.M << 1e-4, -2e-4, 1e-4, 1e-4, 2e-4, -1e-4, 0.5e-4, 1e-4, -1e-4;
  m.gyro.gm_sigma.setZero();
  m.accel.gm_sigma.setZero();
  const sim::Scenario sc = sim::tumble(16, 10.0, 20.0, 4, false);
  sim::ImuSimulator imu(site, sc, m, 100.0, 21);
  MultiposOptions o;
  o.g_mps2 = site.gravity_mps2();
  o.lat_rad = lat;
  const auto r = multipos_orientation_free(imu.all(), o);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_TRUE(r->gyro.fitted);
  const Eigen::Matrix3d R = r->accel.matrix * (Eigen::Matrix3d::Identity() + m.accel.M);
  const Eigen::Matrix3d Tg_true = R * (Eigen::Matrix3d::Identity() + m.gyro.M).inverse();
  const double frame_sigma = r->accel.sigma_matrix.maxCoeff();
  std::printf("accelerometer frame sigma (largest of its matrix): %.3g\n", frame_sigma);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      const double e = r->gyro.matrix(i, j) - Tg_true(i, j), sg = r->gyro.sigma_matrix(i, j);
      ASSERT_TRUE(std::isfinite(sg) && sg > 0.0);
      std::printf("gyro matrix (%d,%d): error %.3g, sigma %.3g\n", i, j, e, sg);
      // The frame the gyro matrix is compared in is the accelerometers' fit: its sigma adds.
      EXPECT_LT(std::abs(e), 4.5 * std::hypot(sg, frame_sigma)) << i << j;
      EXPECT_LT(sg, 5e-5) << i << j;
    }
  }
}

}  // namespace
}  // namespace ratebench::estimation
