// Regenerates the simulated logs under fixtures/logs from the truth model:
//   make_fixtures OUTPUT_DIR
// The logs are committed; this program documents exactly how they were made
// (scenario, error model, seed), so anyone can make them again.

#include <cstdio>
#include <string>

#include "ratebench/core/attitude.h"
#include "ratebench/core/units.h"
#include "ratebench/drivers_sim/scenarios.h"
#include "ratebench/drivers_sim/truth.h"
#include "ratebench/log/csv_log.h"

namespace {

using namespace ratebench;
using units::deg_to_rad;

int write(const std::string& path, sim::ImuSimulator& imu, const sim::Scenario& sc, const std::string& what,
          const sim::Site& site, bool labels) {
  log::Log out;
  out.header.comments = {what, "simulated by ratebench's truth model (tests/tools/make_fixtures.cc)"};
  out.header.set_meta("lat_deg", std::to_string(units::rad_to_deg(site.lat_rad)));
  out.header.set_meta("height_m", std::to_string(site.height_m));
  out.header.set_meta("rate_hz", std::to_string(1.0 / imu.dt_s()));
  const Eigen::Vector3d bg = imu.gyro_turn_on_bias(), ba = imu.accel_turn_on_bias();
  char buf[160];
  std::snprintf(buf, sizeof buf, "%.6f,%.6f,%.6f", units::radps_to_degph(bg.x()), units::radps_to_degph(bg.y()),
                units::radps_to_degph(bg.z()));
  out.header.set_meta("truth_gyro_bias_degph", buf);
  std::snprintf(buf, sizeof buf, "%.3f,%.3f,%.3f", units::mps2_to_ug(ba.x()), units::mps2_to_ug(ba.y()),
                units::mps2_to_ug(ba.z()));
  out.header.set_meta("truth_accel_bias_ug", buf);
  const EulerZyx e0 = euler_from_dcm(sc.C_n_b(0.0));
  std::snprintf(buf, sizeof buf, "%.6f,%.6f,%.6f", units::rad_to_deg(e0.roll_rad), units::rad_to_deg(e0.pitch_rad),
                units::rad_to_deg(wrap_two_pi(e0.yaw_rad)));
  out.header.set_meta("truth_initial_rpy_deg", buf);
  for (auto c : {log::Column::t, log::Column::gx, log::Column::gy, log::Column::gz, log::Column::ax, log::Column::ay,
                 log::Column::az, log::Column::temp_c}) {
    out.header.present |= log::bit(c);
  }
  if (labels) out.header.present |= log::bit(log::Column::pos);
  while (!imu.done()) {
    const ImuSample s = imu.next();
    out.data[log::Column::t].push_back(s.t_s);
    for (int k = 0; k < 3; ++k) {
      out.data.values[1 + static_cast<size_t>(k)].push_back(s.omega_b_radps[k]);
      out.data.values[4 + static_cast<size_t>(k)].push_back(s.f_b_mps2[k]);
    }
    out.data[log::Column::temp_c].push_back(s.temp_c);
    if (labels) out.data.pos.push_back(out.data.intern_label(sc.segments()[sc.segment_at(s.t_s - 1e-9)].label));
  }
  if (Status st = log::write_log(path, out); !st) {
    std::fprintf(stderr, "%s\n", st.error().message.c_str());
    return 3;
  }
  std::printf("wrote %s (%zu samples)\n", path.c_str(), out.data.rows());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_fixtures OUTPUT_DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  int rc = 0;
  const sim::Site site{deg_to_rad(47.92), 250.0, 0.0};
  {
    // Stationary tactical-grade IMU, slightly tilted, heading 30 deg: 10 min at 50 Hz.
    sim::Scenario sc(dcm_from_euler({deg_to_rad(0.25), deg_to_rad(-0.15), deg_to_rad(30.0)}),
                     {sim::Segment::hold(600.0)});
    sim::ImuSimulator imu(site, sc, sim::ImuErrorModel::tactical(), 50.0, 2026);
    rc |= write(dir + "/static-tactical.csv", imu, sc, "stationary tactical-grade IMU, 600 s", site, false);
  }
  {
    // The paper's rotation method: 180 s, a 90 deg turn about the vertical, 180 s.
    sim::Scenario sc(
        dcm_from_euler({deg_to_rad(0.3), deg_to_rad(0.1), deg_to_rad(200.0)}),
        {sim::Segment::hold(180.0, "before"), sim::Segment::turn(20.0, Eigen::Vector3d::UnitZ(), deg_to_rad(90.0)),
         sim::Segment::hold(180.0, "after")});
    sim::ImuSimulator imu(site, sc, sim::ImuErrorModel::tactical(), 50.0, 2027);
    rc |=
        write(dir + "/rotation-tactical.csv", imu, sc, "rotation method: hold, 90 deg turn about z, hold", site, false);
  }
  {
    // Orientation-free multi-position: 24 orientations, 8 s each.
    const sim::Scenario sc = sim::tumble(24, 8.0, 3.0, 3, false);
    sim::ImuSimulator imu(site, sc, sim::ImuErrorModel::tactical(), 50.0, 2028);
    rc |=
        write(dir + "/multipos-tactical.csv", imu, sc, "orientation-free multi-position: 24 orientations", site, false);
  }
  {
    // Known orientations: 24 axis-up faces reached by labelled 90 deg turns.
    const sim::Scenario sc = sim::tumble(24, 10.0, 3.0, 11, true);
    sim::ImuSimulator imu(site, sc, sim::ImuErrorModel::tactical(), 50.0, 2029);
    rc |= write(dir + "/positions-tactical.csv", imu, sc, "known-orientation test: 24 labelled faces and turns", site,
                true);
  }
  {
    // Two hours at rest at 5 Hz: Allan deviation and Gauss-Markov fits, for a
    // unit whose drift (1 deg/h, 50 ug; tau 750 s and 300 s) stands above
    // its white noise inside the low-pass band.
    sim::Scenario sc(dcm_from_euler({deg_to_rad(0.1), deg_to_rad(0.2), deg_to_rad(75.0)}),
                     {sim::Segment::hold(7200.0)});
    sim::ImuErrorModel m = sim::ImuErrorModel::tactical();
    m.gyro.gm_sigma.setConstant(units::degph_to_radps(1.0));
    m.accel.gm_sigma.setConstant(units::ug_to_mps2(50.0));
    sim::ImuSimulator imu(site, sc, m, 5.0, 2030);
    rc |= write(dir + "/static-long-tactical.csv", imu, sc, "stationary tactical-grade IMU, 2 h at 5 Hz", site, false);
  }
  return rc;
}
