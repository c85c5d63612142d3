#include "ratebench/testutil/sim_trials.h"

#include <cstdio>
#include <nlohmann/json.hpp>

#include "ratebench/core/attitude.h"
#include "ratebench/core/units.h"
#include "ratebench/drivers_sim/truth.h"
#include "ratebench/estimation/fine_alignment.h"
#include "ratebench/estimation/rotation_method.h"

namespace ratebench::testutil {

Result<std::vector<Eigen::Vector3d>> add_simulated_trials(db::Store& st, const SimTrialsOptions& o) {
  db::Store* store = &st;
  const int n = o.trials;
  const double seconds = o.seconds, rate = o.rate_hz;
  const bool align = o.align;
  std::vector<Eigen::Vector3d> biases;
  const sim::Site site{units::deg_to_rad(47.92)};
  const EulerZyx att{0.002, -0.001, units::deg_to_rad(o.heading_deg)};
  const std::vector<sim::Segment> segments =
      o.rotation ? std::vector<sim::Segment>{sim::Segment::hold(seconds, "before"),
                                             sim::Segment::turn(10.0, Eigen::Vector3d::UnitZ(), units::deg_to_rad(90.0),
                                                                o.turn_in_record ? "after" : ""),
                                             sim::Segment::hold(seconds, "after")}
                 : std::vector<sim::Segment>{sim::Segment::hold(seconds)};
  sim::Scenario sc(dcm_from_euler(att), segments);
  sim::ImuSimulator imu(site, sc, sim::ImuErrorModel::tactical(), rate, o.seed);
  Result<int64_t> imu_r = store->imu(o.serial, "simulated tactical");
  if (!imu_r) return imu_r.error();
  const int64_t imu_id = *imu_r;
  db::RunInfo run;
  run.procedure_name = "turn-on-repeatability";
  run.imu_id = imu_id;
  const int64_t run_id = *store->begin_run(run);
  nlohmann::json header;
  header["comments"] = nlohmann::json::array({"simulated turn-on"});
  header["metadata"] = nlohmann::json::array({nlohmann::json::array({"lat_deg", "47.92"})});
  using log::Column;
  for (int k = 0; k < n; ++k) {
    imu.power_on();
    db::TrialInfo t;
    t.run_id = run_id;
    t.imu_id = imu_id;
    t.seq = k + 1;
    char when[32];
    std::snprintf(when, sizeof when, "2026-12-%02dT%02d:00:00Z", 1 + k / 24 % 28, k % 24);
    t.power_on_utc = when;
    t.source = "simulated";
    t.simulated = o.mark_simulated;
    t.header_json = header.dump();
    const int64_t trial = *store->begin_trial(t);
    std::vector<Column> cols = {Column::t, Column::gx, Column::gy, Column::gz, Column::ax, Column::ay, Column::az};
    if (o.rotation) cols.push_back(Column::pos);
    auto w = store->open_stream(trial, "log", cols, rate, 1.0, 64);
    log::LogData block;
    std::vector<ImuSample> all;
    while (!imu.done()) {
      const ImuSample s = imu.next();
      if (align || o.rotation) all.push_back(s);
      block[Column::t].push_back(s.t_s);
      if (o.rotation) block.pos.push_back(block.intern_label(sc.segments()[sc.segment_at(s.t_s)].label));
      for (int i = 0; i < 3; ++i) {
        block.values[1 + static_cast<size_t>(i)].push_back(s.omega_b_radps[i]);
        block.values[4 + static_cast<size_t>(i)].push_back(s.f_b_mps2[i]);
      }
      if (block.rows() >= 4096 || imu.done()) {
        if (Status st_append = w->append(block); !st_append) return st_append.error();
        block.clear();
      }
    }
    if (Status s = w->flush(); !s) return s.error();
    biases.push_back(imu.gyro_turn_on_bias());
    (void)store->end_trial(trial, "complete");
    if (o.rotation) {
      estimation::RotationOptions ro;
      ro.lat_rad = site.lat_rad;
      auto r = estimation::rotation_method(all, ro);
      if (!r) return r.error();
      const estimation::RotationEstimate& e = r->least_squares;
      const auto add = [&](const std::string& name, double v, double sigma, const char* unit) {
        db::Measurement m;
        m.trial_id = trial;
        m.name = "rotation." + name;
        m.value = v;
        m.sigma = sigma;
        m.unit = unit;
        m.verdict = "INFO";
        m.estimator = "ratebench run";
        return store->add_measurement(m);
      };
      for (int i = 0; i < 3; ++i) {
        if (auto id = add(std::string("gyro_bias_") + "xyz"[i], units::radps_to_degph(e.gyro_bias_radps[i]),
                          units::radps_to_degph(e.sigma_gyro_bias_radps[i]), "deg/h");
            !id)
          return id.error();
      }
      if (auto id = add("azimuth", units::rad_to_deg(e.azimuth_rad), units::rad_to_deg(e.sigma_azimuth_rad), "deg");
          !id)
        return id.error();
    }
    if (align) {
      estimation::FineAlignmentOptions fo;
      fo.lat_rad = site.lat_rad;
      fo.g_mps2 = site.gravity_mps2();
      auto r = estimation::fine_align(all, fo);
      if (r) {
        const double v[3] = {r->euler.roll_rad, r->euler.pitch_rad, wrap_two_pi(r->euler.yaw_rad)};
        const char* names[3] = {"roll_deg", "pitch_deg", "yaw_deg"};
        for (int i = 0; i < 3; ++i) {
          db::Measurement m;
          m.trial_id = trial;
          m.name = std::string("align.") + names[i];
          m.value = units::rad_to_deg(v[i]);
          m.unit = "deg";
          m.estimator = "analyze align";
          (void)store->add_measurement(m);
          m.name = "align.sigma_deg[" + std::to_string(i) + "]";
          m.value = units::rad_to_deg(r->sigma_rad[i]);
          (void)store->add_measurement(m);
        }
      }
    }
  }
  if (Status s = store->end_run(run_id, "complete"); !s) return s.error();
  return biases;
}

}  // namespace ratebench::testutil
