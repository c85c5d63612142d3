#pragma once
// The simulated lab's truth model: what the IMU on the table really does
// (Scenario) kept apart from what its sensors make of it (ImuErrorModel and
// ImuSimulator), as GTSAM separates Scenario from ScenarioRunner. Every
// simulated instrument and every estimation test draws from this one model.
//
// Motion: the IMU sits at the table's centre (no lever arm, so no centripetal
// force) and is stationary in NED apart from the scripted rotations: holds of
// a fixed attitude and smooth turns about a body axis. A turn follows
//   theta(tau) = A (tau/T - sin(2 pi tau/T) / (2 pi)),  0 <= tau <= T,
// whose rate starts and ends at zero, like a real table's move.
//
// Sensor model, per triad (gyro, accelerometer):
//   y = (I + M) x + b + b_on + m(t) + w + quantisation
// x the true rate or specific force, M scale factor (diagonal) and
// misalignment (off-diagonal), b the constant bias, b_on a turn-on bias drawn
// anew at every power-up, m a first-order Gauss-Markov drift
// (sigma, tau), w white noise of density `white` (rad/s/sqrt(Hz) = rad/sqrt(s)
// for gyros, m/s^2/sqrt(Hz) for accelerometers). A gyro sample at t is the
// mean rate over (t - dt, t], as an integrating gyro reports it.

#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "ratebench/core/samples.h"

namespace ratebench::sim {

struct Site {
  double lat_rad = 0.0;
  double height_m = 0.0;
  double g_mps2 = 0.0;  // 0: WGS-84 normal gravity at lat and height
  double gravity_mps2() const;
};

struct Segment {
  enum class Kind { kHold, kTurn };
  Kind kind = Kind::kHold;
  double duration_s = 0.0;
  Eigen::Vector3d axis_b = Eigen::Vector3d::UnitZ();  // turn axis, body frame
  double angle_rad = 0.0;                             // signed, right-handed
  std::string label;                                  // CSV pos label of the segment

  static Segment hold(double duration_s, std::string label = {}) {
    return {Kind::kHold, duration_s, Eigen::Vector3d::UnitZ(), 0.0, std::move(label)};
  }
  static Segment turn(double duration_s, const Eigen::Vector3d& axis_b, double angle_rad, std::string label = {}) {
    return {Kind::kTurn, duration_s, axis_b, angle_rad, std::move(label)};
  }
};

// Attitude history: an initial C_n_b and a sequence of holds and turns.
class Scenario {
 public:
  Scenario(const Eigen::Matrix3d& C_n_b0, std::vector<Segment> segments);
  double duration_s() const { return duration_s_; }
  Eigen::Matrix3d C_n_b(double t_s) const;
  const std::vector<Segment>& segments() const { return segments_; }
  // Index of the segment active at t (the last one past the end).
  size_t segment_at(double t_s) const;
  // Angle turned within segment i by its local time tau.
  double turned_rad(size_t i, double tau_s) const;

 private:
  std::vector<Segment> segments_;
  std::vector<double> start_s_;
  std::vector<Eigen::Matrix3d> C_n_b_start_;
  double duration_s_ = 0.0;
};

struct TriadErrors {
  Eigen::Vector3d bias = Eigen::Vector3d::Zero();
  Eigen::Vector3d turn_on_sigma = Eigen::Vector3d::Zero();
  Eigen::Vector3d gm_sigma = Eigen::Vector3d::Zero();
  Eigen::Vector3d gm_tau_s = Eigen::Vector3d::Constant(1000.0);
  Eigen::Vector3d white = Eigen::Vector3d::Zero();
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();  // scale factor and misalignment
  double quantum = 0.0;                         // output resolution, 0 = none
};

struct ImuErrorModel {
  TriadErrors gyro;   // rad/s
  TriadErrors accel;  // m/s^2

  static ImuErrorModel perfect();
  // A navigation-grade ring-laser IMU: 0.003 deg/h, 0.002 deg/sqrt(h), 25 ug.
  static ImuErrorModel navigation();
  // A tactical-grade unit of the paper's class: 1 deg/h, 0.05 deg/sqrt(h), 300 ug.
  static ImuErrorModel tactical();
  // Consumer/industrial MEMS: 30 deg/h, 0.3 deg/sqrt(h), 2 mg.
  static ImuErrorModel mems();
  // By grade name: "nav" (or "navigation"), "tactical", "mems", "perfect";
  // false for anything else.
  static bool by_grade(const std::string& grade, ImuErrorModel* model);
};

// The sensor half of the truth model: turns true rates and specific forces
// into what the IMU reports, with its own seeded random state. Shared by the
// scripted ImuSimulator and the simulated lab's live IMU.
class ImuErrorProcess {
 public:
  ImuErrorProcess(const ImuErrorModel& model, double dt_s, uint64_t seed);
  // Draws a new turn-on bias and restarts the drift, as a power cycle does.
  void power_on();
  Eigen::Vector3d gyro(const Eigen::Vector3d& omega_b_radps) {
    return corrupt(model_.gyro, omega_b_radps, gyro_on_, gyro_gm_);
  }
  Eigen::Vector3d accel(const Eigen::Vector3d& f_b_mps2) {
    return corrupt(model_.accel, f_b_mps2, accel_on_, accel_gm_);
  }
  Eigen::Vector3d gyro_turn_on_bias() const { return model_.gyro.bias + gyro_on_; }
  Eigen::Vector3d accel_turn_on_bias() const { return model_.accel.bias + accel_on_; }
  // The parts of the current turn-on: the draw alone (without the constant
  // bias) and the Gauss-Markov drift's present value.
  const Eigen::Vector3d& gyro_turn_on_draw() const { return gyro_on_; }
  const Eigen::Vector3d& accel_turn_on_draw() const { return accel_on_; }
  const Eigen::Vector3d& gyro_drift() const { return gyro_gm_; }
  const Eigen::Vector3d& accel_drift() const { return accel_gm_; }
  const ImuErrorModel& model() const { return model_; }
  double dt_s() const { return dt_s_; }

 private:
  Eigen::Vector3d corrupt(const TriadErrors& e, const Eigen::Vector3d& x, const Eigen::Vector3d& on,
                          Eigen::Vector3d& gm);
  ImuErrorModel model_;
  double dt_s_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> unit_{0.0, 1.0};
  Eigen::Vector3d gyro_on_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_on_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_gm_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_gm_ = Eigen::Vector3d::Zero();
};

// True (error-free) gyro reading over (t0, t1] between two attitudes: the
// mean body rate of the rotation plus the earth's rate, in body axes.
Eigen::Vector3d true_omega_b_radps(const Eigen::Matrix3d& C_n_b0, const Eigen::Matrix3d& C_n_b1, double dt_s,
                                   double lat_rad);

// Streams IMU samples of a scenario. Seeded: the same seed gives the same
// samples, turn-on biases included.
class ImuSimulator {
 public:
  ImuSimulator(const Site& site, const Scenario& scenario, const ImuErrorModel& model, double rate_hz, uint64_t seed);
  // Draws a new turn-on bias and restarts the drift, as a power cycle does.
  void power_on();
  bool done() const { return k_ >= n_; }
  ImuSample next();
  std::vector<ImuSample> all();

  double dt_s() const { return errors_.dt_s(); }
  size_t samples() const { return n_; }
  // Truth at the current turn-on: total gyro and accelerometer bias.
  Eigen::Vector3d gyro_turn_on_bias() const { return errors_.gyro_turn_on_bias(); }
  Eigen::Vector3d accel_turn_on_bias() const { return errors_.accel_turn_on_bias(); }
  // True (error-free) gyro and accelerometer readings at sample time t.
  Eigen::Vector3d true_omega_b_radps(double t0_s, double t1_s) const;
  Eigen::Vector3d true_f_b_mps2(double t_s) const;

 private:
  Site site_;
  Scenario scenario_;
  ImuErrorProcess errors_;
  size_t n_;
  size_t k_ = 0;
};

}  // namespace ratebench::sim
