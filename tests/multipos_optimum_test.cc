// The orientation-free calibration reaches the optimum of its costs.
// Accelerometers: sum_i (|T (y_i - b)| - g)^2 over the static intervals'
// means y_i, written here anew (a full 3x3 T, 12 parameters: the norm cannot
// see a rotation, so this is the same family as the estimator's triangular
// T with 9); neither perturbing the solution nor a generic Ceres solve of
// that cost from perturbed starts lowers it.
// Gyros: the whole cost (motions, the earth rate at rest, the static
// attitudes' up against the accelerometers), written out independently of
// the estimator and of core/earth.h (Euler-angle attitudes in NED, the
// WGS-84 earth rate from the latitude, Rodrigues rotation matrices), on an
// independent simulator written here: perturbing the estimator's gyro
// solution along every parameter does not lower it, a generic Ceres solve
// cannot lower it and comes back to the estimator's parameters, its degrees
// of freedom and sigmas are the cost's own, and over 100 Monte Carlo runs the
// sigmas match the errors.
#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>

#include "ratebench/drivers_sim/scenarios.h"
#include "ratebench/drivers_sim/truth.h"
#include "ratebench/estimation/multiposition.h"
#include "ratebench/testutil/monte_carlo.h"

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

// ---------------------------------------------------------------------------
// The gyro cost, written out independently.

constexpr double kPi = 3.14159265358979323846;
constexpr double kOmegaIe_radps = 7.292115e-5;  // WGS-84 earth rate
constexpr double kDegPerHour = kPi / 180.0 / 3600.0;

// WGS-84 normal gravity on the ellipsoid (Somigliana), m/s^2.
double wgs84_gravity(double lat) {
  const double s2 = std::sin(lat) * std::sin(lat);
  return 9.7803253359 * (1.0 + 0.00193185265241 * s2) / std::sqrt(1.0 - 0.00669437999013 * s2);
}
// The earth's rate in the navigation frame (north, east, down).
Eigen::Vector3d earth_rate_ned(double lat) {
  return kOmegaIe_radps * Eigen::Vector3d(std::cos(lat), 0.0, -std::sin(lat));
}

template <typename T>
using V3 = Eigen::Matrix<T, 3, 1>;
template <typename T>
using M3 = Eigen::Matrix<T, 3, 3>;

template <typename T>
M3<T> skew(const V3<T>& v) {
  M3<T> k;
  k << T(0), -v.z(), v.y(), v.z(), T(0), -v.x(), -v.y(), v.x(), T(0);
  return k;
}
// Rodrigues: exp([v]x) = I + sin(a)/a [v]x + (1 - cos a)/a^2 [v]x^2.
template <typename T>
M3<T> rot_exp(const V3<T>& v) {
  using std::sin;
  using std::sqrt;
  const T a2 = v.squaredNorm();
  T s, c;
  if (a2 < T(1e-24)) {
    s = T(1) - a2 / T(6);
    c = T(0.5) - a2 / T(24);
  } else {
    const T a = sqrt(a2);
    const T h = sin(a / T(2)) / a;
    s = sin(a) / a;
    c = T(2) * h * h;
  }
  const M3<T> k = skew(v);
  return M3<T>::Identity() + s * k + c * k * k;
}
// Rotation vector of R (accurate for small angles, below pi).
Eigen::Vector3d rot_log(const Eigen::Matrix3d& R) {
  const Eigen::Vector3d v(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  const double sn = 0.5 * v.norm(), cs = 0.5 * (R.trace() - 1.0);
  if (sn < 1e-300) return Eigen::Vector3d::Zero();
  return std::atan2(sn, cs) * (0.5 * v / sn);
}
// C_n^b (NED -> body) from roll, pitch, yaw (C_b^n = Rz(yaw) Ry(pitch) Rx(roll)).
template <typename T>
M3<T> c_n_b(const T* e) {
  using std::cos;
  using std::sin;
  const T cr = cos(e[0]), sr = sin(e[0]), cp = cos(e[1]), sp = sin(e[1]), cy = cos(e[2]), sy = sin(e[2]);
  M3<T> rx, ry, rz;
  rx << T(1), T(0), T(0), T(0), cr, -sr, T(0), sr, cr;
  ry << cp, T(0), sp, T(0), T(1), T(0), -sp, T(0), cp;
  rz << cy, -sy, T(0), sy, cy, T(0), T(0), T(0), T(1);
  return (rz * ry * rx).transpose();
}

// A unit as the test simulates it: corrected = G (raw - b_g) for the gyro,
// L (raw - b_a) for the accelerometers, L lower triangular so that the body
// frame is the one the norm calibration fixes.
struct Unit {
  Eigen::Matrix3d G = Eigen::Matrix3d::Identity(), L = Eigen::Matrix3d::Identity();
  Eigen::Vector3d b_g = Eigen::Vector3d::Zero(), b_a = Eigen::Vector3d::Zero();
  double arw_radpsqrts = 0.0;  // gyro white noise N
  double vrw_mpspsqrts = 0.0;  // accelerometer white noise
  // First-order Gauss-Markov drift of each bias about its turn-on value
  // (stationary: it starts at a random value of its own sigma).
  double gm_gyro_radps = 0.0, gm_gyro_tau_s = 1.0;
  double gm_accel_mps2 = 0.0, gm_accel_tau_s = 1.0;
};

// A MEMS unit of the ADIS16488 class: 0.3 deg/sqrt(h), 0.029 m/s/sqrt(h);
// bias 20 deg/h, scale and misalignment 1e-3 (gyro) and 2 mg, 1e-3 (accel).
// tactical: a tactical-grade unit instead, 0.05 deg/sqrt(h), 0.02 m/s/sqrt(h), bias 5 deg/h.
Unit draw_unit(std::mt19937_64& rng, bool tactical) {
  std::normal_distribution<double> n01(0.0, 1.0);
  Unit u;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      u.G(i, j) += 1e-3 * n01(rng);
      if (j <= i) u.L(i, j) += 1e-3 * n01(rng);
    }
    u.b_g[i] = (tactical ? 5.0 : 20.0) * kDegPerHour * n01(rng);
    u.b_a[i] = 2e-3 * 9.8 * n01(rng);
  }
  u.arw_radpsqrts = (tactical ? 0.05 : 0.3) * kPi / 180.0 / 60.0;
  u.vrw_mpspsqrts = (tactical ? 0.02 : 0.029) / 60.0;
  return u;
}

// Holds at random attitudes (pitch within 60 deg, so the Euler angles of the
// cost stay regular), each reached from the last by one turn about a fixed
// body axis of 50-170 deg with a smooth rate (zero at both ends, peak twice
// the mean). Brisk turns take 2.5 s (peak 40-140 deg/s); every third is slow,
// 20 s (peak 5-17 deg/s), over which the earth turns by 1.5e-3 rad.
struct Plan {
  std::vector<Eigen::Matrix3d> C_b_n;  // attitude of each hold
  std::vector<double> hold_s, turn_s;  // turn j leads from hold j to hold j + 1
};

Plan draw_plan(std::mt19937_64& rng, int holds, double hold_s, double slow_s) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Plan p;
  const auto attitude = [&] {
    const double e[3] = {kPi * u(rng), kPi / 3.0 * u(rng), kPi * u(rng)};
    return Eigen::Matrix3d(c_n_b(e).transpose());
  };
  p.C_b_n.push_back(attitude());
  p.hold_s.push_back(20.0);  // the detector's initial rest
  while (static_cast<int>(p.C_b_n.size()) < holds) {
    const Eigen::Matrix3d C = attitude();
    const double a = rot_log(p.C_b_n.back().transpose() * C).norm() * 180.0 / kPi;
    if (a < 50.0 || a > 170.0) continue;
    p.turn_s.push_back(p.C_b_n.size() % 3 == 0 ? slow_s : 2.5);
    p.C_b_n.push_back(C);
    p.hold_s.push_back(hold_s);
  }
  return p;
}

// Samples at rate_hz: sample k is the mean over (t_{k-1}, t_k], the gyro the
// rotation vector of the inertial increment over dt (the earth's rotation
// written out: C_b^i(t) = C_e^i(t) C_n^e C_b^n(t), so the increment is
// C_b^n(t_{k-1})^T Exp(omega_ie^n dt) C_b^n(t_k)).
// The biases drift (Gauss-Markov, exact discretisation; their own random
// stream, so that without drift the samples are those of a unit without it);
// mean_b_g, when given, receives the gyro bias averaged over the record.
std::vector<ImuSample> simulate(const Plan& p, const Unit& unit, double lat, double rate_hz, uint64_t seed,
                                Eigen::Vector3d* mean_b_g = nullptr) {
  std::mt19937_64 rng(seed), rng_gm(seed ^ 0x9e3779b97f4a7c15ULL);
  std::normal_distribution<double> n01(0.0, 1.0);
  const double dt = 1.0 / rate_hz, g = wgs84_gravity(lat);
  double total = 0.0;
  for (double h : p.hold_s) total += h;
  for (double t : p.turn_s) total += t;
  // Turn j: C_b^n(t) = C_j Exp(axis phi(s)), phi(s) = angle (s - sin(2 pi s) / (2 pi)).
  std::vector<Eigen::Vector3d> rotvec;
  for (size_t j = 0; j + 1 < p.C_b_n.size(); ++j) rotvec.push_back(rot_log(p.C_b_n[j].transpose() * p.C_b_n[j + 1]));
  const auto attitude = [&](double t) -> Eigen::Matrix3d {
    for (size_t j = 0; j < p.hold_s.size(); ++j) {
      if (t <= p.hold_s[j] || j + 1 == p.hold_s.size()) return p.C_b_n[j];
      t -= p.hold_s[j];
      if (t < p.turn_s[j]) {
        const double sf = t / p.turn_s[j];
        const Eigen::Vector3d v = rotvec[j] * (sf - std::sin(2 * kPi * sf) / (2 * kPi));
        return p.C_b_n[j] * rot_exp(v);
      }
      t -= p.turn_s[j];
    }
    return p.C_b_n.back();
  };
  const Eigen::Matrix3d E = rot_exp(Eigen::Vector3d(earth_rate_ned(lat) * dt));
  const Eigen::Matrix3d Gi = unit.G.inverse(), Li = unit.L.inverse();
  const double sg = unit.arw_radpsqrts / std::sqrt(dt), sa = unit.vrw_mpspsqrts / std::sqrt(dt);
  const size_t K = static_cast<size_t>(total * rate_hz);
  std::vector<ImuSample> out(K);
  Eigen::Matrix3d C_prev = attitude(-dt);
  const auto n3 = [&](std::mt19937_64& r) { return Eigen::Vector3d(n01(r), n01(r), n01(r)); };
  Eigen::Vector3d x_g = unit.gm_gyro_radps * n3(rng_gm), x_a = unit.gm_accel_mps2 * n3(rng_gm);
  const double phi_g = std::exp(-dt / unit.gm_gyro_tau_s), phi_a = std::exp(-dt / unit.gm_accel_tau_s);
  Eigen::Vector3d sum_b_g = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < K; ++k) {
    const double t = static_cast<double>(k) * dt;
    const Eigen::Matrix3d C = attitude(t);
    const Eigen::Vector3d w = rot_log(C_prev.transpose() * E * C) / dt;
    const Eigen::Vector3d f = C.transpose() * Eigen::Vector3d(0.0, 0.0, -g);
    out[k].t_s = t;
    out[k].omega_b_radps = Gi * w + unit.b_g + x_g + sg * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    out[k].f_b_mps2 = Li * f + unit.b_a + x_a + sa * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    sum_b_g += unit.b_g + x_g;
    C_prev = C;
    x_g = phi_g * x_g + unit.gm_gyro_radps * std::sqrt(1.0 - phi_g * phi_g) * n3(rng_gm);
    x_a = phi_a * x_a + unit.gm_accel_mps2 * std::sqrt(1.0 - phi_a * phi_a) * n3(rng_gm);
  }
  if (mean_b_g) *mean_b_g = sum_b_g / static_cast<double>(K);
  return out;
}

// The data of the cost: per static interval the plain means, the sample
// count and the accelerometers' calibrated direction; per motion the raw
// samples. The weights, from the noise as the estimator's documentation
// states it: N = mean over intervals of the per-axis sample std (n - 1)
// times sqrt(dt); sigma_f the same for the accelerometers times the mean
// diagonal of their matrix.
struct GyroData {
  double lat = 0.0, dt_mean = 0.0, N = 0.0, sigma_f = 0.0, g = 0.0;
  std::vector<Eigen::Vector3d> y_g, up;
  std::vector<double> count;
  struct Motion {
    size_t i = 0;  // from static i to i + 1
    std::vector<Eigen::Vector3d> w;
    std::vector<double> dt;
    double T = 0.0;
  };
  std::vector<Motion> motions;
};

GyroData gyro_data(const std::vector<ImuSample>& s, const MultiposResult& r, double lat, double g) {
  GyroData d;
  d.lat = lat;
  d.g = g;
  d.dt_mean = (s.back().t_s - s.front().t_s) / static_cast<double>(s.size() - 1);
  for (const Interval& iv : r.statics) {
    Eigen::Vector3d mg = Eigen::Vector3d::Zero(), ma = Eigen::Vector3d::Zero();
    for (size_t k = iv.begin; k < iv.end; ++k) {
      mg += s[k].omega_b_radps;
      ma += s[k].f_b_mps2;
    }
    const double c = static_cast<double>(iv.size());
    mg /= c;
    ma /= c;
    Eigen::Vector3d vg = Eigen::Vector3d::Zero(), va = Eigen::Vector3d::Zero();
    for (size_t k = iv.begin; k < iv.end; ++k) {
      vg += (s[k].omega_b_radps - mg).cwiseAbs2();
      va += (s[k].f_b_mps2 - ma).cwiseAbs2();
    }
    d.N += (vg / (c - 1.0)).cwiseSqrt().mean() * std::sqrt(d.dt_mean);
    d.sigma_f += (va / (c - 1.0)).cwiseSqrt().mean() * r.accel.matrix.diagonal().mean();
    d.y_g.push_back(mg);
    d.up.push_back((r.accel.matrix * (ma - r.accel.bias)).normalized());
    d.count.push_back(c);
  }
  d.N /= static_cast<double>(r.statics.size());
  d.sigma_f /= static_cast<double>(r.statics.size());
  for (size_t i = 0; i + 1 < r.statics.size(); ++i) {
    GyroData::Motion m;
    m.i = i;
    for (size_t k = r.statics[i].end; k < r.statics[i + 1].begin; ++k) {
      m.w.push_back(s[k].omega_b_radps);
      m.dt.push_back(s[k].t_s - s[k - 1].t_s);
      m.T += m.dt.back();
    }
    if (!m.w.empty()) d.motions.push_back(m);
  }
  return d;
}

// Residuals (each divided by its sigma): the static's up against the
// accelerometers' direction; its corrected gyro against the earth rate
// C_n^b omega_ie^n; a motion's predicted up at the end against the end's.
struct UpTerm {
  Eigen::Vector3d up;
  double w;
  template <typename T>
  bool operator()(const T* e, T* r) const {
    const V3<T> u = c_n_b(e) * V3<T>(T(0), T(0), T(-1));
    for (int k = 0; k < 3; ++k) r[k] = T(w) * (u[k] - T(up[k]));
    return true;
  }
};
struct EarthTerm {
  Eigen::Vector3d y, omega_n;
  double w;
  template <typename T>
  bool operator()(const T* G, const T* b, const T* e, T* r) const {
    M3<T> Gm;
    for (int k = 0; k < 9; ++k) Gm(k / 3, k % 3) = G[k];
    const V3<T> c = Gm * (y.cast<T>() - V3<T>(b[0], b[1], b[2]));
    const V3<T> om = c_n_b(e) * omega_n.cast<T>();
    for (int k = 0; k < 3; ++k) r[k] = T(w) * (c[k] - om[k]);
    return true;
  }
};
// R: body(start) <- body(end), integrated from the corrected gyro.
template <typename T>
void motion_residual(const M3<T>& R, const T* e0, const T* e1, const Eigen::Vector3d& omega_n, double T_s, double w,
                     T* r) {
  const M3<T> C0 = c_n_b(e0), C1 = c_n_b(e1);
  const V3<T> down(T(0), T(0), T(-1));
  // Up is fixed to the earth, which turns by omega_ie T in inertial space.
  const V3<T> up_end_in_start = rot_exp(V3<T>(T(T_s) * (C0 * omega_n.cast<T>()))) * (C0 * down);
  const V3<T> pred = R.transpose() * up_end_in_start;
  const V3<T> u1 = C1 * down;
  for (int k = 0; k < 3; ++k) r[k] = T(w) * (pred[k] - u1[k]);
}
template <typename T>
M3<T> integrate(const GyroData::Motion& m, const T* G, const T* b) {
  M3<T> Gm;
  for (int k = 0; k < 9; ++k) Gm(k / 3, k % 3) = G[k];
  const V3<T> bv(b[0], b[1], b[2]);
  M3<T> R = M3<T>::Identity();
  for (size_t k = 0; k < m.w.size(); ++k) R = R * rot_exp(V3<T>(T(m.dt[k]) * (Gm * (m.w[k].cast<T>() - bv))));
  return R;
}
struct MotionTerm {  // the whole motion: G and b free
  const GyroData::Motion* m;
  Eigen::Vector3d omega_n;
  double w;
  template <typename T>
  bool operator()(const T* G, const T* b, const T* e0, const T* e1, T* r) const {
    motion_residual(integrate<T>(*m, G, b), e0, e1, omega_n, m->T, w, r);
    return true;
  }
};
struct FixedMotionTerm {  // G and b given: R integrated once
  Eigen::Matrix3d R;
  Eigen::Vector3d omega_n;
  double T_s, w;
  template <typename T>
  bool operator()(const T* e0, const T* e1, T* r) const {
    motion_residual(R.cast<T>().eval(), e0, e1, omega_n, T_s, w, r);
    return true;
  }
};

struct GyroParams {
  std::array<double, 9> G{};
  std::array<double, 3> b{};
  std::vector<std::array<double, 3>> e;  // roll, pitch, yaw per static
};

// Roll and pitch from the accelerometers' up, yaw from the corrected gyro's
// horizontal part (it reads Omega cos L north at rest).
void start_attitudes(const GyroData& d, GyroParams& p) {
  Eigen::Matrix3d Gm;
  for (int k = 0; k < 9; ++k) Gm(k / 3, k % 3) = p.G[k];
  p.e.resize(d.up.size());
  for (size_t i = 0; i < d.up.size(); ++i) {
    const Eigen::Vector3d& u = d.up[i];  // (sin p, -cos p sin r, -cos p cos r)
    const double roll = std::atan2(-u.y(), -u.z()), pitch = std::asin(std::clamp(u.x(), -1.0, 1.0));
    const double e_level[3] = {roll, pitch, 0.0};
    const Eigen::Vector3d c = c_n_b(e_level).transpose() * (Gm * (d.y_g[i] - Eigen::Vector3d(p.b.data())));
    p.e[i] = {roll, pitch, std::atan2(-c.y(), c.x())};
  }
}

ceres::Solver::Options tight() {
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 200;
  // Near the optimum Gauss-Newton converges quadratically: a relative change
  // of 1e-13 leaves the cost within far less of its minimum.
  so.function_tolerance = 1e-13;
  so.parameter_tolerance = so.gradient_tolerance = 1e-12;
  return so;
}

// Adds the static terms; the attitudes are the only other blocks.
void add_static_terms(const GyroData& d, GyroParams& p, ceres::Problem& pr, bool gyro_free) {
  const Eigen::Vector3d om = earth_rate_ned(d.lat);
  for (size_t i = 0; i < d.up.size(); ++i) {
    pr.AddResidualBlock(
        new ceres::AutoDiffCostFunction<UpTerm, 3, 3>(new UpTerm{d.up[i], d.g * std::sqrt(d.count[i]) / d.sigma_f}),
        nullptr, p.e[i].data());
    pr.AddResidualBlock(new ceres::AutoDiffCostFunction<EarthTerm, 3, 9, 3, 3>(
                            new EarthTerm{d.y_g[i], om, std::sqrt(d.count[i] * d.dt_mean) / d.N}),
                        nullptr, p.G.data(), p.b.data(), p.e[i].data());
  }
  if (!gyro_free) {
    pr.SetParameterBlockConstant(p.G.data());
    pr.SetParameterBlockConstant(p.b.data());
  }
}

// The cost (sum of squared weighted residuals, chi^2) of G, b with the
// attitudes at their optimum: the profile the estimator's (G, b) is judged on.
double profile_cost(const GyroData& d, GyroParams& p) {
  ceres::Problem pr;
  add_static_terms(d, p, pr, false);
  const Eigen::Vector3d om = earth_rate_ned(d.lat);
  for (const auto& m : d.motions) {
    pr.AddResidualBlock(new ceres::AutoDiffCostFunction<FixedMotionTerm, 3, 3, 3>(new FixedMotionTerm{
                            integrate<double>(m, p.G.data(), p.b.data()), om, m.T, 1.0 / (d.N * std::sqrt(m.T))}),
                        nullptr, p.e[m.i].data(), p.e[m.i + 1].data());
  }
  ceres::Solver::Summary sum;
  ceres::Solve(tight(), &pr, &sum);
  return 2.0 * sum.final_cost;
}

// The generic solve of the whole cost, every parameter free; returns chi^2.
double full_solve(const GyroData& d, GyroParams& p, ceres::Problem* keep = nullptr) {
  ceres::Problem local;
  ceres::Problem& pr = keep ? *keep : local;
  add_static_terms(d, p, pr, true);
  const Eigen::Vector3d om = earth_rate_ned(d.lat);
  for (const auto& m : d.motions) {
    pr.AddResidualBlock(new ceres::AutoDiffCostFunction<MotionTerm, 3, 9, 3, 3, 3>(
                            new MotionTerm{&m, om, 1.0 / (d.N * std::sqrt(m.T))}),
                        nullptr, p.G.data(), p.b.data(), p.e[m.i].data(), p.e[m.i + 1].data());
  }
  ceres::Solver::Summary sum;
  ceres::Solve(tight(), &pr, &sum);
  EXPECT_TRUE(sum.IsSolutionUsable()) << sum.message;
  return 2.0 * sum.final_cost;
}

GyroParams from_estimate(const TriadCalibration& c) {
  GyroParams p;
  for (int k = 0; k < 9; ++k) p.G[k] = c.matrix(k / 3, k % 3);
  for (int k = 0; k < 3; ++k) p.b[k] = c.bias[k];
  return p;
}
double sigma_of(const TriadCalibration& c, int k) { return k < 9 ? c.sigma_matrix(k / 3, k % 3) : c.sigma_bias[k - 9]; }
double& param(GyroParams& p, int k) { return k < 9 ? p.G[k] : p.b[k - 9]; }

struct Scene {
  double lat = 0.0;
  std::vector<ImuSample> s;
  MultiposOptions o;
  Unit unit;
};
Scene scene(uint64_t seed, int holds, double rate_hz, bool tactical) {
  std::mt19937_64 rng(seed);
  Scene sc;
  sc.lat = 48.0 * kPi / 180.0;
  sc.unit = draw_unit(rng, tactical);
  const Plan plan = draw_plan(rng, holds, 8.0, 20.0);
  sc.s = simulate(plan, sc.unit, sc.lat, rate_hz, seed + 1000);
  sc.o.g_mps2 = wgs84_gravity(sc.lat);
  sc.o.lat_rad = sc.lat;
  return sc;
}

// The estimator's (G, b) against the cost written out here: the profile
// cost along every parameter, and a generic Ceres solve of the whole cost.
TEST(OrientationFreeOptimum, NeitherPerturbationNorAGenericSolveLowersTheGyroCost) {
  const Scene sc = scene(31, 14, 50.0, true);
  const auto r = multipos_orientation_free(sc.s, sc.o);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_TRUE(r->gyro.fitted);
  ASSERT_EQ(r->statics.size(), 14u);
  const GyroData d = gyro_data(sc.s, *r, sc.lat, sc.o.g_mps2);
  ASSERT_EQ(d.motions.size(), 13u);
  // The weights are those this cost states (the estimator's noise estimates).
  EXPECT_NEAR(d.N, r->gyro_noise_radpsqrts, 1e-12 * d.N);
  EXPECT_NEAR(d.sigma_f, r->accel_noise_mps2, 1e-12 * d.sigma_f);
  GyroParams p0 = from_estimate(r->gyro);
  start_attitudes(d, p0);
  const double j0 = profile_cost(d, p0);
  const int dof = 2 * 13 + 2 * 14 - 12;
  EXPECT_EQ(r->gyro_dof, dof);
  // The estimator's chi^2 is this cost's: the same residuals, independently written.
  EXPECT_NEAR(r->gyro_chi2, j0, 1e-7 * j0);
  std::printf("gyro cost (chi^2) at the estimator's solution %.10g over %d degrees of freedom\n", j0, dof);
  // The cost is a chi^2 (noise-normalised): at the optimum, moving by eps
  // conditional sigmas along any direction raises it by eps^2. Along each
  // parameter, steps of 1 and 0.1 reported sigmas (relative 1e-4 and 1e-5 for
  // the matrix, 1e-2 and 1e-3 of the bias) on both sides: the fitted parabola puts the optimum
  // within 0.01 of that axis's sigma of the estimator, and no step lowers the
  // cost beyond round-off (the inner solves converge to 1e-16 relative).
  double worst_offset = 0.0;
  std::printf("reported sigmas: matrix %.2g to %.2g, bias %.2g to %.2g rad/s\n", r->gyro.sigma_matrix.minCoeff(),
              r->gyro.sigma_matrix.maxCoeff(), r->gyro.sigma_bias.minCoeff(), r->gyro.sigma_bias.maxCoeff());
  for (int k = 0; k < 12; ++k) {
    const double sg = sigma_of(r->gyro, k);
    ASSERT_TRUE(std::isfinite(sg) && sg > 0.0) << k;
    for (double f : {1.0, 0.1}) {
      double jpm[2];
      for (int side = 0; side < 2; ++side) {
        GyroParams p = p0;
        param(p, k) += (side ? -1.0 : 1.0) * f * sg;
        jpm[side] = profile_cost(d, p);
        EXPECT_GE(jpm[side], j0 - 1e-10 * j0) << "parameter " << k << " step " << (side ? -f : f) << " sigma";
      }
      const double h = f * sg, curv = (jpm[0] + jpm[1] - 2.0 * j0) / (2.0 * h * h),
                   grad = (jpm[0] - jpm[1]) / (2.0 * h);
      ASSERT_GT(curv, 0.0) << k;
      const double offset = std::abs(grad) / (2.0 * std::sqrt(curv));  // in sigmas of this axis
      // At 1 sigma the cost's cubic part (the model is not linear: headings,
      // the integration) skews the parabola by about 0.02; at 0.1 sigma by 100 times less.
      if (f == 0.1) {
        worst_offset = std::max(worst_offset, offset);
        EXPECT_LT(offset, 0.01) << "parameter " << k;
      }
    }
  }
  std::printf("largest distance of the optimum along one parameter: %.2g of its sigma\n", worst_offset);
  // The generic solve, from the estimator's solution and from starts 3 sigma
  // away (every parameter, random signs), the attitudes from the data. The
  // tolerance on the cost is 1e-4 in chi^2 units (0.01 sigma along the worst
  // direction), 2e-6 of the cost here: far above round-off, far below
  // anything the noise could tell apart.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n01(0.0, 1.0);
  for (int start = 0; start < 3; ++start) {
    GyroParams p = from_estimate(r->gyro);
    if (start > 0) {
      for (int k = 0; k < 12; ++k) param(p, k) += 3.0 * sigma_of(r->gyro, k) * (n01(rng) > 0 ? 1.0 : -1.0);
      start_attitudes(d, p);
    } else {
      p.e = p0.e;  // the attitudes of the profile's optimum
    }
    const double j = full_solve(d, p);
    std::printf("generic solve from start %d: chi^2 %.10g (estimator %.10g)\n", start, j, j0);
    EXPECT_GE(j, j0 - 1e-4) << start;
    double worst = 0.0;
    for (int k = 0; k < 12; ++k) {
      const double e = std::abs(param(p, k) - (k < 9 ? r->gyro.matrix(k / 3, k % 3) : r->gyro.bias[k - 9]));
      worst = std::max(worst, e / sigma_of(r->gyro, k));
    }
    std::printf("  back to the estimator's parameters within %.2g sigma\n", worst);
    EXPECT_LT(worst, 0.02) << start;
  }
}

// Ten intervals, the fewest accepted: the accelerometers keep 10 - 9 = 1
// degree of freedom, the gyros 2 * 9 motions + 2 * 10 - 12 = 26; the sigmas
// are the residual variance over those times the inverse normal matrix of
// each cost, both written out here.
TEST(OrientationFreeDegreesOfFreedom, TenIntervalsLeaveTheRightCountAndTheSigmasFollow) {
  const Scene sc = scene(41, 10, 50.0, true);
  const auto r = multipos_orientation_free(sc.s, sc.o);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->statics.size(), 10u);
  ASSERT_EQ(r->motions_used, 9u);
  EXPECT_EQ(r->accel_dof, 1);
  EXPECT_EQ(r->gyro_dof, 26);
  // Accelerometers: residual r_i = |L (y_i - b)| - g, L lower triangular
  // (t0; t1 t2; t3 t4 t5); analytic Jacobian in (b, t).
  const GyroData d = gyro_data(sc.s, *r, sc.lat, sc.o.g_mps2);
  Eigen::MatrixXd J(10, 9);
  // Also the derivative of each interval's calibrated up u = c / |c|,
  // c = L (y - b), in the same parameters (the gyro cost's up terms use it).
  std::vector<Eigen::Matrix<double, 3, 9>> dup_da;
  double ss = 0.0;
  const int idx[6][2] = {{0, 0}, {1, 0}, {1, 1}, {2, 0}, {2, 1}, {2, 2}};
  for (size_t i = 0; i < r->statics.size(); ++i) {
    Eigen::Vector3d ma = Eigen::Vector3d::Zero();
    for (size_t k = r->statics[i].begin; k < r->statics[i].end; ++k) ma += sc.s[k].f_b_mps2;
    const Eigen::Vector3d x = ma / static_cast<double>(r->statics[i].size()) - r->accel.bias;
    const Eigen::Vector3d c = r->accel.matrix * x, u = c.normalized();
    ss += std::pow(c.norm() - sc.o.g_mps2, 2);
    const auto row = static_cast<Eigen::Index>(i);
    J.block<1, 3>(row, 0) = -(u.transpose() * r->accel.matrix);
    for (int k = 0; k < 6; ++k) J(row, 3 + k) = u[idx[k][0]] * x[idx[k][1]];
    const Eigen::Matrix3d P = (Eigen::Matrix3d::Identity() - u * u.transpose()) / c.norm();
    Eigen::Matrix<double, 3, 9> dc = Eigen::Matrix<double, 3, 9>::Zero();
    dc.leftCols<3>() = -r->accel.matrix;
    for (int k = 0; k < 6; ++k) dc(idx[k][0], 3 + k) = x[idx[k][1]];
    dup_da.push_back(P * dc);
  }
  const Eigen::MatrixXd JtJa_inv = (J.transpose() * J).inverse();
  const Eigen::MatrixXd Ca = JtJa_inv * (ss / 1.0);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(r->accel.sigma_bias[i], std::sqrt(Ca(i, i)), 1e-5 * std::sqrt(Ca(i, i))) << i;
  EXPECT_NEAR(r->accel.sigma_matrix(2, 1), std::sqrt(Ca(7, 7)), 1e-5 * std::sqrt(Ca(7, 7)));
  // Gyros: the whole cost solved here, its Jacobian at the optimum.
  GyroParams p = from_estimate(r->gyro);
  start_attitudes(d, p);
  ceres::Problem pr;
  const double chi2 = full_solve(d, p, &pr);
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = {p.G.data(), p.b.data()};
  for (auto& e : p.e) eo.parameter_blocks.push_back(e.data());
  ceres::CRSMatrix crs;
  pr.Evaluate(eo, nullptr, nullptr, nullptr, &crs);
  Eigen::MatrixXd Jg = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int row = 0; row < crs.num_rows; ++row)
    for (int q = crs.rows[row]; q < crs.rows[row + 1]; ++q) Jg(row, crs.cols[q]) = crs.values[q];
  // The accelerometer calibration's errors carried through the up terms
  // (rows 6 i .. 6 i + 2: each static adds its up term, then its earth-rate
  // term): dx/da = -(Jg^T Jg)^-1 Jg^T Ja, Ja = -weight du/da; the
  // accelerometers' variance the larger of their residuals' and their noise's.
  Eigen::MatrixXd Ja = Eigen::MatrixXd::Zero(crs.num_rows, 9);
  double s2a_noise = 0.0;
  for (size_t i = 0; i < r->statics.size(); ++i) {
    const double w = d.g * std::sqrt(d.count[i]) / d.sigma_f;
    Ja.block(static_cast<Eigen::Index>(6 * i), 0, 3, 9) = -w * dup_da[i];
    s2a_noise += d.sigma_f * d.sigma_f / d.count[i] / static_cast<double>(r->statics.size());
  }
  const Eigen::MatrixXd Hinv = (Jg.transpose() * Jg).inverse();
  const Eigen::MatrixXd dxda = -(Hinv * (Jg.transpose() * Ja));
  const Eigen::MatrixXd Ca_full = JtJa_inv * std::max(ss / 1.0, s2a_noise);
  // The accelerometers' errors leave (I - P) Ja da in the weighted residuals
  // (P = Jg Hinv Jg^T): their expected share of chi^2 is tr(Mr Ca_full Mr^T),
  // carried by the second term, so the variance factor is what is left.
  const Eigen::MatrixXd Mr = Ja - Jg * (Hinv * (Jg.transpose() * Ja));
  const double chi2_accel = (Mr * Ca_full * Mr.transpose()).trace();
  EXPECT_NEAR(r->gyro_chi2_accel, chi2_accel, 1e-3 * chi2_accel);
  const double s2 = std::max(1.0, (chi2 - chi2_accel) / 26.0);
  EXPECT_NEAR(r->gyro_variance_factor, s2, 1e-3 * s2);
  const Eigen::MatrixXd Cg = Hinv * s2 + dxda * Ca_full * dxda.transpose();
  std::printf("10 intervals: chi^2 %.4g over 26 degrees of freedom, %.4g of it the accelerometers' (factor %.4g)\n",
              chi2, chi2_accel, s2);
  for (int k = 0; k < 12; ++k) {
    const double want = std::sqrt(Cg(k, k));
    EXPECT_NEAR(sigma_of(r->gyro, k), want, 2e-3 * want) << k;
  }
}

// Monte Carlo over the simulator above (each run its own unit, attitudes,
// turns and noise): per parameter the RMS error, the mean reported sigma
// and the coverage of the 1- and 2-sigma intervals. The gyros are calibrated
// into the accelerometers' frame (the norm calibration fixes it), so the
// truth is taken in the estimated one: G_true' = (L_hat L_true^-1) G_true.

// A unit's grade at realistic values (1-sigma over units; turn-on biases
// and drift as the data sheets state them).
struct Grade {
  double arw_degpsqrth, vrw_mpspsqrth;      // white noise
  double gyro_bias_degph, accel_bias_mps2;  // turn-on
  double gyro_matrix, accel_matrix;         // scale factor and misalignment
  double gm_gyro_degph, gm_gyro_tau_s, gm_accel_mps2, gm_accel_tau_s;
};
// ADIS16488 class: 0.3 deg/sqrt(h), 0.029 m/s/sqrt(h), turn-on bias 0.05
// deg/s and 5 mg, scale and misalignment 2e-3, in-run drift 5 deg/h and 0.1 mg.
constexpr Grade kMems{0.3, 0.029, 180.0, 5e-3 * 9.8, 2e-3, 2e-3, 5.0, 300.0, 1e-4 * 9.8, 300.0};
// Tactical (fibre-optic gyro class): 0.05 deg/sqrt(h), 0.02 m/s/sqrt(h),
// turn-on bias 10 deg/h and 1 mg, 500 ppm, drift 0.5 deg/h and 20 micro-g.
constexpr Grade kTactical{0.05, 0.02, 10.0, 1e-3 * 9.8, 5e-4, 5e-4, 0.5, 600.0, 2e-5 * 9.8, 600.0};

Unit draw_unit(std::mt19937_64& rng, const Grade& gr) {
  std::normal_distribution<double> n01(0.0, 1.0);
  Unit u;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      u.G(i, j) += gr.gyro_matrix * n01(rng);
      if (j <= i) u.L(i, j) += gr.accel_matrix * n01(rng);
    }
    u.b_g[i] = gr.gyro_bias_degph * kDegPerHour * n01(rng);
    u.b_a[i] = gr.accel_bias_mps2 * n01(rng);
  }
  u.arw_radpsqrts = gr.arw_degpsqrth * kPi / 180.0 / 60.0;
  u.vrw_mpspsqrts = gr.vrw_mpspsqrth / 60.0;
  u.gm_gyro_radps = gr.gm_gyro_degph * kDegPerHour;
  u.gm_gyro_tau_s = gr.gm_gyro_tau_s;
  u.gm_accel_mps2 = gr.gm_accel_mps2;
  u.gm_accel_tau_s = gr.gm_accel_tau_s;
  return u;
}

struct McConfig {
  int runs = 100;
  int holds = 12;
  // 20 Hz and slow turns of 10 s keep 100 runs short under the sanitizers;
  // the simulator's increments are exact at any rate.
  double hold_s = 8.0, slow_s = 10.0, rate_hz = 20.0;
  Grade grade = kTactical;
  uint64_t seed = 5000;
};

std::array<testutil::SigmaTally, 12> monte_carlo(const McConfig& c) {
  std::array<testutil::SigmaTally, 12> st{};
  std::array<double, 12> s4{};  // sum of sigma^4: the ratio's own scatter below
  double chi2_per_dof = 0.0, chi2_accel_per_dof = 0.0, factor = 0.0;
  for (int run = 0; run < c.runs; ++run) {
    const uint64_t seed = testutil::mc_seed(c.seed) + static_cast<uint64_t>(run);
    std::mt19937_64 rng(seed);
    Scene sc;
    sc.lat = 48.0 * kPi / 180.0;
    sc.unit = draw_unit(rng, c.grade);
    const Plan plan = draw_plan(rng, c.holds, c.hold_s, c.slow_s);
    Eigen::Vector3d b_g_mean;
    sc.s = simulate(plan, sc.unit, sc.lat, c.rate_hz, seed + 1000, &b_g_mean);
    sc.o.g_mps2 = wgs84_gravity(sc.lat);
    sc.o.lat_rad = sc.lat;
    const auto r = multipos_orientation_free(sc.s, sc.o);
    EXPECT_TRUE(r) << run << ": " << r.error().message;
    if (!r) continue;
    EXPECT_TRUE(r->gyro.fitted) << run;
    chi2_per_dof += r->gyro_chi2 / r->gyro_dof / c.runs;
    chi2_accel_per_dof += r->gyro_chi2_accel / r->gyro_dof / c.runs;
    factor += r->gyro_variance_factor / c.runs;
    // The truth in the body frame of the accelerometer convention (L lower
    // triangular): the sigmas carry the accelerometer calibration's errors.
    const Eigen::Matrix3d& Gt = sc.unit.G;
    for (int k = 0; k < 12; ++k) {
      const double e = k < 9 ? r->gyro.matrix(k / 3, k % 3) - Gt(k / 3, k % 3) : r->gyro.bias[k - 9] - b_g_mean[k - 9];
      const double s = sigma_of(r->gyro, k);
      EXPECT_TRUE(std::isfinite(s) && s > 0.0) << run << " parameter " << k;
      if (std::isfinite(s) && s > 0.0) {
        st[static_cast<size_t>(k)].add(e, s);
        s4[static_cast<size_t>(k)] += s * s * s * s;
      }
    }
  }
  std::printf("mean gyro chi^2 / dof %.3f, of it the accelerometers' %.3f; mean variance factor %.3f\n", chi2_per_dof,
              chi2_accel_per_dof, factor);
  const char* names[12] = {"G00", "G01", "G02", "G10", "G11", "G12", "G20", "G21", "G22", "b_x", "b_y", "b_z"};
  for (int k = 0; k < 12; ++k) {
    // Biases in deg/h, the matrix dimensionless.
    const testutil::SigmaTally& t = st[static_cast<size_t>(k)];
    testutil::print_tally(names[k], t, k < 9 ? 1.0 : kDegPerHour, k < 9 ? "" : "deg/h");
    // Were every sigma right (Gaussian errors of exactly these sigmas), the
    // ratio to RMS sigma would still scatter from draw to draw by
    // sqrt(2 E[s^4]) / (2 sqrt(n) E[s^2]) (sum s_i^2 z_i^2 over sum s_i^2:
    // the sigmas' own spread moves both sums alike): widely where a few
    // runs of large sigma carry the sum (the plans' geometry varies).
    const double m2 = t.rms_sigma() * t.rms_sigma(), m4 = s4[static_cast<size_t>(k)] / t.n();
    std::printf("%-34s ratio's own scatter for right sigmas %.3f\n", "",
                std::sqrt(2.0 * m4) / (2.0 * std::sqrt(t.n()) * m2));
  }
  return st;
}

// Per parameter: RMS error over mean sigma within 0.8-1.25, and the
// coverage of the 1- and 2-sigma intervals within 3 binomial sigmas of
// 68.3 % and 95.4 % over 100 runs (54-82 %, at least 89 %). Not the ratio
// to RMS sigma, nor RMS z: on this unit's spread of sigmas over the runs no
// one of the three holds the band on every draw (docs/estimation.md has
// three draws of each; the tactical matrix sigmas are a few per cent
// conservative on average, RMS z 0.77-1.05). The ratio to RMS sigma
// scatters by itself, for right sigmas, by 0.09-0.33 on the matrix (printed
// beside each parameter), so 0.8-1.25 is not a band right sigmas keep.
// All three are printed.
void expect_calibrated(const std::array<testutil::SigmaTally, 12>& st) {
  for (int k = 0; k < 12; ++k) {
    const std::string what = "parameter " + std::to_string(k);
    const testutil::SigmaTally& t = st[static_cast<size_t>(k)];
    ASSERT_GT(t.n(), 0) << what;
    EXPECT_GT(t.ratio_to_mean_sigma(), 0.8) << what;
    EXPECT_LT(t.ratio_to_mean_sigma(), 1.25) << what;
    testutil::expect_gaussian_coverage(what, t);
  }
}

// 100 tactical units (realistic turn-on biases, scale factors and
// misalignments, Gauss-Markov drift of both triads), 12 holds of 8 s, the
// default path: every weight from the noise the estimator finds in the data.
TEST(OrientationFreeMonteCarlo, TacticalGyroSigmasMatchTheErrors) {
  McConfig c;
  c.grade = kTactical;
  expect_calibrated(monte_carlo(c));
}

// The same with MEMS units (ADIS16488 class): a static mean's noise (6 deg/h
// over 8 s) is comparable with the horizontal earth rate (10 deg/h at 48 deg),
// so each hold's heading is uncertain by about 0.7 rad. It enters the fit
// only through the earth's turn during the motions (Omega cos L T, 5e-4 rad
// over a slow turn): the sigmas hold there too (docs/estimation.md has the
// figures). Its large biases make each fit iterate longer: about 40 s under
// ASan for 100 runs (the tactical one 15 s).
TEST(OrientationFreeMonteCarlo, MemsGyroSigmasMatchTheErrors) {
  McConfig c;
  c.grade = kMems;
  expect_calibrated(monte_carlo(c));
}

}  // namespace
}  // namespace ratebench::estimation
