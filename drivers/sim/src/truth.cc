#include "ratebench/drivers_sim/truth.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <numbers>

#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"

namespace ratebench::sim {

double Site::gravity_mps2() const { return g_mps2 > 0.0 ? g_mps2 : earth::normal_gravity_mps2(lat_rad, height_m); }

Scenario::Scenario(const Eigen::Matrix3d& C_n_b0, std::vector<Segment> segments) : segments_(std::move(segments)) {
  Eigen::Matrix3d C = C_n_b0;
  double t = 0.0;
  for (const Segment& s : segments_) {
    assert(s.duration_s > 0.0);
    start_s_.push_back(t);
    C_n_b_start_.push_back(C);
    if (s.kind == Segment::Kind::kTurn)
      C = C * Eigen::AngleAxisd(s.angle_rad, s.axis_b.normalized()).toRotationMatrix();
    t += s.duration_s;
  }
  duration_s_ = t;
  // One sentinel: the attitude after the last segment.
  start_s_.push_back(t);
  C_n_b_start_.push_back(C);
}

size_t Scenario::segment_at(double t_s) const {
  if (segments_.empty()) return 0;
  const auto it = std::upper_bound(start_s_.begin(), start_s_.end() - 1, t_s);
  const size_t i = static_cast<size_t>(it - start_s_.begin());
  return std::min(i == 0 ? 0 : i - 1, segments_.size() - 1);
}

double Scenario::turned_rad(size_t i, double tau_s) const {
  const Segment& s = segments_[i];
  if (s.kind != Segment::Kind::kTurn) return 0.0;
  const double x = std::clamp(tau_s / s.duration_s, 0.0, 1.0);
  return s.angle_rad * (x - std::sin(2.0 * std::numbers::pi * x) / (2.0 * std::numbers::pi));
}

Eigen::Matrix3d Scenario::C_n_b(double t_s) const {
  if (segments_.empty()) return C_n_b_start_.front();
  if (t_s >= duration_s_) return C_n_b_start_.back();
  const size_t i = segment_at(t_s);
  const Segment& s = segments_[i];
  if (s.kind == Segment::Kind::kHold) return C_n_b_start_[i];
  return C_n_b_start_[i] *
         Eigen::AngleAxisd(turned_rad(i, t_s - start_s_[i]), s.axis_b.normalized()).toRotationMatrix();
}

namespace {

TriadErrors triad(double bias, double turn_on, double gm_sigma, double gm_tau, double white, double scale,
                  double misalign) {
  TriadErrors e;
  e.bias = Eigen::Vector3d(bias, -0.7 * bias, 0.4 * bias);
  e.turn_on_sigma.setConstant(turn_on);
  e.gm_sigma.setConstant(gm_sigma);
  e.gm_tau_s.setConstant(gm_tau);
  e.white.setConstant(white);
  e.M << scale, misalign, -0.5 * misalign, -0.8 * misalign, -0.6 * scale, 0.3 * misalign, 0.6 * misalign,
      -0.2 * misalign, 0.9 * scale;
  return e;
}

}  // namespace

ImuErrorModel ImuErrorModel::perfect() { return {}; }

ImuErrorModel ImuErrorModel::navigation() {
  using namespace units;
  ImuErrorModel m;
  m.gyro = triad(degph_to_radps(0.003), degph_to_radps(0.002), degph_to_radps(0.001), 3600.0, deg_to_rad(0.002) / 60.0,
                 5e-6, 2e-6);
  m.accel = triad(ug_to_mps2(25), ug_to_mps2(10), ug_to_mps2(5), 3600.0, ug_to_mps2(10), 2e-5, 5e-6);
  return m;
}

ImuErrorModel ImuErrorModel::tactical() {
  using namespace units;
  ImuErrorModel m;
  m.gyro =
      triad(degph_to_radps(1.0), degph_to_radps(0.5), degph_to_radps(0.05), 750.0, deg_to_rad(0.05) / 60.0, 1e-4, 5e-5);
  m.accel = triad(ug_to_mps2(300), ug_to_mps2(100), ug_to_mps2(20), 300.0, ug_to_mps2(50), 2e-4, 1e-4);
  return m;
}

ImuErrorModel ImuErrorModel::mems() {
  using namespace units;
  ImuErrorModel m;
  m.gyro =
      triad(degph_to_radps(30.0), degph_to_radps(10.0), degph_to_radps(3.0), 300.0, deg_to_rad(0.3) / 60.0, 2e-3, 1e-3);
  m.accel = triad(ug_to_mps2(2000), ug_to_mps2(500), ug_to_mps2(100), 300.0, ug_to_mps2(150), 3e-3, 1e-3);
  return m;
}

bool ImuErrorModel::by_grade(const std::string& grade, ImuErrorModel* model) {
  if (grade == "nav" || grade == "navigation") {
    *model = navigation();
  } else if (grade == "tactical") {
    *model = tactical();
  } else if (grade == "mems") {
    *model = mems();
  } else if (grade == "perfect") {
    *model = perfect();
  } else {
    return false;
  }
  return true;
}

ImuErrorProcess::ImuErrorProcess(const ImuErrorModel& model, double dt_s, uint64_t seed)
    : model_(model), dt_s_(dt_s), rng_(seed) {
  power_on();
}

void ImuErrorProcess::power_on() {
  for (int i = 0; i < 3; ++i) {
    gyro_on_[i] = model_.gyro.turn_on_sigma[i] * unit_(rng_);
    accel_on_[i] = model_.accel.turn_on_sigma[i] * unit_(rng_);
    // The drift starts from its stationary distribution.
    gyro_gm_[i] = model_.gyro.gm_sigma[i] * unit_(rng_);
    accel_gm_[i] = model_.accel.gm_sigma[i] * unit_(rng_);
  }
}

Eigen::Vector3d ImuErrorProcess::corrupt(const TriadErrors& e, const Eigen::Vector3d& x, const Eigen::Vector3d& on,
                                         Eigen::Vector3d& gm) {
  Eigen::Vector3d y = (Eigen::Matrix3d::Identity() + e.M) * x + e.bias + on + gm;
  for (int i = 0; i < 3; ++i) {
    y[i] += e.white[i] / std::sqrt(dt_s_) * unit_(rng_);
    if (e.gm_sigma[i] > 0.0) {
      const double phi = std::exp(-dt_s_ / e.gm_tau_s[i]);
      gm[i] = phi * gm[i] + e.gm_sigma[i] * std::sqrt(1.0 - phi * phi) * unit_(rng_);
    }
    if (e.quantum > 0.0) y[i] = e.quantum * std::round(y[i] / e.quantum);
  }
  return y;
}

Eigen::Vector3d true_omega_b_radps(const Eigen::Matrix3d& C0, const Eigen::Matrix3d& C1, double dt_s, double lat_rad) {
  const Eigen::AngleAxisd turned(C0.transpose() * C1);  // body rotation over the interval
  // The earth's rate in body axes at the interval's middle attitude.
  const Eigen::Matrix3d C_mid = C0 * Eigen::AngleAxisd(0.5 * turned.angle(), turned.axis()).toRotationMatrix();
  return turned.axis() * turned.angle() / dt_s + C_mid.transpose() * earth::earth_rate_n_radps(lat_rad);
}

ImuSimulator::ImuSimulator(const Site& site, const Scenario& scenario, const ImuErrorModel& model, double rate_hz,
                           uint64_t seed)
    : site_(site),
      scenario_(scenario),
      errors_(model, 1.0 / rate_hz, seed),
      n_(static_cast<size_t>(std::floor(scenario.duration_s() * rate_hz + 1e-9))) {}

void ImuSimulator::power_on() {
  k_ = 0;
  errors_.power_on();
}

Eigen::Vector3d ImuSimulator::true_omega_b_radps(double t0_s, double t1_s) const {
  const Eigen::Matrix3d C0 = scenario_.C_n_b(t0_s);
  const Eigen::Matrix3d C1 = scenario_.C_n_b(t1_s);
  const Eigen::AngleAxisd turned(C0.transpose() * C1);  // body rotation over the interval
  const Eigen::Matrix3d C_mid = scenario_.C_n_b(0.5 * (t0_s + t1_s));
  return turned.axis() * turned.angle() / (t1_s - t0_s) + C_mid.transpose() * earth::earth_rate_n_radps(site_.lat_rad);
}

Eigen::Vector3d ImuSimulator::true_f_b_mps2(double t_s) const {
  return -(scenario_.C_n_b(t_s).transpose() * earth::gravity_n_mps2(site_.gravity_mps2()));
}

ImuSample ImuSimulator::next() {
  assert(!done());
  ImuSample s;
  ++k_;
  const double dt = errors_.dt_s();
  s.t_s = static_cast<double>(k_) * dt;
  s.counter = static_cast<uint32_t>(k_);
  s.omega_b_radps = errors_.gyro(true_omega_b_radps(s.t_s - dt, s.t_s));
  s.f_b_mps2 = errors_.accel(true_f_b_mps2(s.t_s));
  s.temp_c = 25.0;
  return s;
}

std::vector<ImuSample> ImuSimulator::all() {
  std::vector<ImuSample> out;
  out.reserve(n_ - k_);
  while (!done()) out.push_back(next());
  return out;
}

}  // namespace ratebench::sim
