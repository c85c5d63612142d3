// `ratebench analyze METHOD --csv FILE`: the estimation methods on a
// canonical CSV log. Human-readable output in a technician's units by
// default; with --json one object with the keys of product.md (SI units
// unless a key names its unit).

#include <cmath>
#include <cstdio>
#include <memory>

#include "analysis_input.h"
#include "commands.h"
#include "ratebench/core/attitude.h"
#include "ratebench/core/units.h"
#include "ratebench/estimation/allan.h"
#include "ratebench/estimation/gauss_markov.h"
#include "ratebench/estimation/rotation_method.h"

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
      return Error::bad_input(in.log.header.source + ":" + std::to_string(i + 2 + in.log.header.comments.size() +
                                                                            in.log.header.metadata.size()) +
                              ": " + method + " needs uniform sampling, but the interval here is " +
                              std::to_string(t[i] - t[i - 1]) + " s against " + std::to_string(dt) +
                              " s on average (a gap or dropped samples: record without gaps or cut the log)");
    }
  }
  return Status::success();
}

// ------------------------------------------------------------------ rotation

int run_rotation(const AnalysisArgs& args, double threshold_deg, double min_turn_deg) {
  Result<AnalysisInput> in = load_analysis_input(args, kGyro | kAccel, "rotation");
  if (!in) return report(in.error());
  Result<double> lat = in->require_lat("rotation");
  if (!lat) return report(lat.error());
  estimation::RotationOptions o;
  o.lat_rad = *lat;
  o.check_threshold_rad = deg_to_rad(threshold_deg);
  o.min_turn_rad = deg_to_rad(min_turn_deg);
  Result<estimation::RotationResult> r = estimation::rotation_method(in->samples, o);
  if (!r) return report(Error::bad_input(args.csv + ": " + r.error().message));
  const auto& ls = r->least_squares;
  const auto& cf = r->closed_form;
  const auto& ck = r->checks;
  if (args.json) {
    json j;
    j["method"] = "least_squares";
    j["azimuth_deg"] = rad_to_deg(ls.azimuth_rad);
    j["rotation_deg"] = rad_to_deg(ls.rotation_rad);
    j["gyro_bias_radps"] = vec(ls.gyro_bias_radps);
    j["sigma_azimuth_deg"] = rad_to_deg(ls.sigma_azimuth_rad);
    j["sigma_rotation_deg"] = rad_to_deg(ls.sigma_rotation_rad);
    j["sigma_gyro_bias_radps"] = vec(ls.sigma_gyro_bias_radps);
    j["azimuth_floor_deg"] = rad_to_deg(r->azimuth_floor_rad);
    j["checks"] = {{"A_rotation_closed_form_deg", rad_to_deg(ck.A_rad)},
                   {"B_rotation_integrated_deg", rad_to_deg(ck.B_rad)},
                   {"C_azimuth_x_deg", rad_to_deg(ck.C_rad)},
                   {"D_azimuth_y_deg", rad_to_deg(ck.D_rad)},
                   {"threshold_deg", threshold_deg},
                   {"rotation_ok", ck.rotation_ok},
                   {"azimuth_ok", ck.azimuth_ok},
                   {"z_change_degph", radps_to_degph(ck.z_change_radps)},
                   {"z_ok", ck.z_ok},
                   {"usable", ck.rotation_ok && ck.azimuth_ok}};
    j["closed_form"] = {{"azimuth_deg", rad_to_deg(cf.azimuth_rad)},
                        {"rotation_deg", rad_to_deg(cf.rotation_rad)},
                        {"gyro_bias_radps", vec(cf.gyro_bias_radps)}};
    j["tilt_before_deg"] = {rad_to_deg(r->roll_before_rad), rad_to_deg(r->pitch_before_rad)};
    j["tilt_after_deg"] = {rad_to_deg(r->roll_after_rad), rad_to_deg(r->pitch_after_rad)};
    j["before_s"] = {r->before.t_begin_s, r->before.t_end_s};
    j["after_s"] = {r->after.t_begin_s, r->after.t_end_s};
    return emit_json(j);
  }
  std::printf("rotation method on %s (latitude %.4f deg)\n", args.csv.c_str(), rad_to_deg(*lat));
  std::printf("  static before %.1f..%.1f s, after %.1f..%.1f s\n", r->before.t_begin_s, r->before.t_end_s,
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
  std::printf("  Eq. 22 checks (threshold %.2f deg): |A-B| = %.3f deg %s, |C-D| = %.3f deg %s -> %s\n", threshold_deg,
              rad_to_deg(std::abs(ck.A_rad - ck.B_rad)), ck.rotation_ok ? "ok" : "FAIL",
              rad_to_deg(std::abs(wrap_pi(ck.C_rad - ck.D_rad))), ck.azimuth_ok ? "ok" : "FAIL",
              ck.rotation_ok && ck.azimuth_ok ? "usable" : "NOT usable");
  std::printf("  z gyro change over the turn: %.4f deg/h (3-sigma %.4f) %s\n", radps_to_degph(ck.z_change_radps),
              3.0 * radps_to_degph(ck.sigma_z_change_radps), ck.z_ok ? "ok" : "FAIL");
  return 0;
}

// --------------------------------------------------------------------- allan

int run_allan(const AnalysisArgs& args, int per_octave) {
  Result<AnalysisInput> in = load_analysis_input(args, 0, "allan");
  if (!in) return report(in.error());
  if (Status s = check_uniform(*in, "allan"); !s) return report(s.error());
  estimation::AllanOptions o;
  o.per_octave = per_octave;
  json j;
  json& adev = j["adev"];
  json& lo = j["adev_lo"];
  json& hi = j["adev_hi"];
  json& noise = j["noise"];
  std::vector<std::pair<Channel, estimation::NoiseTerms>> terms;
  for (const Channel& ch : channels_of(in->log.header)) {
    const auto& x = in->log.data[ch.column];
    Result<estimation::AllanCurve> c = estimation::allan_deviation(x, 1.0 / in->rate_hz, o);
    if (!c) return report(Error::bad_input(args.csv + ": " + c.error().message));
    const std::string name(log::column_name(ch.column));
    j["tau_s"] = c->tau_s;
    adev[name] = c->adev;
    lo[name] = c->adev_lo;
    hi[name] = c->adev_hi;
    const estimation::NoiseTerms t = estimation::fit_noise_terms(*c);
    noise[name] = {{"N", t.N}, {"B", t.B}, {"K", t.K}};
    terms.emplace_back(ch, t);
  }
  if (args.json) {
    j["confidence"] = "68.3 % (white FM edf, NIST SP 1065)";
    return emit_json(j);
  }
  std::printf("Allan deviation of %s: %zu samples at %.2f Hz, %zu cluster sizes from %.4g to %.4g s\n",
              args.csv.c_str(), in->samples.size(), in->rate_hz, j["tau_s"].size(),
              j["tau_s"].front().get<double>(), j["tau_s"].back().get<double>());
  std::printf("  %-8s %18s %18s %18s\n", "channel", "N (random walk)", "B (instability)", "K (rate RW)");
  for (const auto& [ch, t] : terms) {
    const std::string name(log::column_name(ch.column));
    if (ch.gyro) {
      std::printf("  %-8s %12.5f deg/rt-h %12.5f deg/h %12.5f deg/h/rt-h\n", name.c_str(),
                  radpsqrts_to_degpsqrth(t.N), radps_to_degph(t.B), radps_to_degph(t.K) * 60.0);
    } else {
      std::printf("  %-8s %12.5f m/s/rt-h %12.3f ug %15.3f ug/rt-h\n", name.c_str(), mpspsqrts_to_mpspsqrth(t.N),
                  mps2_to_ug(t.B), mps2_to_ug(t.K) * 60.0);
    }
  }
  return 0;
}

// ------------------------------------------------------------------------ gm

int run_gm(const AnalysisArgs& args, double stopband_hz) {
  Result<AnalysisInput> in = load_analysis_input(args, 0, "gm");
  if (!in) return report(in.error());
  if (Status s = check_uniform(*in, "gm"); !s) return report(s.error());
  estimation::GaussMarkovOptions o;
  o.lowpass_stopband_hz = stopband_hz;
  json j;
  std::vector<std::pair<Channel, estimation::GaussMarkovFit>> fits;
  for (const Channel& ch : channels_of(in->log.header)) {
    Result<estimation::GaussMarkovFit> f = estimation::fit_gauss_markov(in->log.data[ch.column], in->rate_hz, o);
    const std::string name(log::column_name(ch.column));
    if (!f) return report(Error::bad_input(args.csv + ": channel " + name + ": " + f.error().message));
    j[name] = {{"tau_s", f->tau_s}, {"sigma", f->sigma}, {"tau_sigma_limit_s", f->tau_sigma_limit_s}};
    fits.emplace_back(ch, *f);
  }
  if (args.json) return emit_json(j);
  std::printf("Gauss-Markov fit of %s (Chebyshev II low-pass, stopband %.4g Hz)\n", args.csv.c_str(), stopband_hz);
  for (const auto& [ch, f] : fits) {
    const std::string name(log::column_name(ch.column));
    if (ch.gyro) {
      std::printf("  %-4s tau %9.1f s (limit +-%.1f s)  sigma %10.5f deg/h\n", name.c_str(), f.tau_s,
                  f.tau_sigma_limit_s, radps_to_degph(f.sigma));
    } else {
      std::printf("  %-4s tau %9.1f s (limit +-%.1f s)  sigma %10.3f ug\n", name.c_str(), f.tau_s, f.tau_sigma_limit_s,
                  mps2_to_ug(f.sigma));
    }
  }
  return 0;
}

}  // namespace

void add_analyze_command(CLI::App& app, Action& action) {
  CLI::App* analyze = app.add_subcommand(
      "analyze", "Run an estimation method on a recorded log (offline; moves nothing)");
  analyze->require_subcommand(1);

  {
    auto args = std::make_shared<AnalysisArgs>();
    auto threshold = std::make_shared<double>(5.0);
    auto min_turn = std::make_shared<double>(30.0);
    CLI::App* cmd = analyze->add_subcommand(
        "rotation",
        "The paper's rotate-about-the-vertical method: static record, a turn of 90 deg or more about the\n"
        "vertical, static record. Gyro biases, initial azimuth and turn angle with the Eq. 22 checks;\n"
        "least squares (with 1-sigma) beside the corrected, tilt-compensated closed form.");
    add_analysis_args(*cmd, *args);
    cmd->add_option("--threshold", *threshold, "Eq. 22 consistency threshold, deg")->check(CLI::PositiveNumber);
    cmd->add_option("--min-turn", *min_turn, "Smallest turn accepted, deg")->check(CLI::Range(5.0, 180.0));
    cmd->callback([&action, args, threshold, min_turn] {
      action = [args, threshold, min_turn] { return run_rotation(*args, *threshold, *min_turn); };
    });
  }
  {
    auto args = std::make_shared<AnalysisArgs>();
    auto per_octave = std::make_shared<int>(4);
    CLI::App* cmd = analyze->add_subcommand(
        "allan", "Overlapping Allan deviation of every channel with 68 % confidence intervals, and the\n"
                 "IEEE 952 noise terms N (random walk), B (bias instability), K (rate random walk).");
    add_analysis_args(*cmd, *args);
    cmd->add_option("--per-octave", *per_octave, "Cluster sizes per octave")->check(CLI::Range(1, 64));
    cmd->callback([&action, args, per_octave] { action = [args, per_octave] { return run_allan(*args, *per_octave); }; });
  }
  {
    auto args = std::make_shared<AnalysisArgs>();
    auto stopband = std::make_shared<double>(0.05);
    CLI::App* cmd = analyze->add_subcommand(
        "gm", "Gauss-Markov time constant and sigma per channel: 6-pole Chebyshev II low-pass, autocorrelation,\n"
              "fit of sigma^2 exp(-|tau|/T) (the paper's Section 3).");
    add_analysis_args(*cmd, *args);
    cmd->add_option("--stopband", *stopband, "Low-pass stopband edge, Hz (well above 1/(2 pi tau))")
        ->check(CLI::PositiveNumber);
    cmd->callback([&action, args, stopband] { action = [args, stopband] { return run_gm(*args, *stopband); }; });
  }
}

}  // namespace ratebench::cli
