#include "ratebench/procedures/repeatability.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>
#include <sstream>

#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/estimation/allan.h"
#include "ratebench/estimation/fine_alignment.h"

namespace ratebench::procedures {

namespace {

using log::Column;

constexpr Column kChannels[] = {Column::gx, Column::gy, Column::gz, Column::ax, Column::ay, Column::az};

bool is_gyro(Column c) { return c == Column::gx || c == Column::gy || c == Column::gz; }

// Days since the epoch of an ISO 8601 UTC time (for trends).
double days_of(const std::string& iso) {
  std::tm tm{};
  if (std::sscanf(iso.c_str(), "%d-%d-%dT%d:%d:%d", &tm.tm_year, &tm.tm_mon, &tm.tm_mday, &tm.tm_hour, &tm.tm_min,
                  &tm.tm_sec) != 6) {
    return 0.0;
  }
  tm.tm_year -= 1900;
  tm.tm_mon -= 1;
  return static_cast<double>(timegm(&tm)) / 86400.0;
}

std::string fmt(double v, int prec = 4) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", prec, v);
  return b;
}

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else if (c == '"')
      o += "&quot;";
    else
      o += c;
  }
  return o;
}

std::string method_text(const RepeatabilityReport& r) {
  std::ostringstream m;
  m << "Per trial, the first " << fmt(r.options.skip_s, 1)
    << " s after the first sample are skipped (warm-up); the rest "
    << "is cut into " << fmt(r.options.window_s, 1) << " s windows. Trial mean: mean of the samples after the skip. "
    << "Turn-on repeatability: sample standard deviation of the trial means (95 % chi-square interval). In-run "
    << "stability: rms over trials of the standard deviation of the window means. Operating (within) versus shutdown "
    << "(between) instability: one-way ANOVA of the window means grouped by trial, with its F-test. Trend: "
    << "least-squares slope of the trial means over days. Alignment repeatability: standard deviation of the stored "
    << "'analyze align' results. Software: ratebench " << r.options.software_version << ".";
  return m.str();
}

}  // namespace

Result<RepeatabilityReport> build_repeatability(db::Store& store, const RepeatabilityOptions& o) {
  if (!(o.window_s > 0.0) || o.skip_s < 0.0) {
    return Error::bad_input("report: --window must be positive and --skip not negative");
  }
  RepeatabilityReport r;
  r.options = o;
  r.generated_utc = db::utc_now();
  Result<std::vector<db::TrialRow>> trials = store.trials(o.imu_serial, o.from_utc, o.to_utc);
  if (!trials) return trials.error();
  for (const auto& t : *trials) {
    if (t.state != "complete" || t.samples == 0) continue;
    if (t.simulated && !o.include_simulated) {
      ++r.simulated_left_out;
      continue;
    }
    r.trials.push_back(t);
  }
  if (r.simulated_left_out > 0) {
    r.notes.push_back(std::to_string(r.simulated_left_out) +
                      " trial(s) recorded on the simulated lab left out (report --include-simulated includes them)");
  }
  if (r.trials.size() < 2) {
    return Error::bad_input(store.path() + ": " + std::to_string(r.trials.size()) + " complete trial(s)" +
                            (o.imu_serial.empty() ? "" : " of IMU " + o.imu_serial) + " in the period" +
                            (r.simulated_left_out ? " (" + std::to_string(r.simulated_left_out) +
                                                        " simulated left out: --include-simulated)"
                                                  : std::string()) +
                            ": a repeatability report needs at least 2 turn-ons (10 or more are usual)");
  }
  // Per trial and channel: window means from the chunk summaries.
  std::map<Column, std::vector<std::vector<double>>> windows;
  std::map<Column, ChannelRepeatability> ch;
  std::vector<double> days;
  size_t longest = 0;
  double longest_s = -1.0;
  std::vector<std::vector<db::ChunkSummary>> all_sums;
  std::vector<std::vector<Column>> all_cols;
  for (size_t ti = 0; ti < r.trials.size(); ++ti) {
    std::vector<Column> cols;
    Result<std::vector<db::ChunkSummary>> sums = store.chunk_summaries(r.trials[ti].id, &cols);
    if (!sums) return sums.error();
    all_sums.push_back(std::move(*sums));
    all_cols.push_back(cols);
    days.push_back(days_of(r.trials[ti].power_on_utc));
    if (r.trials[ti].duration_s > longest_s) longest_s = r.trials[ti].duration_s, longest = ti;
  }
  for (Column c : kChannels) {
    ChannelRepeatability cr;
    cr.name = std::string(log::column_name(c));
    cr.unit = is_gyro(c) ? "deg/h" : "ug";
    cr.to_display = is_gyro(c) ? units::radps_to_degph(1.0) : units::mps2_to_ug(1.0);
    bool everywhere = true;
    std::vector<std::vector<double>> groups;
    for (size_t ti = 0; ti < r.trials.size() && everywhere; ++ti) {
      const auto& cols = all_cols[ti];
      const auto it = std::find(cols.begin(), cols.end(), c);
      if (it == cols.end()) {
        everywhere = false;
        break;
      }
      const auto k = static_cast<size_t>(it - cols.begin());
      const auto& sums = all_sums[ti];
      const double t_start = sums.front().t0_s + o.skip_s;
      double s = 0.0, n = 0.0;
      std::vector<double> wsum, wn;
      for (const auto& cs : sums) {
        if (cs.t0_s < t_start - 1e-9) continue;
        const auto w = static_cast<size_t>((cs.t0_s - t_start) / o.window_s);
        if (w >= wsum.size()) wsum.resize(w + 1, 0.0), wn.resize(w + 1, 0.0);
        wsum[w] += cs.sum[k];
        wn[w] += static_cast<double>(cs.n);
        s += cs.sum[k];
        n += static_cast<double>(cs.n);
      }
      if (n == 0) {
        return Error::bad_input("trial " + std::to_string(r.trials[ti].id) + " is shorter than the skip of " +
                                fmt(o.skip_s, 1) + " s: lower --skip or leave the trial out with --from/--to");
      }
      std::vector<double> wm;
      for (size_t w = 0; w < wsum.size(); ++w) {
        if (wn[w] > 0) wm.push_back(wsum[w] / wn[w]);
      }
      cr.trial_means.push_back(s / n);
      double sd = 0.0;
      if (wm.size() > 1) {
        double m = 0;
        for (double v : wm) m += v;
        m /= static_cast<double>(wm.size());
        for (double v : wm) sd += (v - m) * (v - m);
        sd = std::sqrt(sd / static_cast<double>(wm.size() - 1));
      }
      cr.trial_mean_sigmas.push_back(wm.size() > 1 ? sd / std::sqrt(static_cast<double>(wm.size())) : 0.0);
      cr.in_run_std += sd * sd;
      groups.push_back(wm);
    }
    if (!everywhere) continue;
    const size_t n = cr.trial_means.size();
    for (double v : cr.trial_means) cr.grand_mean += v;
    cr.grand_mean /= static_cast<double>(n);
    for (double v : cr.trial_means) cr.turn_on_std += (v - cr.grand_mean) * (v - cr.grand_mean);
    cr.turn_on_std = std::sqrt(cr.turn_on_std / static_cast<double>(n - 1));
    cr.turn_on_ci = estimation::std_interval(cr.turn_on_std, n);
    cr.in_run_std = std::sqrt(cr.in_run_std / static_cast<double>(n));
    cr.anova = estimation::one_way_anova(groups);
    cr.trend_per_day = estimation::fit_line(days, cr.trial_means);
    // Allan deviation of the longest trial's one-second means.
    {
      const auto& cols = all_cols[longest];
      const auto k = static_cast<size_t>(std::find(cols.begin(), cols.end(), c) - cols.begin());
      std::vector<double> means;
      double span = 0.0;
      for (const auto& cs : all_sums[longest]) {
        if (cs.n > 0) means.push_back(cs.sum[k] / static_cast<double>(cs.n));
      }
      if (all_sums[longest].size() > 1) {
        span = (all_sums[longest].back().t0_s - all_sums[longest].front().t0_s) /
               static_cast<double>(all_sums[longest].size() - 1);
      }
      if (span > 0.0) {
        auto a = estimation::allan_deviation(means, span, {});
        if (a) {
          cr.allan_tau_s = a->tau_s;
          cr.allan_adev = a->adev;
        }
      }
    }
    ch[c] = cr;
  }
  for (Column c : kChannels) {
    if (ch.count(c)) r.channels.push_back(ch[c]);
  }
  if (r.channels.empty()) return Error::bad_input("the trials share no gyro or accelerometer channel");

  // Alignment results stored with the trials (analyze align --save, or the
  // runner); each trial's measurements are read once.
  std::vector<std::vector<db::Measurement>> stored;
  for (const auto& t : r.trials) {
    Result<std::vector<db::Measurement>> ms = store.measurements(t.id);
    if (!ms) return ms.error();
    stored.push_back(std::move(*ms));
  }
  for (const char* name : {"roll_deg", "pitch_deg", "yaw_deg"}) {
    AlignmentRepeatability a;
    a.name = name;
    const size_t k = static_cast<size_t>(std::string("rpy").find(name[0]));
    for (size_t ti = 0; ti < r.trials.size(); ++ti) {
      const auto& t = r.trials[ti];
      std::optional<double> v, s;
      for (const auto& m : stored[ti]) {
        if (m.name == std::string("align.") + name) v = m.value;
        if (m.name == "align.sigma_deg[" + std::to_string(k) + "]") s = m.value;
      }
      if (v) {
        a.values.push_back(*v);
        a.sigmas.push_back(s.value_or(0.0));
        a.trials.push_back(t.id);
      }
    }
    if (a.values.size() >= 2) {
      const bool yaw = a.name == "yaw_deg";
      // Yaw wraps: average on the circle.
      double ref = a.values.front();
      for (double& v : a.values) {
        if (yaw) v = ref + std::remainder(v - ref, 360.0);
        a.mean += v;
      }
      a.mean /= static_cast<double>(a.values.size());
      for (double v : a.values) a.std += (v - a.mean) * (v - a.mean);
      a.std = std::sqrt(a.std / static_cast<double>(a.values.size() - 1));
      r.alignment.push_back(a);
    }
  }
  // Convergence: rerun the fine alignment of the last aligned trial.
  if (o.convergence && !r.alignment.empty()) {
    const int64_t tid = r.alignment.front().trials.back();
    Result<log::Log> lg = store.read_trial(tid);
    if (lg) {
      const auto lat = lg->header.meta("lat_deg");
      if (lat) {
        estimation::FineAlignmentOptions fo;
        fo.lat_rad = units::deg_to_rad(std::atof(lat->c_str()));
        fo.g_mps2 = earth::normal_gravity_mps2(fo.lat_rad, 0.0);
        const auto samples = log::imu_samples(*lg);
        auto fa = estimation::fine_align(samples, fo);
        if (fa) {
          r.convergence_trial = tid;
          for (const auto& p : fa->history) {
            r.convergence.push_back(
                {p.t_s, units::rad_to_deg(p.smoothed.roll_rad), units::rad_to_deg(p.smoothed.pitch_rad),
                 units::rad_to_deg(wrap_two_pi(p.filtered.yaw_rad)), units::rad_to_deg(p.sigma_smoothed_rad.x()),
                 units::rad_to_deg(p.sigma_smoothed_rad.y()), units::rad_to_deg(p.sigma_filtered_rad.z())});
          }
        }
      } else {
        r.notes.push_back("convergence plot left out: trial " + std::to_string(tid) + " has no lat_deg metadata");
      }
    }
  }
  return r;
}

// ------------------------------------------------------------------ render

std::string render_json(const RepeatabilityReport& r) {
  nlohmann::json j;
  j["trials"] = r.trials.size();
  j["imu"] = r.options.imu_serial;
  j["generated_utc"] = r.generated_utc;
  j["simulated_left_out"] = r.simulated_left_out;
  j["method"] = {{"skip_s", r.options.skip_s},
                 {"window_s", r.options.window_s},
                 {"text", method_text(r)},
                 {"software_version", r.options.software_version},
                 {"estimator", "trial means from chunk summaries"}};
  j["trial_ids"] = nlohmann::json::array();
  j["power_on_utc"] = nlohmann::json::array();
  for (const auto& t : r.trials) {
    j["trial_ids"].push_back(t.id);
    j["power_on_utc"].push_back(t.power_on_utc);
  }
  for (const auto& c : r.channels) {
    nlohmann::json x;
    x["trial_means"] = c.trial_means;
    x["trial_mean_sigmas"] = c.trial_mean_sigmas;
    x["mean"] = c.grand_mean;
    x["turn_on_std"] = c.turn_on_std;
    x["turn_on_std_ci95"] = {c.turn_on_ci.lo, c.turn_on_ci.hi};
    x["in_run_std"] = c.in_run_std;
    x["operating_sigma"] = c.anova.sigma_within;
    x["shutdown_sigma"] = c.anova.sigma_between;
    x["F"] = std::isfinite(c.anova.F) ? c.anova.F : 1e300;
    x["p_value"] = c.anova.p_value;
    x["trend_per_day"] = c.trend_per_day.slope;
    x["trend_sigma_per_day"] = c.trend_per_day.sigma_slope;
    x["display_unit"] = c.unit;
    x["turn_on_std_display"] = c.turn_on_std * c.to_display;
    x["allan"] = {{"tau_s", c.allan_tau_s}, {"adev", c.allan_adev}};
    j["channels"][c.name] = x;
  }
  for (const auto& a : r.alignment) {
    j["alignment"][a.name] = {
        {"values", a.values}, {"sigmas", a.sigmas}, {"trials", a.trials}, {"mean", a.mean}, {"std", a.std}};
  }
  j["notes"] = r.notes;
  return j.dump(2) + "\n";
}

std::string render_csv(const RepeatabilityReport& r) {
  std::ostringstream o;
  o << "trial,power_on_utc";
  for (const auto& c : r.channels) o << "," << c.name << "_mean_" << (c.unit == "ug" ? "ug" : "degph");
  o << "\n";
  for (size_t i = 0; i < r.trials.size(); ++i) {
    o << r.trials[i].id << "," << r.trials[i].power_on_utc;
    for (const auto& c : r.channels) o << "," << fmt(c.trial_means[i] * c.to_display, 6);
    o << "\n";
  }
  return o.str();
}

std::string render_markdown(const RepeatabilityReport& r) {
  std::ostringstream o;
  o << "# Turn-on repeatability" << (r.options.imu_serial.empty() ? "" : " of IMU " + r.options.imu_serial) << "\n\n";
  o << r.trials.size() << " trials, " << r.trials.front().power_on_utc << " to " << r.trials.back().power_on_utc
    << "; generated " << r.generated_utc << ".\n\n";
  o << "| channel | mean | turn-on std (95 % CI) | in-run | operating | shutdown | F (p) | trend / day | unit |\n";
  o << "|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& c : r.channels) {
    const double k = c.to_display;
    o << "| " << c.name << " | " << fmt(c.grand_mean * k) << " | " << fmt(c.turn_on_std * k) << " ("
      << fmt(c.turn_on_ci.lo * k) << " - " << fmt(c.turn_on_ci.hi * k) << ") | " << fmt(c.in_run_std * k) << " | "
      << fmt(c.anova.sigma_within * k) << " | " << fmt(c.anova.sigma_between * k) << " | " << fmt(c.anova.F, 2) << " ("
      << fmt(c.anova.p_value, 4) << ") | " << fmt(c.trend_per_day.slope * k) << " | " << c.unit << " |\n";
  }
  if (!r.alignment.empty()) {
    o << "\n| alignment | mean | std | trials |\n|---|---|---|---|\n";
    for (const auto& a : r.alignment) {
      o << "| " << a.name << " | " << fmt(a.mean) << " | " << fmt(a.std) << " | " << a.values.size() << " |\n";
    }
  }
  o << "\n**Method.** " << method_text(r) << "\n";
  for (const auto& n : r.notes) o << "\nNote: " << n << "\n";
  return o.str();
}

namespace {

// Minimal SVG charts: axes, ticks, points with error bars, lines, log axes.
struct Series {
  std::string name, color;
  std::vector<double> x, y, err;
  bool line = false;
};

std::string svg_chart(const std::string& title, const std::string& xlabel, const std::string& ylabel,
                      const std::vector<Series>& series, bool logxy) {
  constexpr double W = 640, H = 300, L = 70, R = 20, T = 30, B = 45;
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  const auto tx = [logxy](double v) { return logxy ? std::log10(v) : v; };
  for (const auto& s : series) {
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (logxy && (s.x[i] <= 0 || s.y[i] <= 0)) continue;
      const double e = s.err.empty() ? 0.0 : s.err[i];
      x0 = std::min(x0, tx(s.x[i]));
      x1 = std::max(x1, tx(s.x[i]));
      y0 = std::min(y0, logxy ? tx(s.y[i]) : s.y[i] - e);
      y1 = std::max(y1, logxy ? tx(s.y[i]) : s.y[i] + e);
    }
  }
  if (!(x1 > x0)) x0 -= 0.5, x1 += 0.5;
  if (!(y1 > y0)) y0 -= std::max(1e-12, std::abs(y0) * 0.1), y1 += std::max(1e-12, std::abs(y1) * 0.1);
  const double pad = 0.05 * (y1 - y0);
  y0 -= pad;
  y1 += pad;
  const auto px = [&](double v) { return L + (tx(v) - x0) / (x1 - x0) * (W - L - R); };
  const auto py = [&](double v) { return H - B - ((logxy ? tx(v) : v) - y0) / (y1 - y0) * (H - T - B); };
  std::ostringstream o;
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H << "' viewBox='0 0 " << W << " " << H
    << "' role='img' aria-label='" << esc(title) << "'>";
  o << "<rect width='100%' height='100%' fill='white'/>";
  o << "<text x='" << W / 2 << "' y='18' text-anchor='middle' font-size='14' font-weight='bold'>" << esc(title)
    << "</text>";
  o << "<line x1='" << L << "' y1='" << H - B << "' x2='" << W - R << "' y2='" << H - B << "' stroke='black'/>";
  o << "<line x1='" << L << "' y1='" << T << "' x2='" << L << "' y2='" << H - B << "' stroke='black'/>";
  for (int i = 0; i <= 4; ++i) {
    const double yv = y0 + (y1 - y0) * i / 4.0, yp = H - B - (H - T - B) * i / 4.0;
    const double shown = logxy ? std::pow(10.0, yv) : yv;
    o << "<line x1='" << L - 4 << "' y1='" << yp << "' x2='" << W - R << "' y2='" << yp << "' stroke='#ddd'/>";
    char b[48];
    // Enough digits to tell the ticks apart when the range is small against the values.
    const double mag = std::max(std::abs(logxy ? std::pow(10.0, y1) : y1), std::abs(logxy ? std::pow(10.0, y0) : y0));
    const double range = logxy ? mag : (y1 - y0);
    const int digits = std::clamp(static_cast<int>(std::ceil(std::log10(std::max(1e-300, mag / range)))) + 3, 4, 12);
    std::snprintf(b, sizeof b, "%.*g", digits, shown);
    o << "<text x='" << L - 6 << "' y='" << yp + 4 << "' text-anchor='end' font-size='10'>" << b << "</text>";
    const double xv = x0 + (x1 - x0) * i / 4.0, xp = L + (W - L - R) * i / 4.0;
    std::snprintf(b, sizeof b, "%.4g", logxy ? std::pow(10.0, xv) : xv);  // x: turn-on or tau, never crowded
    o << "<text x='" << xp << "' y='" << H - B + 14 << "' text-anchor='middle' font-size='10'>" << b << "</text>";
  }
  o << "<text x='" << (L + W - R) / 2 << "' y='" << H - 8 << "' text-anchor='middle' font-size='11'>" << esc(xlabel)
    << "</text>";
  o << "<text x='14' y='" << (T + H - B) / 2 << "' text-anchor='middle' font-size='11' transform='rotate(-90 14 "
    << (T + H - B) / 2 << ")'>" << esc(ylabel) << "</text>";
  int legend = 0;
  for (const auto& s : series) {
    std::string path;
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (logxy && (s.x[i] <= 0 || s.y[i] <= 0)) continue;
      const double X = px(s.x[i]), Y = py(s.y[i]);
      if (s.line) {
        path += (path.empty() ? "M" : "L") + fmt(X, 1) + "," + fmt(Y, 1);
      } else {
        if (!s.err.empty() && s.err[i] > 0) {
          o << "<line x1='" << X << "' y1='" << py(s.y[i] - s.err[i]) << "' x2='" << X << "' y2='"
            << py(s.y[i] + s.err[i]) << "' stroke='" << s.color << "'/>";
        }
        o << "<circle class='point' cx='" << X << "' cy='" << Y << "' r='3' fill='" << s.color << "'/>";
      }
    }
    if (s.line && !path.empty())
      o << "<path d='" << path << "' fill='none' stroke='" << s.color << "' stroke-width='1.5'/>";
    o << "<text x='" << W - R - 4 << "' y='" << T + 12 + 13 * legend++ << "' text-anchor='end' font-size='10' fill='"
      << s.color << "'>" << esc(s.name) << "</text>";
  }
  o << "</svg>";
  return o.str();
}

}  // namespace

std::string render_html(const RepeatabilityReport& r) {
  std::ostringstream o;
  const std::string title =
      "Turn-on repeatability" + (r.options.imu_serial.empty() ? "" : " of IMU " + r.options.imu_serial);
  o << "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>" << esc(title) << "</title><style>"
    << "body{font-family:sans-serif;margin:2em;max-width:1400px}table{border-collapse:collapse}"
    << "td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}th{background:#eee}"
    << ".plots{display:flex;flex-wrap:wrap;gap:12px}.method{max-width:900px;color:#333}</style></head><body>";
  o << "<h1>" << esc(title) << "</h1>";
  o << "<p id='summary'>" << r.trials.size() << " trials, " << esc(r.trials.front().power_on_utc) << " to "
    << esc(r.trials.back().power_on_utc) << ". Generated " << esc(r.generated_utc) << " by ratebench "
    << esc(r.options.software_version) << ".</p>";
  o << "<h2>Per channel</h2><table id='channels'><tr><th>channel</th><th>mean</th><th>turn-on std</th><th>95 % CI</th>"
    << "<th>in-run</th><th>operating</th><th>shutdown</th><th>F</th><th>p</th><th>trend / day</th><th>unit</th></tr>";
  for (const auto& c : r.channels) {
    const double k = c.to_display;
    o << "<tr><td>" << c.name << "</td><td>" << fmt(c.grand_mean * k) << "</td><td class='turn-on'>"
      << fmt(c.turn_on_std * k) << "</td><td>" << fmt(c.turn_on_ci.lo * k) << " - " << fmt(c.turn_on_ci.hi * k)
      << "</td><td>" << fmt(c.in_run_std * k) << "</td><td>" << fmt(c.anova.sigma_within * k) << "</td><td>"
      << fmt(c.anova.sigma_between * k) << "</td><td>" << fmt(c.anova.F, 2) << "</td><td>" << fmt(c.anova.p_value, 4)
      << "</td><td>" << fmt(c.trend_per_day.slope * k) << "</td><td>" << c.unit << "</td></tr>";
  }
  o << "</table>";
  o << "<h2>Per-trial means (1-sigma from the window means)</h2><div class='plots'>";
  for (const auto& c : r.channels) {
    Series s{c.name, "#1f5fbf", {}, {}, {}, false};
    for (size_t i = 0; i < c.trial_means.size(); ++i) {
      s.x.push_back(static_cast<double>(i + 1));
      s.y.push_back(c.trial_means[i] * c.to_display);
      s.err.push_back(c.trial_mean_sigmas[i] * c.to_display);
    }
    o << svg_chart(c.name + " per turn-on", "turn-on", c.unit, {s}, false);
  }
  o << "</div><h2>Allan deviation (one-second means of the longest trial)</h2><div class='plots'>";
  std::vector<Series> gyro, acc;
  const char* colors[] = {"#c0392b", "#27ae60", "#2c3e50"};
  for (size_t i = 0; i < r.channels.size(); ++i) {
    const auto& c = r.channels[i];
    Series s{c.name, colors[i % 3], c.allan_tau_s, {}, {}, true};
    for (double a : c.allan_adev) s.y.push_back(a * c.to_display);
    (c.unit == "ug" ? acc : gyro).push_back(s);
  }
  if (!gyro.empty()) o << svg_chart("Gyro Allan deviation", "tau (s)", "deg/h", gyro, true);
  if (!acc.empty()) o << svg_chart("Accelerometer Allan deviation", "tau (s)", "ug", acc, true);
  o << "</div>";
  if (!r.alignment.empty()) {
    o << "<h2>Alignment repeatability</h2><table id='alignment'><tr><th>angle</th><th>mean (deg)</th><th>std (deg)</th>"
      << "<th>trials</th></tr>";
    for (const auto& a : r.alignment) {
      o << "<tr><td>" << a.name << "</td><td>" << fmt(a.mean) << "</td><td>" << fmt(a.std) << "</td><td>"
        << a.values.size() << "</td></tr>";
    }
    o << "</table><div class='plots'>";
    for (const auto& a : r.alignment) {
      Series s{a.name, "#8e44ad", {}, a.values, a.sigmas, false};
      for (size_t i = 0; i < a.values.size(); ++i) s.x.push_back(static_cast<double>(i + 1));
      o << svg_chart(a.name + " per turn-on", "turn-on", "deg", {s}, false);
    }
    o << "</div>";
  }
  if (!r.convergence.empty()) {
    o << "<h2>Alignment convergence, trial " << r.convergence_trial
      << " (estimate and 1-sigma bounds)</h2><div class='plots'>";
    Series yaw{"yaw", "#1f5fbf", {}, {}, {}, true}, up{"+1 sigma", "#999", {}, {}, {}, true},
        dn{"-1 sigma", "#999", {}, {}, {}, true};
    Series roll{"roll", "#c0392b", {}, {}, {}, true}, rup{"+1 sigma", "#999", {}, {}, {}, true},
        rdn{"-1 sigma", "#999", {}, {}, {}, true};
    for (const auto& p : r.convergence) {
      yaw.x.push_back(p.t_s), yaw.y.push_back(p.yaw_deg);
      up.x.push_back(p.t_s), up.y.push_back(p.yaw_deg + p.sigma_yaw_deg);
      dn.x.push_back(p.t_s), dn.y.push_back(p.yaw_deg - p.sigma_yaw_deg);
      roll.x.push_back(p.t_s), roll.y.push_back(p.roll_deg);
      rup.x.push_back(p.t_s), rup.y.push_back(p.roll_deg + p.sigma_roll_deg);
      rdn.x.push_back(p.t_s), rdn.y.push_back(p.roll_deg - p.sigma_roll_deg);
    }
    o << svg_chart("Yaw (filtered)", "t (s)", "deg", {yaw, up, dn}, false);
    o << svg_chart("Roll (smoothed)", "t (s)", "deg", {roll, rup, rdn}, false);
    o << "</div>";
  }
  o << "<h2>Trials</h2><table id='trials'><tr><th>trial</th><th>power on (UTC)</th><th>samples</th><th>seconds</th>"
    << "<th>procedure</th></tr>";
  for (const auto& t : r.trials) {
    o << "<tr><td>" << t.id << "</td><td>" << esc(t.power_on_utc) << "</td><td>" << t.samples << "</td><td>"
      << fmt(t.duration_s, 1) << "</td><td>" << esc(t.procedure_name) << "</td></tr>";
  }
  o << "</table><h2>Method</h2><p class='method' id='method'>" << esc(method_text(r)) << "</p>";
  for (const auto& n : r.notes) o << "<p>Note: " << esc(n) << "</p>";
  o << "</body></html>\n";
  return o.str();
}

}  // namespace ratebench::procedures
