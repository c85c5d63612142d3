// Writes a one-hour, 400 Hz, six-channel canonical CSV log of a stationary
// tactical-grade IMU, streaming (constant memory): make_big_log OUT.csv [HOURS]

#include <cstdio>
#include <cstdlib>

#include "ratebench/core/attitude.h"
#include "ratebench/core/units.h"
#include "ratebench/drivers_sim/truth.h"
#include "ratebench/log/csv_log.h"

int main(int argc, char** argv) {
  using namespace ratebench;
  if (argc < 2) {
    std::fprintf(stderr, "usage: make_big_log OUT.csv [HOURS]\n");
    return 2;
  }
  const double hours = argc > 2 ? std::atof(argv[2]) : 1.0;
  const sim::Site site{units::deg_to_rad(47.92)};
  sim::Scenario sc(dcm_from_euler({0.003, -0.002, 1.0}), {sim::Segment::hold(hours * 3600.0)});
  sim::ImuSimulator imu(site, sc, sim::ImuErrorModel::tactical(), 400.0, 1);
  log::LogHeader h;
  h.set_meta("lat_deg", "47.92");
  using log::Column;
  auto w = log::LogWriter::create(argv[1], h,
                                  {Column::t, Column::gx, Column::gy, Column::gz, Column::ax, Column::ay, Column::az});
  if (!w) {
    std::fprintf(stderr, "%s\n", w.error().message.c_str());
    return 3;
  }
  log::LogData block;
  while (!imu.done()) {
    block.clear();
    for (int i = 0; i < 4096 && !imu.done(); ++i) {
      const ImuSample s = imu.next();
      block[Column::t].push_back(s.t_s);
      for (int k = 0; k < 3; ++k) {
        block.values[1 + static_cast<size_t>(k)].push_back(s.omega_b_radps[k]);
        block.values[4 + static_cast<size_t>(k)].push_back(s.f_b_mps2[k]);
      }
    }
    if (Status st = w->append(block); !st) {
      std::fprintf(stderr, "%s\n", st.error().message.c_str());
      return 3;
    }
  }
  return w->close() ? 0 : 3;
}
