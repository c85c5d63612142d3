#pragma once
// The simulated lab: one truth model behind every simulated instrument, each
// speaking its real wire protocol on loopback or a pseudo-terminal.
//   table   Modbus TCP, Modbus RTU (pty) and the ASCII dialect (TCP or pty),
//           all over one TableKinematics
//   IMU     KVH- or STIM-style frames, streamed while the relay is on (an
//           identification frame first at every power-up); its
//           attitude follows the table (base heading and tilt, outer then
//           inner axis, mounting), a new turn-on bias at every power-up
//   level   Nivel210 request/answer or BEI stream, on the inner axis's plate
//   power   a coil on a Modbus TCP I/O module, switching the IMU
// Time is a ScaledClock (`speed` times the wall clock), shared with clients
// through the bench file. Faults (faults.h) are applied on that clock. The
// same class runs in-process for fast unit tests and behind `ratebench sim`.
//
// Truth. With `truth_out` set, the lab writes what it really is as JSON
// (docs/simulated-lab.md lists every key and unit): the site, the table's
// heading and base tilt, the IMU's mounting, its error model, and for every
// power-up the bench time and the turn-on biases drawn. It writes the file
// whole and renames it into place, at start, at every power-up (from the IMU
// thread, right after the draw and before that turn-on's first frame, so a
// client that has a frame of a turn-on finds it in the file), at every
// remount, and at stop (marked complete).

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "ratebench/core/clock.h"
#include "ratebench/drivers/stream_instruments.h"
#include "ratebench/drivers_sim/endpoint.h"
#include "ratebench/drivers_sim/faults.h"
#include "ratebench/drivers_sim/modbus_server.h"
#include "ratebench/drivers_sim/sim_ascii_table.h"
#include "ratebench/drivers_sim/sim_modbus_table.h"
#include "ratebench/drivers_sim/table_kinematics.h"
#include "ratebench/drivers_sim/truth.h"

namespace ratebench::sim {

struct SimLabOptions {
  uint64_t seed = 1;
  double speed = 50.0;
  // Paced (core/clock.h): `speed` is the most, and the lab slows its clock
  // when the machine cannot keep up. Only for a lab whose clients share its
  // clock() in-process (`ratebench run --sim`): a paced clock's origin in
  // the bench file means nothing to another process.
  bool paced = false;
  int axes = 2;                           // 1: azimuth only; 2: azimuth on a tilt (outer) axis
  LinkKind serial_link = LinkKind::kTcp;  // where the IMU, the level and the ASCII table serve
  drivers::ImuFormat imu_format = drivers::ImuFormat::kKvh;
  double imu_rate_hz = 400.0;
  ImuErrorModel imu_model = ImuErrorModel::tactical();
  std::string imu_grade = "tactical";  // the model's name in the truth file ("" : custom)
  bool level_bei = false;              // false: Nivel210 request/answer
  double latitude_deg = 47.92;
  double height_m = 250.0;
  double table_heading_deg = 30.0;                // heading of the plate's x axis at table zero
  Eigen::Vector2d base_tilt_deg{0.012, -0.008};   // roll, pitch of the table base
  Eigen::Vector3d mount_deg{0.02, -0.015, 0.05};  // IMU on the plate: roll, pitch, yaw
  Eigen::Vector2d level_bias_deg{0.002, -0.003};
  double level_noise_deg = 0.0005;
  double imu_boot_s = 0.5;  // from power-on to the first frame
  // What the IMU sends in its identification frame at every power-on, and
  // what the level answers to an identification request.
  drivers::Identity imu_identity{"RB-SIM-IMU", "SIM-0001", "1.0"};
  drivers::Identity level_identity{"RB-SIM-NIVEL", "SIM-L001", "1.0"};
  std::vector<Fault> faults;
  std::string truth_out;  // the truth file (JSON); empty: none
};

// Which table front end the bench file points the drivers at.
enum class BenchTable { kModbusTcp, kModbusRtu, kAscii };

struct SimLabStats {
  uint64_t imu_frames_sent = 0;
  uint64_t imu_frames_dropped = 0;  // injected drops
  uint64_t imu_bytes_unsent = 0;    // a client that did not keep up
  uint64_t power_cycles = 0;
};

class SimLab {
 public:
  static Result<std::unique_ptr<SimLab>> start(const SimLabOptions& options);
  ~SimLab();
  void stop();

  // The bench file of this lab (YAML), pointing at its endpoints.
  std::string bench_yaml(BenchTable table = BenchTable::kModbusTcp) const;

  ScaledClock& clock() { return clock_; }
  TableKinematics& table() { return table_; }
  SimAsciiTable& ascii_table() { return ascii_; }  // the ASCII front end, for fault tests
  bool power() const { return power_; }
  // The truth file's text (JSON), as written to `truth_out`.
  std::string truth_json() const;
  void set_power(bool on);
  SimLabStats stats() const;
  // Remounts the IMU on the plate (a six-faced fixture) with body axis
  // `face` ("+x" ... "-z") pointing up when the table is at zero.
  bool remount(const std::string& face);
  // Truth at the current turn-on, for tests.
  Eigen::Vector3d gyro_turn_on_bias() const;
  Eigen::Vector3d accel_turn_on_bias() const;
  // The IMU's attitude and the level plate's for given table angles.
  Eigen::Matrix3d C_n_b(const std::vector<double>& table_deg) const;
  Eigen::Matrix3d C_n_plate(const std::vector<double>& table_deg) const;
  const SimLabOptions& options() const { return o_; }

 private:
  explicit SimLab(const SimLabOptions& o);
  Status open();
  void imu_loop();
  void level_loop();
  void fault_loop();
  bool fault_active(FaultKind k, double t_s, double* value = nullptr) const;
  LevelSample level_truth();
  Status write_truth() const;

  // One turn-on as the truth file tells it.
  struct PowerUp {
    double t_s = 0.0;                         // bench time the relay switched on
    double off_t_s = -1.0;                    // bench time it switched off (< 0: still on)
    std::string utc;                          // wall-clock UTC then
    Eigen::Vector3d gyro_draw, accel_draw;    // the turn-on biases drawn (without the constant bias)
    Eigen::Vector3d gyro_drift, accel_drift;  // the Gauss-Markov drift's start value
  };
  struct Remount {
    double t_s = 0.0;
    std::string face;
  };

  SimLabOptions o_;
  ScaledClock clock_;
  TableKinematics table_;
  SimModbusTable modbus_tcp_, modbus_rtu_;
  SimAsciiTable ascii_;
  SimModbusServer relay_;
  SimEndpoint imu_link_, level_link_;
  std::atomic<bool> running_{false}, power_{false};
  std::atomic<uint64_t> power_cycles_{0};
  std::atomic<double> power_on_t_s_{0.0};
  std::atomic<bool> stopped_{false};
  std::thread imu_thread_, level_thread_, fault_thread_;
  mutable std::mutex truth_mu_;
  std::mutex power_mu_;  // a power change, and each IMU send (which it can stop)
  ImuErrorProcess imu_errors_;
  std::vector<PowerUp> power_ups_;  // under truth_mu_
  std::vector<Remount> remounts_;   // under truth_mu_
  std::string face_ = "-z";         // under truth_mu_
  mutable std::mutex truth_file_mu_;
  std::atomic<uint64_t> frames_sent_{0}, frames_dropped_{0};
  double lat_rad_, g_mps2_;
  Eigen::Matrix3d C_n_base_, C_plate_b_;
};

}  // namespace ratebench::sim
