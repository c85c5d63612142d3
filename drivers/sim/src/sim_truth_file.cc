// The simulated lab's truth file (docs/simulated-lab.md, "The truth file"):
// what the lab really is, for tests and for anyone who wants to know how far
// an estimate is from the truth. SI throughout, the unit in every key;
// geometry angles also in degrees, as the options give them.

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/drivers_sim/sim_lab.h"

namespace ratebench::sim {

namespace {

using nlohmann::json;

json vec(const Eigen::Vector3d& v) { return json::array({v[0], v[1], v[2]}); }
json vec2(const Eigen::Vector2d& v) { return json::array({v[0], v[1]}); }
json mat(const Eigen::Matrix3d& m) {
  json rows = json::array();
  for (int i = 0; i < 3; ++i) rows.push_back(json::array({m(i, 0), m(i, 1), m(i, 2)}));
  return rows;
}
json deg_to_rad(const Eigen::Vector3d& v) { return vec(v * (M_PI / 180.0)); }
json deg_to_rad(const Eigen::Vector2d& v) { return vec2(v * (M_PI / 180.0)); }

// One triad's error model; `u` names the unit of its readings (radps,
// mps2) and `w` that of its white noise density (radpsqrts, mpspsqrts).
json triad(const TriadErrors& e, const std::string& u, const std::string& w) {
  return {{"bias_" + u, vec(e.bias)},
          {"turn_on_sigma_" + u, vec(e.turn_on_sigma)},
          {"drift_sigma_" + u, vec(e.gm_sigma)},
          {"drift_tau_s", vec(e.gm_tau_s)},
          {"white_" + w, vec(e.white)},
          {"scale_misalignment", mat(e.M)},
          {"quantum_" + u, e.quantum}};
}

}  // namespace

std::string SimLab::truth_json() const {
  json j;
  j["format"] = "ratebench simulated-lab truth";
  j["version"] = 1;
  j["complete"] = stopped_.load();
  j["seed"] = o_.seed;
  j["speed"] = o_.speed;
  j["bench_time_s"] = clock_.now_s();
  j["site"] = {{"latitude_deg", o_.latitude_deg},
               {"latitude_rad", lat_rad_},
               {"height_m", o_.height_m},
               {"gravity_mps2", g_mps2_},
               {"earth_rate_radps", earth::kRate_radps}};
  j["table"] = {{"axes", o_.axes},
                {"heading_deg", o_.table_heading_deg},
                {"heading_rad", units::deg_to_rad(o_.table_heading_deg)},
                {"base_tilt_deg", vec2(o_.base_tilt_deg)},
                {"base_tilt_rad", deg_to_rad(o_.base_tilt_deg)}};
  const ImuErrorModel& m = o_.imu_model;
  const auto identity = [](const drivers::Identity& id) {
    return json{{"model", id.model}, {"serial", id.serial}, {"firmware", id.firmware}};
  };
  json imu = {{"grade", o_.imu_grade},
              {"identity", identity(o_.imu_identity)},
              {"format", o_.imu_format == drivers::ImuFormat::kKvh ? "kvh" : "stim"},
              {"rate_hz", o_.imu_rate_hz},
              {"boot_s", o_.imu_boot_s},
              {"mount_deg", vec(o_.mount_deg)},
              {"mount_rad", deg_to_rad(o_.mount_deg)},
              {"gyro", triad(m.gyro, "radps", "radpsqrts")},
              {"accel", triad(m.accel, "mps2", "mpspsqrts")}};
  j["level"] = {{"identity", identity(o_.level_identity)},
                {"bias_deg", vec2(o_.level_bias_deg)},
                {"bias_rad", deg_to_rad(o_.level_bias_deg)},
                {"noise_deg", o_.level_noise_deg},
                {"noise_rad", units::deg_to_rad(o_.level_noise_deg)}};
  json ups = json::array();
  {
    std::lock_guard<std::mutex> l(truth_mu_);
    imu["face"] = face_;
    json remounts = json::array();
    for (const Remount& r : remounts_) remounts.push_back({{"t_s", r.t_s}, {"face", r.face}});
    imu["remounts"] = remounts;
    int n = 0;
    for (const PowerUp& p : power_ups_) {
      ups.push_back({{"n", ++n},
                     {"t_s", p.t_s},
                     {"off_t_s", p.off_t_s >= 0.0 ? json(p.off_t_s) : json(nullptr)},
                     {"utc", p.utc},
                     {"gyro_turn_on_radps", vec(p.gyro_draw)},
                     {"accel_turn_on_mps2", vec(p.accel_draw)},
                     {"gyro_bias_radps", vec(m.gyro.bias + p.gyro_draw)},
                     {"accel_bias_mps2", vec(m.accel.bias + p.accel_draw)},
                     {"gyro_drift_radps", vec(p.gyro_drift)},
                     {"accel_drift_mps2", vec(p.accel_drift)}});
    }
  }
  j["imu"] = imu;
  j["power_ups"] = ups;
  return j.dump(2) + "\n";
}

Status SimLab::write_truth() const {
  // Written whole, then renamed: a reader never sees half a file.
  std::lock_guard<std::mutex> l(truth_file_mu_);
  const std::string& path = o_.truth_out;
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << truth_json();
    out.flush();
    if (!out) return Error::bad_input(path + ": cannot write the truth file");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return Error::bad_input(path + ": cannot write the truth file (" + ec.message() + ")");
  return Status::success();
}

}  // namespace ratebench::sim
