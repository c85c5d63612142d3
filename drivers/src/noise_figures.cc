#include "ratebench/drivers/noise_figures.h"

#include "ratebench/config/yaml_fields.h"
#include "ratebench/core/units.h"

namespace ratebench::drivers {

using config::Dimension;
using config::Fields;

namespace {

// One figure, if present: read, converted by `to_stored` into the unit kept
// (the technician's), then checked positive and at most `max_stored`.
Status figure(const Fields& f, const ReadQuantity& read, const char* key, Dimension d, double to_stored,
              double max_stored, const char* max_text, double* out) {
  if (!f.has(key)) return Status::success();
  const YAML::Node n = f.node()[key];
  Result<double> v = read(n, d);
  if (!v) return Error::bad_input(v.error().message + " (in \"" + key + "\")");
  const double stored = *v * to_stored;
  if (!(stored > 0.0)) return f.error(n, std::string(key) + " must be positive");
  if (!(stored <= max_stored)) return f.error(n, std::string(key) + " must be at most " + max_text);
  *out = stored;
  return Status::success();
}

const double kPerDegph = 1.0 / units::degph_to_radps(1.0);  // kGyroBias is rad/s inside
const double kPerUg = 1.0 / units::ug_to_mps2(1.0);         // kAccelBias is m/s^2 inside

}  // namespace

Result<GyroNoise> read_gyro_noise(const Fields& f, const ReadQuantity& read) {
  RB_CHECK(f.expect_map({"arw", "rrw", "bias_instability", "gm_sigma", "gm_tau"}));
  GyroNoise g;
  RB_CHECK(figure(f, read, "arw", Dimension::kRandomWalk, 1.0, 100.0, "100 deg/sqrt(h)", &g.arw_degpsqrth));
  RB_CHECK(figure(f, read, "rrw", Dimension::kRateRandomWalk, 1.0, 1e4, "10000 deg/h/sqrt(h)", &g.rrw_degphpsqrth));
  RB_CHECK(figure(f, read, "bias_instability", Dimension::kGyroBias, kPerDegph, 1e4, "10000 deg/h",
                  &g.bias_instability_degph));
  RB_CHECK(figure(f, read, "gm_sigma", Dimension::kGyroBias, kPerDegph, 1e4, "10000 deg/h", &g.gm_sigma_degph));
  RB_CHECK(figure(f, read, "gm_tau", Dimension::kTime, 1.0, 1e7, "10^7 s", &g.gm_tau_s));
  if (std::isnan(g.gm_sigma_degph) != std::isnan(g.gm_tau_s))
    return f.error("gyro_noise: gm_sigma and gm_tau go together (a Gauss-Markov drift needs both)");
  if (!g.given()) return f.error("gyro_noise: give at least one figure (arw, rrw, bias_instability, gm_sigma)");
  g.where = f.where();
  return g;
}

Result<AccelNoise> read_accel_noise(const Fields& f, const ReadQuantity& read) {
  // The white noise is the record's to measure (fine alignment does): say so
  // rather than only "unknown key".
  if (f.has("vrw"))
    return f.error(f.node()["vrw"],
                   "accel_noise: vrw is not a figure here (fine alignment measures the accelerometers' white noise "
                   "from its record); give gm_sigma and gm_tau");
  RB_CHECK(f.expect_map({"gm_sigma", "gm_tau"}));
  AccelNoise a;
  RB_CHECK(figure(f, read, "gm_sigma", Dimension::kAccelBias, kPerUg, 1e5, "100000 ug", &a.gm_sigma_ug));
  RB_CHECK(figure(f, read, "gm_tau", Dimension::kTime, 1.0, 1e7, "10^7 s", &a.gm_tau_s));
  if (std::isnan(a.gm_sigma_ug) || std::isnan(a.gm_tau_s))
    return f.error("accel_noise: give gm_sigma and gm_tau (the accelerometers' Gauss-Markov drift)");
  a.where = f.where();
  return a;
}

}  // namespace ratebench::drivers
