#include "ratebench/procedures/method_outputs.h"

#include "ratebench/core/units.h"

namespace ratebench::procedures {

namespace {

using config::Dimension;
constexpr double kDeg = units::rad_to_deg(1.0);
constexpr double kDegph = units::radps_to_degph(1.0);
constexpr double kUg = units::mps2_to_ug(1.0);
constexpr double kPpm = 1e6;
constexpr double kDegpsqrth = units::radpsqrts_to_degpsqrth(1.0);

constexpr MethodOutput angle(std::string_view m, std::string_view k, bool circular = false) {
  return {m, k, Dimension::kAngle, "rad", "deg", kDeg, circular};
}
constexpr MethodOutput gyro(std::string_view m, std::string_view k) {
  return {m, k, Dimension::kGyroBias, "rad/s", "deg/h", kDegph, false};
}
constexpr MethodOutput accel(std::string_view m, std::string_view k) {
  return {m, k, Dimension::kAccelBias, "m/s^2", "ug", kUg, false};
}
constexpr MethodOutput ratio(std::string_view m, std::string_view k) {
  return {m, k, Dimension::kRatio, "1", "ppm", kPpm, false};
}

constexpr MethodOutput kOutputs[] = {
    gyro("static", "gyro_x"),
    gyro("static", "gyro_y"),
    gyro("static", "gyro_z"),
    accel("static", "accel_x"),
    accel("static", "accel_y"),
    accel("static", "accel_z"),
    {"static", "temp", Dimension::kTemperature, "degC", "degC", 1.0, false},
    angle("leveling", "roll"),
    angle("leveling", "pitch"),
    {"leveling", "level_x", Dimension::kAngle, "deg", "deg", 1.0, false},  // the level reads deg
    {"leveling", "level_y", Dimension::kAngle, "deg", "deg", 1.0, false},
    angle("align", "roll"),
    angle("align", "pitch"),
    angle("align", "yaw", true),
    angle("align", "sigma_yaw"),
    // What limits the alignment (docs/estimation.md "Alignment"): the body's
    // tilt by the accelerometer bias, the yaw by the data or the gyro-bias
    // prior, and whether the record can gyrocompass at all (1 or 0).
    angle("align", "sigma_roll_bias_limited"),
    angle("align", "sigma_pitch_bias_limited"),
    angle("align", "sigma_yaw_data_limited"),
    angle("align", "sigma_yaw_bias_limited"),
    angle("align", "yaw_floor"),
    {"align", "yaw_limited_by_data", Dimension::kCount, "1", "", 1.0, false},
    {"align", "gyrocompass_feasible", Dimension::kCount, "1", "", 1.0, false},
    gyro("align", "gyro_bias_x"),
    gyro("align", "gyro_bias_y"),
    gyro("align", "gyro_bias_z"),
    angle("rotation", "azimuth", true),
    angle("rotation", "rotation"),
    gyro("rotation", "gyro_bias_x"),
    gyro("rotation", "gyro_bias_y"),
    gyro("rotation", "gyro_bias_z"),
    angle("rotation", "sigma_azimuth"),
    angle("rotation", "check_rotation"),
    angle("rotation", "check_azimuth"),
    // The calibrated test: P(chi2_dof > chi2) of the least-squares residuals
    // (a pass band [1 %, 100 %] fails good logs 1 % of the time), the
    // statistic, its degrees of freedom, and usable (1) at the default 1 %.
    {"rotation", "check_p_value", Dimension::kRatio, "1", "%", 100.0, false},
    {"rotation", "check_chi2", Dimension::kCount, "1", "", 1.0, false},
    {"rotation", "check_dof", Dimension::kCount, "1", "", 1.0, false},
    {"rotation", "usable", Dimension::kCount, "1", "", 1.0, false},
    accel("positions", "accel_bias_x"),
    accel("positions", "accel_bias_y"),
    accel("positions", "accel_bias_z"),
    ratio("positions", "accel_scale_x"),
    ratio("positions", "accel_scale_y"),
    ratio("positions", "accel_scale_z"),
    gyro("positions", "gyro_bias_x"),
    gyro("positions", "gyro_bias_y"),
    gyro("positions", "gyro_bias_z"),
    ratio("positions", "gyro_scale_x"),
    ratio("positions", "gyro_scale_y"),
    ratio("positions", "gyro_scale_z"),
    // Row i, column j of the gyro error matrix: gyro i's reading per unit rate about axis j.
    ratio("positions", "gyro_misalignment_xy"),
    ratio("positions", "gyro_misalignment_xz"),
    ratio("positions", "gyro_misalignment_yx"),
    ratio("positions", "gyro_misalignment_yz"),
    ratio("positions", "gyro_misalignment_zx"),
    ratio("positions", "gyro_misalignment_zy"),
    // The first orientation chain's heading (given, or estimated from the gyros).
    angle("positions", "heading", true),
    angle("positions", "sigma_heading"),
    ratio("rate", "scale_factor_z"),
    ratio("rate", "linearity_z"),
    gyro("rate", "bias_z"),
    ratio("rate", "scale_factor_x"),
    ratio("rate", "scale_factor_y"),
    ratio("rate", "asymmetry_x"),
    ratio("rate", "asymmetry_y"),
    ratio("rate", "asymmetry_z"),
    ratio("rate", "nonlinearity_x"),
    ratio("rate", "nonlinearity_y"),
    ratio("rate", "nonlinearity_z"),
    gyro("rate", "bias_x"),
    gyro("rate", "bias_y"),
    {"allan", "arw_x", Dimension::kRandomWalk, "rad/sqrt(s)", "deg/sqrt(h)", kDegpsqrth, false},
    {"allan", "arw_y", Dimension::kRandomWalk, "rad/sqrt(s)", "deg/sqrt(h)", kDegpsqrth, false},
    {"allan", "arw_z", Dimension::kRandomWalk, "rad/sqrt(s)", "deg/sqrt(h)", kDegpsqrth, false},
    gyro("allan", "bias_instability_x"),
    gyro("allan", "bias_instability_y"),
    gyro("allan", "bias_instability_z"),
};

}  // namespace

std::span<const MethodOutput> method_outputs() { return kOutputs; }

const MethodOutput* find_method_output(std::string_view method, std::string_view key) {
  for (const MethodOutput& o : kOutputs) {
    if (o.method == method && o.key == key) return &o;
  }
  return nullptr;
}

std::vector<std::string_view> method_names() {
  std::vector<std::string_view> out;
  for (const MethodOutput& o : kOutputs) {
    if (out.empty() || out.back() != o.method) out.push_back(o.method);
  }
  return out;
}

std::string method_keys(std::string_view method) {
  std::string out;
  for (const MethodOutput& o : kOutputs) {
    if (o.method == method) out += (out.empty() ? "" : ", ") + std::string(o.key);
  }
  return out;
}

bool is_circular_measurement(std::string_view name, std::string_view unit) {
  if (unit != "deg") return false;
  std::string_view key = name;
  if (const size_t at = key.find('@'); at != std::string_view::npos) key = key.substr(0, at);
  if (const size_t dot = key.rfind('.'); dot != std::string_view::npos) key = key.substr(dot + 1);
  // analyze --save's names (docs/contracts.md): headings, and the checks' two azimuths.
  if (key == "azimuth_deg" || key == "yaw_deg" || key == "C_azimuth_x_deg" || key == "D_azimuth_y_deg") return true;
  for (const MethodOutput& o : kOutputs) {
    if (o.circular && o.key == key) return true;
  }
  return false;
}

}  // namespace ratebench::procedures
