// `ratebench analyze METHOD --csv FILE`: the estimation methods on a
// canonical CSV log. Human-readable output in a technician's units by
// default; with --json one object with the keys of docs/contracts.md (SI units
// unless a key names its unit).

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <memory>
#include <thread>

#include "analysis_input.h"
#include "commands.h"
#include "ratebench/core/attitude.h"
#include "ratebench/core/units.h"
#include "ratebench/db/store.h"
#include "ratebench/estimation/allan.h"
#include "ratebench/estimation/fine_alignment.h"
#include "ratebench/estimation/gauss_markov.h"
#include "ratebench/estimation/multiposition.h"
#include "ratebench/estimation/rotation_method.h"
#include "ratebench/estimation/segments.h"
#include "ratebench/procedures/method_outputs.h"

namespace ratebench::cli {

namespace {

using nlohmann::json;
using namespace units;

constexpr uint32_t kGyro = log::kGyroColumns;
constexpr uint32_t kAccel = log::kAccelColumns;

json vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

// Channels of the log that are present, with their display units.
struct Channel {
  log::Column column;
  bool gyro;
};
std::vector<Channel> channels_of(const log::LogHeader& h) {
  std::vector<Channel> out;
  for (auto c : {log::Column::gx, log::Column::gy, log::Column::gz}) {
    if (h.has(c)) out.push_back({c, true});
  }
  for (auto c : {log::Column::ax, log::Column::ay, log::Column::az}) {
    if (h.has(c)) out.push_back({c, false});
  }
  return out;
}

Status check_uniform(const AnalysisInput& in, const std::string& method) {
  const auto& t = in.log.data[log::Column::t];
  const double dt = 1.0 / in.rate_hz;
  for (size_t i = 1; i < t.size(); ++i) {
    if (std::abs(t[i] - t[i - 1] - dt) > 0.1 * dt) {
      return Error::bad_input(in.log.header.source + ":" +
                              std::to_string(i + 2 + in.log.header.comments.size() + in.log.header.metadata.size()) +
                              ": " + method + " needs uniform sampling, but the interval here is " +
                              std::to_string(t[i] - t[i - 1]) + " s against " + std::to_string(dt) +
                              " s on average (a gap or dropped samples: record without gaps or cut the log)");
    }
  }
  return Status::success();
}

// --------------------------------------------------------------------- align

struct AlignArgs {
  double gyro_bias_sigma_degph = 1.0;
  double accel_bias_sigma_ug = 300.0;
  double gyro_gm_tau_s = 750.0;
  double accel_gm_tau_s = 300.0;
  double step_s = 1.0;
  double leveling_s = 30.0;
  double arw_degpsqrth = 0.0;
  double vrw_ug_psqrthz = 0.0;
  bool no_adaptive = false;
  std::string history_csv;
  std::string base = "auto";
  std::string gyro_bias_file;   // the JSON of `analyze rotation`
  int64_t gyro_bias_trial = 0;  // or the `analyze rotation --save` measurements of a stored trial
  std::string gyro_bias_db;     // its store (default: --db)
};

// Gyro biases with their 1-sigma from a rotation-method result: the JSON that
// `analyze rotation --json` prints (gyro_bias_radps, sigma_gyro_bias_radps),
// or what `analyze rotation --save` stored in a trial
// (rotation.gyro_bias_radps[i], rotation.sigma_gyro_bias_radps[i]).
struct GivenBias {
  Eigen::Vector3d b_radps, sigma_radps;
  std::string source;
};
Error rejected_rotation(const std::string& source) {
  return Error::bad_input(source +
                          ": the rotation method's test found this record not usable: its biases are not "
                          "taken; record the rotation again");
}
Result<GivenBias> given_bias_from_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Error::bad_input(path + ": cannot open the rotation result");
  json j = json::parse(in, nullptr, false);
  if (j.is_discarded()) return Error::bad_input(path + ": not JSON (give the output of analyze rotation --json)");
  GivenBias g;
  g.source = path;
  // A record the rotation's calibrated test rejected would pull the azimuth
  // by its biases' error, unseen by their sigmas.
  if (j.contains("test") && j["test"].is_object() && j["test"].value("usable", true) == false) {
    return rejected_rotation(
        path + " (p = " + (j["test"].contains("p_value") ? j["test"]["p_value"].dump() : std::string("?")) + ")");
  }
  for (const char* key : {"gyro_bias_radps", "sigma_gyro_bias_radps"}) {
    if (!j.contains(key) || !j[key].is_array() || j[key].size() != 3) {
      return Error::bad_input(path + ": no " + key + " [3] (give the output of analyze rotation --json)");
    }
    for (int i = 0; i < 3; ++i) {
      if (!j[key][i].is_number()) {
        return Error::bad_input(path + ": " + key + "[" + std::to_string(i) + "] is not a number (undetermined)");
      }
      (std::string(key) == "gyro_bias_radps" ? g.b_radps : g.sigma_radps)[i] = j[key][i].get<double>();
    }
  }
  return g;
}
// A procedure's rotation step stores its outputs as "rotation.<key>" in the
// method table's unit (the defaults; an output renamed in the procedure is
// not found): the biases with their sigmas, and whether its test passed
// ("rotation.usable", else the verdict on "rotation.check_p_value").
Result<GivenBias> given_bias_from_run(const std::vector<db::Measurement>& ms, GivenBias g) {
  const auto last = [&ms](const std::string& name) -> const db::Measurement* {
    const db::Measurement* found = nullptr;
    for (const db::Measurement& m : ms)
      if (m.name == name) found = &m;  // the last stored wins
    return found;
  };
  const db::Measurement* usable = last("rotation.usable");
  const db::Measurement* p = last("rotation.check_p_value");
  if (usable ? usable->value == 0.0 : p && p->lo && p->verdict != "PASS") {
    return rejected_rotation(g.source + (p ? " (p = " + std::to_string(p->value) + " " + p->unit + ")" : ""));
  }
  if (!usable && !(p && p->lo)) {
    return Error::bad_input(g.source +
                            ": its rotation step stored neither rotation.usable nor a band on rotation.check_p_value, "
                            "so whether its test passed is not on record; add one of them to the step's outputs");
  }
  for (int i = 0; i < 3; ++i) {
    const std::string key = std::string("gyro_bias_") + "xyz"[i];
    const procedures::MethodOutput* mo = procedures::find_method_output("rotation", key);
    const db::Measurement* m = last("rotation." + key);
    if (!m || !m->sigma || !std::isfinite(m->value) || m->unit != mo->unit) {
      return Error::bad_input(g.source + ": rotation." + key +
                              (m ? " has no sigma or is not in " : " is not stored (in ") + std::string(mo->unit) +
                              (m ? "" : ")"));
    }
    g.b_radps[i] = m->value / mo->from_si;
    g.sigma_radps[i] = *m->sigma / mo->from_si;
  }
  return g;
}

Result<GivenBias> given_bias_from_trial(const std::string& db_path, int64_t trial) {
  if (db_path.empty()) return Error::bad_input("--gyro-bias-trial needs a store: --db FILE or --gyro-bias-db FILE");
  Result<db::Store> store = db::Store::open(db_path);
  if (!store) return store.error();
  Result<std::vector<db::Measurement>> ms = store->measurements(trial);
  if (!ms) return ms.error();
  GivenBias g;
  g.source = db_path + " trial " + std::to_string(trial);
  // A procedure's rotation step, when the trial has no analyze rotation --save result.
  const bool saved = std::any_of(
      ms->begin(), ms->end(), [](const db::Measurement& m) { return m.name.starts_with("rotation.gyro_bias_radps"); });
  const bool run = std::any_of(ms->begin(), ms->end(),
                               [](const db::Measurement& m) { return m.name.starts_with("rotation.gyro_bias_"); });
  if (!saved && run) return given_bias_from_run(*ms, g);
  bool usable = true;  // the last stored wins, as for the biases
  for (const db::Measurement& m : *ms)
    if (m.name == "rotation.test.usable") usable = m.value != 0.0;
  if (!usable) return rejected_rotation(g.source);
  int found = 0;
  for (int i = 0; i < 3; ++i) {
    const std::string idx = "[" + std::to_string(i) + "]";
    bool have_b = false, have_s = false;
    for (const db::Measurement& m : *ms) {  // the last stored wins
      if (m.name == "rotation.gyro_bias_radps" + idx) {
        g.b_radps[i] = m.value;
        have_b = true;
      } else if (m.name == "rotation.sigma_gyro_bias_radps" + idx) {
        g.sigma_radps[i] = m.value;
        have_s = true;
      }
    }
    found += have_b && have_s;
  }
  if (found != 3) {
    return Error::bad_input(g.source +
                            ": no rotation-method biases with sigmas (run a procedure with a rotation step, or store "
                            "them with analyze rotation --db " +
                            db_path + " --trial " + std::to_string(trial) + " --save)");
  }
  return g;
}

int run_align(const AnalysisArgs& args, const AlignArgs& a) {
  Result<AnalysisInput> in = load_analysis_input(args, kGyro | kAccel, "align");
  if (!in) return report(in.error());
  Result<double> lat = in->require_lat("align");
  if (!lat) return report(lat.error());
  estimation::FineAlignmentOptions o;
  o.lat_rad = *lat;
  o.g_mps2 = in->g_mps2;
  o.step_s = a.step_s;
  o.leveling_s = a.leveling_s;
  o.gyro_bias_sigma_radps = degph_to_radps(a.gyro_bias_sigma_degph);
  o.accel_bias_sigma_mps2 = ug_to_mps2(a.accel_bias_sigma_ug);
  o.gyro_gm_tau_s = a.gyro_gm_tau_s;
  o.accel_gm_tau_s = a.accel_gm_tau_s;
  o.gyro_arw_radpsqrts = deg_to_rad(a.arw_degpsqrth) / 60.0;
  o.accel_vrw_mpspsqrts = ug_to_mps2(a.vrw_ug_psqrthz);
  o.adaptive = !a.no_adaptive;
  o.base = a.base == "static"      ? estimation::AlignBase::kStatic
           : a.base == "disturbed" ? estimation::AlignBase::kDisturbed
                                   : estimation::AlignBase::kAuto;
  if (!a.gyro_bias_file.empty() && a.gyro_bias_trial != 0) {
    return report(Error::bad_input("align: give --gyro-bias FILE or --gyro-bias-trial ID, not both"));
  }
  std::optional<GivenBias> given;
  if (!a.gyro_bias_file.empty() || a.gyro_bias_trial != 0) {
    Result<GivenBias> gb =
        !a.gyro_bias_file.empty()
            ? given_bias_from_json(a.gyro_bias_file)
            : given_bias_from_trial(a.gyro_bias_db.empty() ? args.db : a.gyro_bias_db, a.gyro_bias_trial);
    if (!gb) return report(gb.error());
    if (!gb->b_radps.allFinite() || !gb->sigma_radps.allFinite() || !(gb->sigma_radps.minCoeff() > 0.0)) {
      return report(Error::bad_input(gb->source + ": the gyro biases need finite values and positive sigmas"));
    }
    o.gyro_bias_given_radps = gb->b_radps;
    o.gyro_bias_given_sigma_radps = gb->sigma_radps;
    given = *gb;
    // The rotation method measures one turn-on's bias: from another trial
    // (another turn-on) its sigmas leave out how much the bias changed.
    if (a.gyro_bias_trial != 0 && (a.gyro_bias_trial != args.trial || !a.gyro_bias_db.empty())) {
      std::fprintf(stderr,
                   "note: the gyro biases are from %s, not the aligned record's trial: their sigmas leave out the "
                   "change of the turn-on bias between the two\n",
                   gb->source.c_str());
    }
  }
  Result<estimation::FineAlignmentResult> r = estimation::fine_align(in->samples, o);
  if (!r) return report(Error::bad_input(in->log.header.source + ": " + r.error().message));
  if (!a.history_csv.empty()) {
    std::FILE* f = std::fopen(a.history_csv.c_str(), "w");
    if (!f) return report(Error::fault(a.history_csv + ": cannot create"));
    std::fprintf(f,
                 "t,roll_deg,pitch_deg,yaw_deg,sigma_roll_deg,sigma_pitch_deg,sigma_yaw_deg,"
                 "smoothed_roll_deg,smoothed_pitch_deg,smoothed_yaw_deg,sigma_smoothed_roll_deg,"
                 "sigma_smoothed_pitch_deg,sigma_smoothed_yaw_deg\n");
    for (const auto& p : r->history) {
      std::fprintf(f, "%.6f,%.9f,%.9f,%.9f,%.9g,%.9g,%.9g,%.9f,%.9f,%.9f,%.9g,%.9g,%.9g\n", p.t_s,
                   rad_to_deg(p.filtered.roll_rad), rad_to_deg(p.filtered.pitch_rad),
                   rad_to_deg(wrap_two_pi(p.filtered.yaw_rad)), rad_to_deg(p.sigma_filtered_rad.x()),
                   rad_to_deg(p.sigma_filtered_rad.y()), rad_to_deg(p.sigma_filtered_rad.z()),
                   rad_to_deg(p.smoothed.roll_rad), rad_to_deg(p.smoothed.pitch_rad),
                   rad_to_deg(wrap_two_pi(p.smoothed.yaw_rad)), rad_to_deg(p.sigma_smoothed_rad.x()),
                   rad_to_deg(p.sigma_smoothed_rad.y()), rad_to_deg(p.sigma_smoothed_rad.z()));
    }
    if (std::fclose(f) != 0) return report(Error::fault(a.history_csv + ": write error"));
  }
  const Eigen::Vector3d sig = r->sigma_rad * rad_to_deg(1.0);
  {
    json j;
    j["roll_deg"] = rad_to_deg(r->euler.roll_rad);
    j["pitch_deg"] = rad_to_deg(r->euler.pitch_rad);
    j["yaw_deg"] = rad_to_deg(wrap_two_pi(r->euler.yaw_rad));
    j["sigma_deg"] = vec(sig);
    j["t_s"] = in->samples.back().t_s;
    j["gyrocompass_feasible"] = r->gyrocompass_feasible;
    j["gyro_bias_radps"] = vec(r->gyro_bias_radps);
    j["sigma_gyro_bias_radps"] = vec(r->sigma_gyro_bias_radps);
    j["initial_smoothed"] = {{"t_s", r->initial_smoothed_t_s},
                             {"roll_deg", rad_to_deg(r->initial_smoothed.roll_rad)},
                             {"pitch_deg", rad_to_deg(r->initial_smoothed.pitch_rad)},
                             {"yaw_deg", rad_to_deg(wrap_two_pi(r->initial_smoothed.yaw_rad))},
                             {"sigma_deg", vec(r->sigma_initial_smoothed_rad * rad_to_deg(1.0))}};
    j["noise"] = {{"gyro_arw_radpsqrts", r->gyro_arw_radpsqrts}, {"accel_vrw_mpspsqrts", r->accel_vrw_mpspsqrts}};
    // What limits each angle, and the floors (docs/estimation.md).
    j["tilt_floor_deg"] = rad_to_deg(r->tilt_floor_rad);
    j["sigma_tilt_bias_limited_deg"] = {rad_to_deg(r->sigma_tilt_bias_limited_rad.x()),
                                        rad_to_deg(r->sigma_tilt_bias_limited_rad.y())};
    j["yaw_limited_by"] = r->yaw_limited_by;
    j["yaw_floor_deg"] = rad_to_deg(r->yaw_floor_rad);
    j["sigma_yaw_data_limited_deg"] = rad_to_deg(r->sigma_yaw_data_limited_rad);
    j["sigma_yaw_bias_limited_deg"] = rad_to_deg(r->sigma_yaw_bias_limited_rad);
    if (!r->gyrocompass_feasible) j["feasibility_reason"] = r->feasibility_reason;
    j["base"] = estimation::align_base_name(r->base);
    j["base_detected"] = r->base_detected;
    j["disturbance_ratio"] = {r->disturbance_ratio.x(), r->disturbance_ratio.y()};
    j["gyro_bias_given"] = r->gyro_bias_given;
    if (given) {
      j["gyro_bias_given_from"] = given->source;
      j["gyro_bias_given_radps"] = vec(given->b_radps);
      j["sigma_gyro_bias_given_radps"] = vec(given->sigma_radps);
    }
    if (int rc = finish(args, *in, j, "align"); rc >= 0) return rc;
  }
  std::printf("fine alignment of %s (latitude %.4f deg, g %.5f m/s^2, %zu filter steps)\n",
              in->log.header.source.c_str(), rad_to_deg(*lat), in->g_mps2, r->history.size());
  std::printf("  attitude at t = %.3f s (the last sample):\n", in->samples.back().t_s);
  std::printf("    roll  %11.5f deg  +- %.5f deg (%.1f arcsec)\n", rad_to_deg(r->euler.roll_rad), sig.x(),
              sig.x() * 3600);
  std::printf("    pitch %11.5f deg  +- %.5f deg (%.1f arcsec)\n", rad_to_deg(r->euler.pitch_rad), sig.y(),
              sig.y() * 3600);
  std::printf("    yaw   %11.4f deg  +- %.4f deg\n", rad_to_deg(wrap_two_pi(r->euler.yaw_rad)), sig.z());
  std::printf("  base: %s%s (spread / white noise: gyro %.3g, accel %.3g)\n", estimation::align_base_name(r->base),
              r->base_detected ? ", detected" : "", r->disturbance_ratio.x(), r->disturbance_ratio.y());
  std::printf(
      "  tilt is the gravity direction (floor %.6f deg); the body's tilt, limited by the accelerometer\n"
      "  bias prior: +- %.5f / %.5f deg (roll / pitch)\n",
      rad_to_deg(r->tilt_floor_rad), rad_to_deg(r->sigma_tilt_bias_limited_rad.x()),
      rad_to_deg(r->sigma_tilt_bias_limited_rad.y()));
  std::printf("  yaw limited by %s: floor %.4f deg (data %.4f deg, gyro bias %.4f deg%s)\n", r->yaw_limited_by.c_str(),
              rad_to_deg(r->yaw_floor_rad), rad_to_deg(r->sigma_yaw_data_limited_rad),
              rad_to_deg(r->sigma_yaw_bias_limited_rad), given ? ", biases given" : ", the prior");
  if (given) std::printf("  gyro biases given from %s\n", given->source.c_str());
  if (!r->gyrocompass_feasible) {
    std::printf("  warning: cannot gyrocompass: %s; yaw is not meaningful\n", r->feasibility_reason.c_str());
  }
  std::printf("  gyro bias (deg/h): %.4f %.4f %.4f (+- %.4f %.4f %.4f)\n", radps_to_degph(r->gyro_bias_radps.x()),
              radps_to_degph(r->gyro_bias_radps.y()), radps_to_degph(r->gyro_bias_radps.z()),
              radps_to_degph(r->sigma_gyro_bias_radps.x()), radps_to_degph(r->sigma_gyro_bias_radps.y()),
              radps_to_degph(r->sigma_gyro_bias_radps.z()));
  std::printf("  noise used: ARW %.4f deg/rt-h, VRW %.1f ug/rt-Hz\n", radpsqrts_to_degpsqrth(r->gyro_arw_radpsqrts),
              mps2_to_ug(r->accel_vrw_mpspsqrts));
  return 0;
}

// ------------------------------------------------------- multipos, positions

json calibration_json(const estimation::TriadCalibration& c, double raw_per_si = 1.0) {
  json m = json::array();
  json sm = json::array();
  for (int i = 0; i < 3; ++i) {
    m.push_back({c.matrix(i, 0), c.matrix(i, 1), c.matrix(i, 2)});
    sm.push_back({c.sigma_matrix(i, 0), c.sigma_matrix(i, 1), c.sigma_matrix(i, 2)});
  }
  // The sensor's errors in the one definition the runner stores too (TriadCalibration::error_matrix).
  const Eigen::Matrix3d K = c.error_matrix(raw_per_si);
  json k = json::array();
  for (int i = 0; i < 3; ++i) k.push_back({K(i, 0), K(i, 1), K(i, 2)});
  return {{"bias", vec(c.bias)},
          {"matrix", m},
          {"sigma_bias", vec(c.sigma_bias)},
          {"sigma_matrix", sm},
          {"error_matrix", k},
          {"scale_factor_error_ppm", {ratio_to_ppm(K(0, 0)), ratio_to_ppm(K(1, 1)), ratio_to_ppm(K(2, 2))}},
          {"rms_residual", c.rms_residual}};
}

// The full covariance of a calibration, when the fit gives one: the
// parameter order is stated in the object itself (docs/contracts.md).
void add_covariance(json& j, const estimation::TriadCalibration& c) {
  if (!c.covariance) return;
  json rows = json::array();
  for (int i = 0; i < 12; ++i) {
    json row = json::array();
    for (int k = 0; k < 12; ++k) row.push_back((*c.covariance)(i, k));
    rows.push_back(row);
  }
  j["covariance"] = {{"order",
                      {"bias_x", "bias_y", "bias_z", "matrix_00", "matrix_01", "matrix_02", "matrix_10", "matrix_11",
                       "matrix_12", "matrix_20", "matrix_21", "matrix_22"}},
                     {"units", "those of bias and matrix (SI for an SI log)"},
                     {"matrix", rows}};
  // How well the covariance is known (docs/estimation.md): effective degrees of freedom.
  j["covariance"]["dof"] = c.dof_written();
  j["covariance"]["dof_params"] = c.dof_params_written();
}

// Scale factor error (ppm) and misalignment (micro-rad) as a technician reads
// a calibration: matrix = (I + S + M)^-1 for a unit-scaled raw input.
void print_calibration(const char* name, const estimation::TriadCalibration& c, bool gyro, double raw_per_si) {
  if (!c.fitted) {
    std::printf("  %s: not fitted\n", name);
    return;
  }
  const Eigen::Matrix3d K = c.error_matrix(raw_per_si);  // raw = (I + K) si
  std::printf("  %s bias:", name);
  for (int i = 0; i < 3; ++i) {
    const double b = c.bias[i] / raw_per_si, sb = c.sigma_bias[i] / raw_per_si;
    const char* ax = i == 0 ? "x" : i == 1 ? "y" : "z";
    if (!std::isfinite(sb)) {  // undetermined (a note says why), never a sigma of 0
      std::printf("  %s %.4g (sigma undetermined) %s", ax, gyro ? radps_to_degph(b) : mps2_to_ug(b),
                  gyro ? "deg/h" : "ug");
    } else if (gyro) {
      std::printf("  %s %.4f +- %.4f deg/h", ax, radps_to_degph(b), radps_to_degph(sb));
    } else {
      std::printf("  %s %.1f +- %.1f ug", ax, mps2_to_ug(b), mps2_to_ug(sb));
    }
  }
  std::printf("\n  %s scale factor error (ppm): %.1f %.1f %.1f\n", name, ratio_to_ppm(K(0, 0)), ratio_to_ppm(K(1, 1)),
              ratio_to_ppm(K(2, 2)));
  std::printf("  %s misalignment (urad): xy %.1f xz %.1f yx %.1f yz %.1f zx %.1f zy %.1f\n", name, 1e6 * K(0, 1),
              1e6 * K(0, 2), 1e6 * K(1, 0), 1e6 * K(1, 2), 1e6 * K(2, 0), 1e6 * K(2, 1));
  std::printf("  %s rms residual: %.3g %s\n", name, gyro ? c.rms_residual : mps2_to_ug(c.rms_residual),
              gyro ? "rad" : "ug");
}

// Static detection for holds of 1 s and more (short_holds), robust to an
// uncalibrated unit; --min-static and --init-rest adjust it.
int run_multipos(const AnalysisArgs& args, double gyro_raw_per_radps, double min_static_s, double init_rest_s) {
  Result<AnalysisInput> in = load_analysis_input(args, kGyro | kAccel, "multipos");
  if (!in) return report(in.error());
  estimation::MultiposOptions o;
  o.g_mps2 = in->g_mps2;
  o.lat_rad = in->lat_rad;
  o.detection = estimation::StaticDetectionOptions::short_holds();
  o.detection.min_static_s = min_static_s;
  o.detection.init_rest_s = init_rest_s;
  o.detection.gyro_raw_per_radps = gyro_raw_per_radps;
  Result<estimation::MultiposResult> r = estimation::multipos_orientation_free(in->samples, o);
  if (!r) return report(Error::bad_input(in->log.header.source + ": " + r.error().message));
  {
    json j;
    j["accel"] = calibration_json(r->accel);
    if (r->gyro.fitted) j["gyro"] = calibration_json(r->gyro, gyro_raw_per_radps);
    j["static_intervals"] = r->statics.size();
    j["motions"] = r->motions_used;
    j["notes"] = r->notes;
    if (int rc = finish(args, *in, j, "multipos"); rc >= 0) return rc;
  }
  std::printf("orientation-free multi-position calibration of %s: %zu static intervals, %zu motions\n",
              in->log.header.source.c_str(), r->statics.size(), r->motions_used);
  print_calibration("accel", r->accel, false, 1.0);
  print_calibration("gyro", r->gyro, true, gyro_raw_per_radps);
  for (const auto& n : r->notes) std::printf("  note: %s\n", n.c_str());
  return 0;
}

int run_positions(const AnalysisArgs& args, std::optional<double> heading_deg) {
  Result<AnalysisInput> in = load_analysis_input(args, kGyro | kAccel | log::bit(log::Column::pos), "positions");
  if (!in) return report(in.error());
  // Segments: runs of one label; unlabelled samples are transitions.
  const log::LogData& d = in->log.data;
  const size_t first_data_line = in->log.header.comments.size() + in->log.header.metadata.size() + 2;
  const estimation::PositionSegments segs = estimation::position_segments(d.pos, d.pos_labels);
  if (segs.bad) {
    return report(Error::bad_input(in->log.header.source + ":" + std::to_string(first_data_line + segs.bad->begin) +
                                   " (pos): label \"" + std::string(d.pos_label(segs.bad->begin)) +
                                   "\" is neither a position (+x, -z, +z@90) nor a turn (rot:z:-360)"));
  }
  estimation::PositionsOptions o;
  o.g_mps2 = in->g_mps2;
  o.lat_rad = in->lat_rad;
  if (heading_deg) o.heading_rad = units::deg_to_rad(*heading_deg);
  // The table's encoder, when the log has it, gives the turn angles.
  const std::vector<double>& table = d[log::Column::table_deg];
  Result<estimation::PositionsResult> r = estimation::multipos_known_orientations(
      in->samples, segs.segments, o,
      in->log.header.has(log::Column::table_deg) ? std::span<const double>(table) : std::span<const double>());
  if (!r) return report(Error::bad_input(in->log.header.source + ": " + r.error().message));
  {
    json j;
    j["accel"] = calibration_json(r->accel);
    add_covariance(j["accel"], r->accel);
    if (r->gyro.fitted) {
      j["gyro"] = calibration_json(r->gyro);
      add_covariance(j["gyro"], r->gyro);
    }
    j["weights"] = {
        {"gyro_arw_radpsqrts", vec(r->gyro_arw_radpsqrts)},
        // null when the drift's walk takes that scatter (the notes say so)
        {"accel_extra_sigma_mps2", r->accel_extra_sigma_mps2.allFinite() ? vec(r->accel_extra_sigma_mps2)
                                                                         : json::array({nullptr, nullptr, nullptr})},
        {"gyro_extra_sigma_radps", vec(r->gyro_extra_sigma_radps)},
        {"gyro_turn_extra_sigma_rad", vec(r->gyro_turn_extra_sigma_rad)},
        {"turns_from_encoder", r->turns_from_encoder},
        {"segments_with_orientation", r->segments_with_orientation},
        {"drift_fitted", r->drift_fitted}};
    if (r->drift_fitted) {  // absent, not NaN, when the record cannot spare it
      j["weights"]["accel_drift_mps3"] = vec(r->accel_drift_mps3);
      if (r->gyro.fitted) j["weights"]["gyro_drift_radps2"] = vec(r->gyro_drift_radps2);
    }
    if (r->accel_six_position) {
      j["accel_six_position"] = {{"bias", vec(r->accel_six_position->bias)}, {"matrix", json::array()}};
      for (int i = 0; i < 3; ++i) {
        const auto& m = r->accel_six_position->matrix;
        j["accel_six_position"]["matrix"].push_back({m(i, 0), m(i, 1), m(i, 2)});
      }
    }
    if (r->gyro_rate_test) {
      const auto& g = *r->gyro_rate_test;
      j["gyro_rate_test"] = {{"bias", vec(g.bias)}, {"scale", vec(g.matrix.diagonal())}};
    }
    // One per orientation chain: the heading given, estimated by the gyros
    // (with its sigma) or undetermined (null, with the reason).
    json headings = json::array();
    for (const estimation::ChainHeading& h : r->headings) {
      const auto deg_or_null = [](double v) { return std::isfinite(v) ? json(rad_to_deg(v)) : json(nullptr); };
      headings.push_back({{"first_label", h.first_label},
                          {"t_begin_s", h.t_begin_s},
                          {"segments", h.segments},
                          {"source", h.source == estimation::ChainHeading::Source::kGiven       ? "given"
                                     : h.source == estimation::ChainHeading::Source::kEstimated ? "estimated"
                                                                                                : "undetermined"},
                          {"heading_deg", deg_or_null(h.heading_rad)},
                          {"sigma_heading_deg", deg_or_null(h.sigma_heading_rad)},
                          {"why", h.why}});
    }
    j["headings"] = headings;
    json res = json::array();
    for (const auto& sr : r->segments) {
      res.push_back(
          {{"label", sr.label}, {"t_begin_s", sr.t_begin_s}, {"t_end_s", sr.t_end_s}, {"residual", vec(sr.residual)}});
    }
    j["residuals"] = res;
    j["notes"] = r->notes;
    if (int rc = finish(args, *in, j, "positions"); rc >= 0) return rc;
  }
  std::printf("known-orientation calibration of %s: %zu labelled segments\n", in->log.header.source.c_str(),
              segs.segments.size());
  print_calibration("accel", r->accel, false, 1.0);
  print_calibration("gyro", r->gyro, true, 1.0);
  if (r->accel_six_position) {
    const auto& c = r->accel_six_position->bias;
    std::printf("  six-position closed form accel bias (ug): %.1f %.1f %.1f\n", mps2_to_ug(c.x()), mps2_to_ug(c.y()),
                mps2_to_ug(c.z()));
  }
  std::printf("  %-12s %10s %10s %12s %12s %12s\n", "segment", "from s", "to s", "res x", "res y", "res z");
  for (const auto& sr : r->segments) {
    const bool turn = sr.label.rfind("rot:", 0) == 0;
    const Eigen::Vector3d v =
        turn ? Eigen::Vector3d(sr.residual * rad_to_deg(1.0) * 3600.0) : Eigen::Vector3d(sr.residual * mps2_to_ug(1.0));
    std::printf("  %-12s %10.2f %10.2f %12.2f %12.2f %12.2f %s\n", sr.label.c_str(), sr.t_begin_s, sr.t_end_s, v.x(),
                v.y(), v.z(), turn ? "arcsec" : "ug");
  }
  for (const auto& n : r->notes) std::printf("  note: %s\n", n.c_str());
  return 0;
}

// ------------------------------------------------------------------ rotation

struct RotationArgs {
  double threshold_deg = 5.0;
  double min_turn_deg = 30.0;
  double false_alarm_pct = 1.0;
  double scale_sigma_ppm = 1000.0;
  double table_sigma_deg = 0.001;
  bool no_table = false;
  // Gyro noise figures (all axes); NaN: not given (white noise from the data,
  // drift from the data where it resolves one).
  double arw_degpsqrth = std::numeric_limits<double>::quiet_NaN();
  double rrw_degphpsqrth = std::numeric_limits<double>::quiet_NaN();
  double bias_instability_degph = std::numeric_limits<double>::quiet_NaN();
  double gm_sigma_degph = std::numeric_limits<double>::quiet_NaN();
  double gm_tau_s = std::numeric_limits<double>::quiet_NaN();
};

int run_rotation(const AnalysisArgs& args, const RotationArgs& ra) {
  Result<AnalysisInput> in = load_analysis_input(args, kGyro | kAccel, "rotation");
  if (!in) return report(in.error());
  Result<double> lat = in->require_lat("rotation");
  if (!lat) return report(lat.error());
  estimation::RotationOptions o;
  o.lat_rad = *lat;
  o.check_threshold_rad = deg_to_rad(ra.threshold_deg);
  o.min_turn_rad = deg_to_rad(ra.min_turn_deg);
  o.false_alarm = 0.01 * ra.false_alarm_pct;
  o.scale_factor_sigma = 1e-6 * ra.scale_sigma_ppm;
  o.table_sigma_rad = deg_to_rad(ra.table_sigma_deg);
  const auto fill = [](Eigen::Vector3d& v, double x) { v.setConstant(x); };
  fill(o.noise.white_radpsqrts, deg_to_rad(ra.arw_degpsqrth) / 60.0);
  fill(o.noise.rate_random_walk_radpsps, degph_to_radps(ra.rrw_degphpsqrth) / 60.0);
  fill(o.noise.bias_instability_radps, degph_to_radps(ra.bias_instability_degph));
  fill(o.noise.gm_sigma_radps, degph_to_radps(ra.gm_sigma_degph));
  fill(o.noise.gm_tau_s, ra.gm_tau_s);
  const bool use_table = !ra.no_table && in->log.header.has(log::Column::table_deg);
  std::span<const double> table;
  if (use_table) table = in->log.data[log::Column::table_deg];
  Result<estimation::RotationResult> r = estimation::rotation_method(in->samples, o, table);
  if (!r) return report(Error::bad_input(in->log.header.source + ": " + r.error().message));
  const auto& ls = r->least_squares;
  const auto& cf = r->closed_form;
  const auto& ck = r->checks;
  const auto& te = r->test;
  const auto degph3 = [](const Eigen::Vector3d& v) {
    return json::array({radps_to_degph(v.x()), radps_to_degph(v.y()), radps_to_degph(v.z())});
  };
  {
    json j;
    j["method"] = "least_squares";
    j["azimuth_deg"] = rad_to_deg(ls.azimuth_rad);
    j["rotation_deg"] = rad_to_deg(ls.rotation_rad);
    j["gyro_bias_radps"] = vec(ls.gyro_bias_radps);
    j["sigma_azimuth_deg"] = rad_to_deg(ls.sigma_azimuth_rad);
    j["sigma_rotation_deg"] = rad_to_deg(ls.sigma_rotation_rad);
    j["sigma_gyro_bias_radps"] = vec(ls.sigma_gyro_bias_radps);
    j["azimuth_floor_deg"] = rad_to_deg(r->azimuth_floor_rad);
    // The paper's Eq. 22 values, for reference; usable is the calibrated test's.
    j["checks"] = {{"A_rotation_closed_form_deg", rad_to_deg(ck.A_rad)},
                   {"B_rotation_integrated_deg", rad_to_deg(ck.B_rad)},
                   {"C_azimuth_x_deg", rad_to_deg(ck.C_rad)},
                   {"D_azimuth_y_deg", rad_to_deg(ck.D_rad)},
                   {"threshold_deg", ra.threshold_deg},
                   {"rotation_ok", ck.rotation_ok},
                   {"azimuth_ok", ck.azimuth_ok},
                   {"eq22_ok", ck.rotation_ok && ck.azimuth_ok},
                   {"z_change_degph", radps_to_degph(ck.z_change_radps)},
                   {"sigma_z_change_degph", radps_to_degph(ck.sigma_z_change_radps)},
                   {"z_ok", ck.z_ok},
                   {"usable", te.usable}};
    j["test"] = {{"chi2", te.chi2},
                 {"dof", te.dof},
                 {"p_value", te.p_value},
                 {"false_alarm", te.false_alarm},
                 {"chi2_limit", te.chi2_limit},
                 {"usable", te.usable},
                 {"white_noise", te.white_source},
                 {"drift", te.drift_source},
                 {"sigma_drift_change_degph", degph3(r->sigma_drift_change_radps)}};
    j["scale_factor_error_ppm"] = 1e6 * r->scale_factor_error;
    j["sigma_scale_factor_error_ppm"] = 1e6 * r->sigma_scale_factor_error;
    j["table_used"] = use_table;
    if (use_table) j["table_reversed"] = r->table_reversed;
    json periods = json::array();
    for (const auto& p : r->periods) {
      json q = {{"t_s", {p.interval.t_begin_s, p.interval.t_end_s}},
                {"heading_deg", rad_to_deg(p.heading_rad)},
                {"tilt_deg", {rad_to_deg(p.roll_rad), rad_to_deg(p.pitch_rad)}},
                {"gyro_mean_radps", vec(p.gyro_mean_radps)},
                {"sigma_white_degph", degph3(p.sigma_white_radps)},
                {"residual_degph", degph3(p.residual_radps)}};
      if (p.has_table) q["table_deg"] = rad_to_deg(p.table_rad);
      periods.push_back(q);
    }
    j["periods"] = periods;
    json turns = json::array();
    for (const auto& t : r->turns) {
      json q = {{"fitted_deg", rad_to_deg(t.fitted_rad)},
                {"sigma_fitted_deg", rad_to_deg(t.sigma_fitted_rad)},
                {"integrated_deg", rad_to_deg(t.integrated_rad)},
                {"sigma_integrated_deg", rad_to_deg(t.sigma_integrated_rad)},
                {"duration_s", t.duration_s}};
      if (t.has_table) q["table_deg"] = rad_to_deg(t.table_rad), q["sigma_table_deg"] = rad_to_deg(t.sigma_table_rad);
      turns.push_back(q);
    }
    j["turns"] = turns;
    j["closed_form"] = {{"azimuth_deg", rad_to_deg(cf.azimuth_rad)},
                        {"rotation_deg", rad_to_deg(cf.rotation_rad)},
                        {"gyro_bias_radps", vec(cf.gyro_bias_radps)}};
    j["tilt_before_deg"] = {rad_to_deg(r->roll_before_rad), rad_to_deg(r->pitch_before_rad)};
    j["tilt_after_deg"] = {rad_to_deg(r->roll_after_rad), rad_to_deg(r->pitch_after_rad)};
    j["before_s"] = {r->before.t_begin_s, r->before.t_end_s};
    j["after_s"] = {r->after.t_begin_s, r->after.t_end_s};
    if (int rc = finish(args, *in, j, "rotation"); rc >= 0) return rc;
  }
  std::printf("rotation method on %s (latitude %.4f deg)\n", in->log.header.source.c_str(), rad_to_deg(*lat));
  std::printf("  %zu static periods, %zu turn(s)%s; closed form on %.1f..%.1f s and %.1f..%.1f s\n", r->periods.size(),
              r->turns.size(), use_table ? ", table encoder used" : "", r->before.t_begin_s, r->before.t_end_s,
              r->after.t_begin_s, r->after.t_end_s);
  std::printf("  %-22s %12s %12s %12s\n", "", "least sq.", "1-sigma", "closed form");
  std::printf("  %-22s %12.4f %12.4f %12.4f\n", "azimuth (deg)", rad_to_deg(ls.azimuth_rad),
              rad_to_deg(ls.sigma_azimuth_rad), rad_to_deg(cf.azimuth_rad));
  std::printf("  %-22s %12.4f %12.4f %12.4f\n", "turn (deg)", rad_to_deg(ls.rotation_rad),
              rad_to_deg(ls.sigma_rotation_rad), rad_to_deg(cf.rotation_rad));
  const char* axes[] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    std::printf("  gyro bias %s (deg/h)     %12.4f %12.4f %12.4f\n", axes[i], radps_to_degph(ls.gyro_bias_radps[i]),
                radps_to_degph(ls.sigma_gyro_bias_radps[i]), radps_to_degph(cf.gyro_bias_radps[i]));
  }
  std::printf("  white-noise limit on azimuth: %.4f deg\n", rad_to_deg(r->azimuth_floor_rad));
  std::printf("  test: chi2 %.3f on %d dof, p = %.4f (false alarm %.2g %%) -> %s\n", te.chi2, te.dof, te.p_value,
              100.0 * te.false_alarm, te.usable ? "usable" : "NOT usable");
  std::printf("  noise: white from the %s; drift %s\n", te.white_source.c_str(), te.drift_source.c_str());
  std::printf("  Eq. 22 (paper, reference; threshold %.2f deg): |A-B| = %.3f deg %s, |C-D| = %.3f deg %s\n",
              ra.threshold_deg, rad_to_deg(ck.rotation_gap_rad()), ck.rotation_ok ? "ok" : "over",
              rad_to_deg(ck.azimuth_gap_rad()), ck.azimuth_ok ? "ok" : "over");
  std::printf("  z gyro change over the turn: %.4f deg/h (3-sigma %.4f) %s\n", radps_to_degph(ck.z_change_radps),
              3.0 * radps_to_degph(ck.sigma_z_change_radps), ck.z_ok ? "ok" : "FAIL");
  return 0;
}

// --------------------------------------------------------------------- allan

const char* noise_type_name(int alpha) {
  switch (alpha) {
    case 2:
      return "white PM";
    case 1:
      return "flicker PM";
    case 0:
      return "white FM";
    case -1:
      return "flicker FM";
    default:
      return "random-walk FM";
  }
}

// One IEEE 952 term in JSON (SI): {value, sigma, lo, hi} when resolved,
// {upper_bound} when the data cannot resolve it.
json term_json(const estimation::NoiseTermEstimate& t) {
  if (t.resolved) return {{"value", t.value}, {"sigma", t.sigma}, {"lo", t.lo}, {"hi", t.hi}};
  return {{"upper_bound", std::isfinite(t.upper_bound) ? json(t.upper_bound) : json(nullptr)}};
}

json terms_json(const estimation::NoiseTerms& t) {
  json b_flat = term_json(t.B_flat);
  b_flat["tau_s"] = t.B_flat_tau_s;
  return {{"Q", term_json(t.Q_term)},       {"N", term_json(t.N_term)},
          {"B", term_json(t.B_term)},       {"B_flat", b_flat},
          {"K", term_json(t.K_term)},       {"R", term_json(t.R_term)},
          {"chi2_per_dof", t.chi2_per_dof}, {"sigma_scale", t.sigma_scale}};
}

// A term in display units: "v +- s unit" or "< bound unit".
std::string term_text(const estimation::NoiseTermEstimate& t, double scale, const char* unit) {
  char buf[96];
  if (t.resolved) {
    std::snprintf(buf, sizeof buf, "%.4g +- %.2g %s", t.value * scale, t.sigma * scale, unit);
  } else {
    std::snprintf(buf, sizeof buf, "< %.3g %s", t.upper_bound * scale, unit);
  }
  return buf;
}

// The imu.yaml of Kalibr (also read by OpenVINS and VINS): noise densities
// and random walks, the worst axis of each triad. A density N is the white
// noise of the rate in unit * sqrt(s), which is unit / sqrt(Hz); a random
// walk K, unit / sqrt(s), is unit/s / sqrt(Hz): the numbers carry over.
int write_kalibr(const AnalysisInput& in, const std::vector<std::pair<Channel, estimation::NoiseTerms>>& terms) {
  struct Worst {
    double n = 0.0, k = 0.0;
    std::string n_axis, k_axis;
    bool k_bound = false, n_bound = false;
    int axes = 0;
  } gyro, accel;
  for (const auto& [ch, t] : terms) {
    Worst& w = ch.gyro ? gyro : accel;
    const std::string name(log::column_name(ch.column));
    const double n = t.N_term.resolved ? t.N_term.value : t.N_term.upper_bound;
    const double k = t.K_term.resolved ? t.K_term.value : t.K_term.upper_bound;
    ++w.axes;
    if (std::isfinite(n) && n >= w.n) w.n = n, w.n_axis = name, w.n_bound = !t.N_term.resolved;
    if (std::isfinite(k) && k >= w.k) w.k = k, w.k_axis = name, w.k_bound = !t.K_term.resolved;
  }
  if (gyro.axes == 0 || accel.axes == 0) {
    return report(Error::bad_input(in.log.header.source +
                                   ": --format kalibr needs gyro and accelerometer channels (gx gy "
                                   "gz ax ay az); this log has " +
                                   std::string(gyro.axes ? "no accelerometers" : "no gyros")));
  }
  const auto bound_note = [](bool bound) {
    return bound ? " (an UPPER BOUND: this record does not resolve the term; record longer)" : "";
  };
  std::printf("# IMU noise model for Kalibr (imu.yaml; also read by OpenVINS and VINS) from %s:\n",
              in.log.header.source.c_str());
  std::printf("# IEEE 952 terms of the Allan deviation, the worst (largest) axis of each triad.\n");
  std::printf("# noise density = N (white rate noise), random walk = K (rate random walk); continuous time.\n");
  std::printf("\n# Accelerometers\n");
  std::printf("accelerometer_noise_density: %.6e  # m/s^2/sqrt(Hz), axis %s%s\n", accel.n, accel.n_axis.c_str(),
              bound_note(accel.n_bound));
  std::printf("accelerometer_random_walk: %.6e  # m/s^3/sqrt(Hz), axis %s%s\n", accel.k, accel.k_axis.c_str(),
              bound_note(accel.k_bound));
  std::printf("\n# Gyroscopes\n");
  std::printf("gyroscope_noise_density: %.6e  # rad/s/sqrt(Hz), axis %s%s\n", gyro.n, gyro.n_axis.c_str(),
              bound_note(gyro.n_bound));
  std::printf("gyroscope_random_walk: %.6e  # rad/s^2/sqrt(Hz), axis %s%s\n", gyro.k, gyro.k_axis.c_str(),
              bound_note(gyro.k_bound));
  std::printf("\nrostopic: /imu0  # the IMU's ROS topic: set it to yours\n");
  std::printf("update_rate: %.6g  # Hz, the log's sample rate\n", in.rate_hz);
  return 0;
}

// The Allan deviation always (the noise terms and the `adev` key come from
// it); with --kind mdev or tdev that curve beside it under its own key.
int run_allan(const AnalysisArgs& args, int per_octave, const std::string& kind_name, const std::string& format) {
  if (format == "kalibr" && (args.json || args.save)) {
    return report(Error::bad_input("--format kalibr writes YAML: leave out --json and --save"));
  }
  Result<AnalysisInput> in = load_analysis_input(args, 0, "allan", false);  // the columns alone
  if (!in) return report(in.error());
  if (Status s = check_uniform(*in, "allan"); !s) return report(s.error());
  estimation::AllanKind kind = estimation::AllanKind::adev;
  if (!estimation::parse_allan_kind(kind_name, &kind)) {
    return report(Error::bad_input("--kind " + kind_name + ": use adev, mdev or tdev"));
  }
  estimation::AllanOptions o;
  o.per_octave = per_octave;
  json j;
  j["kind"] = estimation::allan_kind_name(kind);
  json& adev = j["adev"];
  json& lo = j["adev_lo"];
  json& hi = j["adev_hi"];
  json& edf = j["edf"];
  json& types = j["noise_type"];
  json& noise = j["noise"];
  const auto finite_or_null = [](const std::vector<double>& v) {
    json a = json::array();
    for (double x : v) a.push_back(std::isfinite(x) ? json(x) : json(nullptr));
    return a;
  };
  // The channels are independent: up to two at once, each on one thread (the
  // whole of each estimator parallel, not just its sums). Results are
  // assembled in channel order, so the output does not depend on the timing.
  struct ChannelResult {
    Result<estimation::AllanCurve> curve = Error::bad_input("not computed");
    Result<estimation::AllanCurve> other = Error::bad_input("not computed");
    estimation::NoiseTerms terms;
  };
  const std::vector<Channel> chans = channels_of(in->log.header);
  std::vector<ChannelResult> res(chans.size());
  {
    estimation::AllanOptions one = o;
    one.threads = chans.size() == 1 ? 0 : 1;  // one channel: its sums on both cores
    std::atomic<size_t> next{0};
    const auto work = [&] {
      for (size_t i; (i = next.fetch_add(1)) < chans.size();) {
        const auto& x = in->log.data[chans[i].column];
        res[i].curve = estimation::allan_deviation(x, 1.0 / in->rate_hz, one);
        if (!res[i].curve) continue;
        res[i].terms = estimation::fit_noise_terms(*res[i].curve);
        if (kind != estimation::AllanKind::adev) {
          estimation::AllanOptions ok = one;
          ok.kind = kind;
          res[i].other = estimation::allan_deviation(x, 1.0 / in->rate_hz, ok);
        }
      }
    };
    const unsigned hw = std::clamp(std::thread::hardware_concurrency(), 1u, 2u);
    std::vector<std::thread> pool;
    for (unsigned t = 1; t < std::min<size_t>(hw, chans.size()); ++t) pool.emplace_back(work);
    work();
    for (auto& t : pool) t.join();
  }
  std::vector<std::pair<Channel, estimation::NoiseTerms>> terms;
  for (size_t i = 0; i < chans.size(); ++i) {
    const Channel& ch = chans[i];
    const Result<estimation::AllanCurve>& c = res[i].curve;
    if (!c) return report(Error::bad_input(in->log.header.source + ": " + c.error().message));
    const std::string name(log::column_name(ch.column));
    j["tau_s"] = c->tau_s;
    adev[name] = c->adev;
    lo[name] = c->adev_lo;
    hi[name] = finite_or_null(c->adev_hi);  // null: no upper bound at this confidence
    edf[name] = c->edf;
    json t = json::array();
    for (int a : c->alpha) t.push_back(noise_type_name(a));
    types[name] = t;
    if (kind != estimation::AllanKind::adev) {
      const Result<estimation::AllanCurve>& k = res[i].other;
      if (!k) return report(Error::bad_input(in->log.header.source + ": " + k.error().message));
      const std::string key = estimation::allan_kind_name(kind);
      j[key][name] = k->adev;
      j[key + "_lo"][name] = k->adev_lo;
      j[key + "_hi"][name] = finite_or_null(k->adev_hi);
      j[key + "_edf"][name] = k->edf;
    }
    const estimation::NoiseTerms& nt = res[i].terms;
    noise[name] = {{"N", nt.N}, {"B", nt.B}, {"K", nt.K}};
    j["noise_terms"][name] = terms_json(nt);
    terms.emplace_back(ch, nt);
  }
  if (format == "kalibr") return write_kalibr(*in, terms);
  {
    j["confidence"] =
        "68.3 % (edf from the noise type identified at each tau, lag-1 autocorrelation; NIST SP 1065; exact "
        "chi-square quantiles)";
    j["estimator"] =
        "fully overlapping (every start point); mdev: modified Allan deviation; tdev: total deviation (SP 1065 eq. "
        "25)";
    if (int rc = finish(args, *in, j, "allan"); rc >= 0) return rc;
  }
  std::printf("Allan deviation of %s: %zu samples at %.2f Hz, %zu cluster sizes from %.4g to %.4g s\n",
              in->log.header.source.c_str(), in->log.data.rows(), in->rate_hz, j["tau_s"].size(),
              j["tau_s"].front().get<double>(), j["tau_s"].back().get<double>());
  std::printf(
      "  IEEE 952 terms, 1-sigma from the fit's covariance; \"<\": not resolved by this record (about 97.7 %% "
      "upper bound)\n");
  for (const auto& [ch, t] : terms) {
    const std::string name(log::column_name(ch.column));
    const bool g = ch.gyro;
    // Gyro: deg/rt-h, deg/h, deg/h/rt-h, arcsec, deg/h/h; accelerometer: m/s/rt-h, micro-g, micro-g/rt-h, m/s,
    // micro-g/h.
    const double n_scale = g ? radpsqrts_to_degpsqrth(1.0) : mpspsqrts_to_mpspsqrth(1.0);
    const double b_scale = g ? radps_to_degph(1.0) : mps2_to_ug(1.0);
    const double q_scale = g ? rad_to_deg(1.0) * 3600.0 : 1.0;
    std::printf("  %-3s N %s, B %s (flat: %s at %.3g s), K %s, Q %s, R %s%s\n", name.c_str(),
                term_text(t.N_term, n_scale, g ? "deg/rt-h" : "m/s/rt-h").c_str(),
                term_text(t.B_term, b_scale, g ? "deg/h" : "ug").c_str(),
                term_text(t.B_flat, b_scale, g ? "deg/h" : "ug").c_str(), t.B_flat_tau_s,
                term_text(t.K_term, b_scale * 60.0, g ? "deg/h/rt-h" : "ug/rt-h").c_str(),
                term_text(t.Q_term, q_scale, g ? "arcsec" : "m/s").c_str(),
                term_text(t.R_term, b_scale * 3600.0, g ? "deg/h/h" : "ug/h").c_str(),
                t.sigma_scale > 1.0 ? " (model does not fit the curve well: sigmas scaled up)" : "");
  }
  return 0;
}

// ------------------------------------------------------------------------ gm

// Every channel (or those of --channels) is reported; one whose drift cannot
// be identified says so and why, and does not fail the others. Exit 2 only
// for unusable input (no such channel, non-uniform sampling, a record too
// short for the low-pass).
int run_gm(const AnalysisArgs& args, double stopband_hz, const std::vector<std::string>& only) {
  Result<AnalysisInput> in = load_analysis_input(args, 0, "gm");
  if (!in) return report(in.error());
  if (Status s = check_uniform(*in, "gm"); !s) return report(s.error());
  std::vector<Channel> chans;
  for (const Channel& ch : channels_of(in->log.header)) {
    const std::string name(log::column_name(ch.column));
    if (only.empty() || std::find(only.begin(), only.end(), name) != only.end()) chans.push_back(ch);
  }
  for (const std::string& want : only) {
    bool found = false;
    for (const Channel& ch : chans) found = found || want == log::column_name(ch.column);
    if (!found) {
      return report(Error::bad_input(in->log.header.source + ": --channels " + want +
                                     ": no such channel in the log (gx gy gz ax ay az that the header names)"));
    }
  }
  if (chans.empty()) return report(Error::bad_input(in->log.header.source + ": no gyro or accelerometer channels"));
  estimation::GaussMarkovOptions o;
  o.lowpass_stopband_hz = stopband_hz;
  json j;
  std::vector<std::pair<Channel, estimation::GaussMarkovFit>> fits;
  for (const Channel& ch : chans) {
    Result<estimation::GaussMarkovFit> f = estimation::fit_gauss_markov(in->log.data[ch.column], in->rate_hz, o);
    const std::string name(log::column_name(ch.column));
    if (!f) return report(Error::bad_input(in->log.header.source + ": channel " + name + ": " + f.error().message));
    if (f->identified) {
      j[name] = {{"identified", true},
                 {"tau_s", f->tau_s},
                 {"sigma", f->sigma},
                 {"tau_sigma_limit_s", f->tau_sigma_limit_s},
                 {"tau_sigma_s", f->tau_sigma_s},
                 {"sigma_sigma", f->sigma_sigma},
                 {"tau_short_record", f->tau_short_record},
                 {"correlation_z", f->correlation_z}};
    } else {
      j[name] = {{"identified", false}, {"reason", f->reason}, {"tau_s", nullptr}, {"sigma", nullptr}};
      // The significance test's statistic, where it was reached (null where the fit stopped before it).
      j[name]["correlation_z"] = std::isfinite(f->correlation_z) ? json(f->correlation_z) : json(nullptr);
    }
    fits.emplace_back(ch, *f);
  }
  if (int rc = finish(args, *in, j, "gm"); rc >= 0) return rc;
  std::printf("Gauss-Markov fit of %s (Chebyshev II low-pass, stopband %.4g Hz)\n", in->log.header.source.c_str(),
              stopband_hz);
  for (const auto& [ch, f] : fits) {
    const std::string name(log::column_name(ch.column));
    if (!f.identified) {
      std::printf("  %-4s not identified: %s\n", name.c_str(), f.reason.c_str());
    } else {
      const double scale = ch.gyro ? radps_to_degph(1.0) : mps2_to_ug(1.0);
      std::printf("  %-4s tau %9.1f +- %.1f s (record-length limit +-%.1f s)  sigma %10.5g +- %.2g %s%s\n",
                  name.c_str(), f.tau_s, f.tau_sigma_s, f.tau_sigma_limit_s, f.sigma * scale, f.sigma_sigma * scale,
                  ch.gyro ? "deg/h" : "ug",
                  f.tau_short_record ? "  (record under 60 tau: tau is likely short, record longer)" : "");
    }
  }
  return 0;
}

}  // namespace

void add_analyze_command(CLI::App& app, Action& action) {
  CLI::App* analyze =
      app.add_subcommand("analyze", "Run an estimation method on a recorded log (offline; moves nothing)");
  analyze->require_subcommand(1);

  {
    auto args = std::make_shared<AnalysisArgs>();
    auto a = std::make_shared<AlignArgs>();
    CLI::App* cmd = analyze->add_subcommand(
        "align",
        "Stationary alignment: coarse leveling and gyrocompassing, then the 15-state Kalman filter\n"
        "(leveling, then gyrocompassing; adaptive measurement covariance; RTS smoother). Prints the\n"
        "attitude at the last sample with its 1-sigma.");
    add_analysis_args(*cmd, *args);
    cmd->add_option("--gyro-bias-sigma", a->gyro_bias_sigma_degph, "Prior 1-sigma of the gyro turn-on bias, deg/h");
    cmd->add_option("--accel-bias-sigma", a->accel_bias_sigma_ug, "Prior 1-sigma of the accelerometer bias, micro-g");
    cmd->add_option("--gm-tau-gyro", a->gyro_gm_tau_s, "Gauss-Markov time constant of the gyros, s")
        ->check(CLI::PositiveNumber);
    cmd->add_option("--gm-tau-accel", a->accel_gm_tau_s, "Gauss-Markov time constant of the accelerometers, s")
        ->check(CLI::PositiveNumber);
    cmd->add_option("--step", a->step_s, "Filter update interval, s")->check(CLI::Range(0.01, 60.0));
    cmd->add_option("--leveling", a->leveling_s, "Length of the leveling phase, s")->check(CLI::NonNegativeNumber);
    cmd->add_option("--arw", a->arw_degpsqrth, "Gyro angle random walk, deg/rt-h (default: from the data)")
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--vrw", a->vrw_ug_psqrthz, "Accelerometer white noise, micro-g/rt-Hz (default: from the data)")
        ->check(CLI::NonNegativeNumber);
    cmd->add_flag("--no-adaptive", a->no_adaptive, "Keep the measurement covariance fixed");
    cmd->add_option("--base", a->base,
                    "static, disturbed (sway, vibration: inertial-frame coarse alignment, no rate measurement)\n"
                    "or auto (the default: from the gyro and accelerometer spread against their noise)")
        ->check(CLI::IsMember({"auto", "static", "disturbed"}));
    cmd->add_option("--gyro-bias", a->gyro_bias_file,
                    "Gyro biases with their sigmas from a rotation-method result (the JSON of analyze rotation\n"
                    "--json): subtracted from the data, the sigmas replace the prior");
    cmd->add_option("--gyro-bias-trial", a->gyro_bias_trial,
                    "Or from a stored trial's rotation measurements (analyze rotation --save, or a\n"
                    "procedure's rotation step), in --db or --gyro-bias-db");
    cmd->add_option("--gyro-bias-db", a->gyro_bias_db, "The store of --gyro-bias-trial (default: --db)");
    cmd->add_option("--history", a->history_csv,
                    "Write the estimates and 1-sigma bounds per filter step to a CSV file");
    cmd->callback([&action, args, a] { action = [args, a] { return run_align(*args, *a); }; });
  }

  {
    auto args = std::make_shared<AnalysisArgs>();
    auto ra = std::make_shared<RotationArgs>();
    CLI::App* cmd = analyze->add_subcommand(
        "rotation",
        "The paper's rotate-about-the-vertical method: static records with turns about the vertical between\n"
        "them (one turn of 90 deg or more; every static record and turn is used, and the table_deg column\n"
        "when present). Gyro biases, azimuth and turns by least squares with 1-sigma, usable decided by a\n"
        "chi-square test of its residuals; the corrected closed form and the paper's Eq. 22 beside it.");
    add_analysis_args(*cmd, *args);
    cmd->add_option("--threshold", ra->threshold_deg, "Eq. 22 threshold of the paper's reference checks, deg")
        ->check(CLI::PositiveNumber);
    cmd->add_option("--min-turn", ra->min_turn_deg, "Smallest turn for the closed form, deg")
        ->check(CLI::Range(5.0, 180.0));
    cmd->add_option("--false-alarm", ra->false_alarm_pct, "False-alarm rate of the usable test, percent")
        ->check(CLI::Range(0.001, 49.0));
    cmd->add_option("--scale-sigma", ra->scale_sigma_ppm, "1-sigma of the z gyro's scale factor, ppm")
        ->check(CLI::PositiveNumber);
    cmd->add_option("--table-sigma", ra->table_sigma_deg, "1-sigma of the table encoder's angle, deg")
        ->check(CLI::PositiveNumber);
    cmd->add_flag("--no-table", ra->no_table, "Ignore the table_deg column");
    cmd->add_option("--arw", ra->arw_degpsqrth, "Gyro angle random walk, deg/rt-h (default: from the data)")
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--rrw", ra->rrw_degphpsqrth, "Gyro rate random walk, deg/h/rt-h (drift between the periods)")
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--bias-instability", ra->bias_instability_degph, "Gyro bias instability (flicker), deg/h")
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--gm-sigma", ra->gm_sigma_degph, "Gyro Gauss-Markov drift 1-sigma, deg/h (with --gm-tau)")
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--gm-tau", ra->gm_tau_s, "Gyro Gauss-Markov time constant, s")->check(CLI::PositiveNumber);
    cmd->callback([&action, args, ra] { action = [args, ra] { return run_rotation(*args, *ra); }; });
  }
  {
    auto args = std::make_shared<AnalysisArgs>();
    auto raw = std::make_shared<double>(1.0);
    CLI::App* cmd = analyze->add_subcommand(
        "multipos",
        "Orientation-free multi-position calibration: static intervals found automatically (10 or more,\n"
        "12+ recommended, holds of 1 s or more, 10 s rest at the start; the unit may be uncalibrated);\n"
        "accelerometers by the gravity norm, gyros by integrating\n"
        "between static intervals. Bias, matrix (corrected = matrix * (raw - bias)) and 1-sigma.");
    add_analysis_args(*cmd, *args);
    auto min_static = std::make_shared<double>(1.0);
    auto init_rest = std::make_shared<double>(10.0);
    cmd->add_option("--gyro-raw-per-radps", *raw, "Nominal gyro unit of the log (57.2958 for deg/s)")
        ->check(CLI::PositiveNumber);
    cmd->add_option("--min-static", *min_static, "Shortest static hold used, s (to within half a second)")
        ->check(CLI::Range(0.25, 3600.0));
    cmd->add_option("--init-rest", *init_rest, "Length of the rest that starts the log, s")
        ->check(CLI::Range(1.0, 3600.0));
    cmd->callback([&action, args, raw, min_static, init_rest] {
      action = [args, raw, min_static, init_rest] { return run_multipos(*args, *raw, *min_static, *init_rest); };
    });
  }
  {
    auto args = std::make_shared<AnalysisArgs>();
    CLI::App* cmd = analyze->add_subcommand(
        "positions",
        "Known-orientation calibration (6, 12, 24 positions; rate tests): the pos column labels static\n"
        "segments with the body axis pointing up (+x, -z, +z@90) and turns with axis and angle\n"
        "(rot:z:-360). Weighted least squares (each equation by its own noise) with the full\n"
        "covariance and residuals per segment; six-position closed form beside it. Turn angles from\n"
        "the table_deg column when present.");
    add_analysis_args(*cmd, *args);
    auto heading = std::make_shared<std::optional<double>>();
    cmd->add_option("--heading", *heading,
                    "Azimuth of the first position's body x (y when x is vertical), deg from north:\n"
                    "the earth rate is then removed for every turn axis and static axis")
        ->check(CLI::Range(-360.0, 360.0));
    cmd->callback([&action, args, heading] { action = [args, heading] { return run_positions(*args, *heading); }; });
  }
  {
    auto args = std::make_shared<AnalysisArgs>();
    auto per_octave = std::make_shared<int>(4);
    CLI::App* cmd = analyze->add_subcommand(
        "allan",
        "Fully overlapping Allan deviation of every channel with 68 % confidence intervals (edf\n"
        "for the noise type found at each tau), optionally the modified or total deviation, and\n"
        "the IEEE 952 noise terms N (random walk), B (bias instability, fitted and flat-region),\n"
        "K (rate random walk), Q (quantisation), R (rate ramp), each with its 1-sigma or an upper bound.");
    add_analysis_args(*cmd, *args);
    auto kind = std::make_shared<std::string>("adev");
    cmd->add_option("--per-octave", *per_octave, "Cluster sizes per octave")->check(CLI::Range(1, 64));
    cmd->add_option("--kind", *kind,
                    "adev (fully overlapping Allan), mdev (modified Allan) or tdev (total deviation, NIST SP 1065;\n"
                    "not the time deviation); the Allan deviation and the noise terms are always given")
        ->check(CLI::IsMember({"adev", "mdev", "tdev"}));
    auto format = std::make_shared<std::string>("text");
    cmd->add_option("--format", *format,
                    "text (the default; --json for JSON) or kalibr: the imu.yaml of Kalibr, OpenVINS and VINS\n"
                    "(noise densities = N, random walks = K, the worst axis of each triad) on stdout")
        ->check(CLI::IsMember({"text", "kalibr"}));
    cmd->callback([&action, args, per_octave, kind, format] {
      action = [args, per_octave, kind, format] { return run_allan(*args, *per_octave, *kind, *format); };
    });
  }
  {
    auto args = std::make_shared<AnalysisArgs>();
    auto stopband = std::make_shared<double>(0.05);
    CLI::App* cmd = analyze->add_subcommand(
        "gm",
        "Gauss-Markov time constant and sigma per channel: 6-pole Chebyshev II low-pass, autocorrelation,\n"
        "fit of sigma^2 exp(-|tau|/T) (the paper's Section 3). A channel whose drift cannot be identified\n"
        "is reported with identified: false and the reason; the others keep their fit.");
    add_analysis_args(*cmd, *args);
    auto only = std::make_shared<std::vector<std::string>>();
    cmd->add_option("--stopband", *stopband, "Low-pass stopband edge, Hz (well above 1/(2 pi tau))")
        ->check(CLI::PositiveNumber);
    cmd->add_option("--channels", *only, "Only these channels, e.g. gx,gy (default: every one in the log)")
        ->delimiter(',')
        ->check(CLI::IsMember({"gx", "gy", "gz", "ax", "ay", "az"}));
    cmd->callback([&action, args, stopband, only] {
      action = [args, stopband, only] { return run_gm(*args, *stopband, *only); };
    });
  }
}

}  // namespace ratebench::cli
