#include "ratebench/procedures/repeatability.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <limits>
#include <map>
#include <numeric>
#include <span>
#include <sstream>

#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/estimation/allan.h"
#include "ratebench/estimation/fine_alignment.h"
#include "ratebench/estimation/segments.h"
#include "ratebench/estimation/static_detection.h"
#include "ratebench/procedures/method_outputs.h"
#include "web_assets.h"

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
  m << "Estimates: every measurement stored with the trials (the procedure's estimates, analyze --save), per trial "
    << "with its stored 1-sigma; turn-on repeatability is the sample standard deviation of the trial values with its "
    << "exact 95 % chi-square interval (azimuth and yaw on the circle). Static data: samples are grouped by their "
    << "record label (before, after, +x up ...); samples outside a record, where the table moves and whatever the "
    << "static detector rejects are left out, and so are the first " << fmt(r.options.skip_s, 1)
    << " s of each trial (warm-up); a trial without labels (an imported log) is one static segment. Per label and "
    << "channel: trial mean: mean of the trial's static samples (1-sigma from batch means). Turn-on repeatability: "
    << "sample standard deviation of the trial means (95 % chi-square interval). In-run stability: rms over trials "
    << "of the standard deviation of the " << fmt(r.options.window_s, 1)
    << " s window means within the static intervals. Operating (within) versus shutdown (between) instability: "
    << "one-way ANOVA of the window means grouped by trial, with its F-test. Trend: least-squares slope of the "
    << "trial means over days, given only when 3 or more turn-ons span " << fmt(kMinTrendSpanDays, 0)
    << " day or more. Allan deviation: of the longest static interval of any trial (never across a motion), with "
    << "its 68 % interval. Software: ratebench " << r.options.software_version << ".";
  return m.str();
}

}  // namespace

namespace {

// One label's static data in one trial, per channel. The samples are kept
// only while their trial is read; then each channel's mean and sigma remain.
struct LabelTrial {
  std::array<std::vector<double>, 6> values;  // static samples after the skip (while the trial is read)
  std::array<std::vector<double>, 6> window_means;
  std::array<std::optional<estimation::SeriesMean>, 6> mean;  // none: no static sample on the channel
  double static_s = 0.0, left_out_s = 0.0;
};

// The longest static interval of a label, kept for its Allan deviation.
struct LongestStatic {
  std::array<std::vector<double>, 6> values;
  double dt_s = 0.0, duration_s = 0.0;
  int64_t trial = 0;
};

struct LabelData {
  std::string label;
  std::map<size_t, LabelTrial> by_trial;  // trial index -> data
  LongestStatic longest;
};

// Static intervals of a labelled trial (detected; its start is at rest); an
// unlabelled trial (an imported log) is static throughout, as it always was.
Result<std::vector<estimation::Interval>> static_parts(std::span<const ImuSample> s, bool labelled,
                                                       const std::array<bool, 6>& present) {
  if (!labelled) {
    estimation::Interval all;
    all.begin = 0, all.end = s.size();
    all.t_begin_s = s.front().t_s, all.t_end_s = s.back().t_s;
    return std::vector<estimation::Interval>{all};
  }
  estimation::StaticDetectionOptions d;
  d.init_rest_s = std::clamp(0.25 * (s.back().t_s - s.front().t_s), 1.0, d.init_rest_s);
  d.use_gyro = present[0] && present[1] && present[2];
  d.use_accel = present[3] && present[4] && present[5];
  if (!d.use_gyro && !d.use_accel) d.use_gyro = true;
  return estimation::detect_static(s, d);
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

  // Each trial's samples: static intervals over the whole trial (its start is
  // at rest: the warm-up), cut at label changes into static pieces per label.
  std::vector<LabelData> labels;
  const auto label_data = [&labels](const std::string& name) -> LabelData& {
    for (LabelData& l : labels) {
      if (l.label == name) return l;
    }
    labels.push_back({name, {}, {}});
    return labels.back();
  };
  std::vector<std::array<bool, 6>> present(r.trials.size());
  std::vector<double> days;
  for (size_t ti = 0; ti < r.trials.size(); ++ti) {
    const db::TrialRow& trial = r.trials[ti];
    days.push_back(days_of(trial.power_on_utc));
    std::vector<ImuSample> s;
    std::vector<int32_t> pos;
    std::vector<std::string> names;
    bool labelled = false, first = true;
    Status st = store.for_each_chunk(trial.id, [&](const log::LogHeader&, const log::LogData& d) -> Status {
      const size_t n = d.rows();
      if (first && n > 0) {
        first = false;
        labelled = !d.pos_labels.empty() && !d.pos.empty();
        for (size_t c = 0; c < 6; ++c) present[ti][c] = d[kChannels[c]].size() == n;
      }
      if (labelled) names = d.pos_labels, pos.insert(pos.end(), d.pos.begin(), d.pos.end());
      for (size_t i = 0; i < n; ++i) {
        ImuSample x;
        x.t_s = d[Column::t][i];
        for (int c = 0; c < 3; ++c) {
          if (present[ti][static_cast<size_t>(c)]) x.omega_b_radps[c] = d[kChannels[c]][i];
          if (present[ti][static_cast<size_t>(c) + 3]) x.f_b_mps2[c] = d[kChannels[c + 3]][i];
        }
        s.push_back(x);
      }
      return Status::success();
    });
    if (!st) return st.error();
    if (s.size() < 2) continue;
    const double dt = (s.back().t_s - s.front().t_s) / static_cast<double>(s.size() - 1);
    const double t_skip = s.front().t_s + o.skip_s - 1e-9;
    Result<std::vector<estimation::Interval>> statics = static_parts(s, labelled, present[ti]);
    if (!statics) {
      r.notes.push_back("trial " + std::to_string(trial.id) +
                        " left out of the static statistics: " + statics.error().message);
      continue;
    }
    // Of each label, the seconds recorded, to tell what was left out.
    std::map<int32_t, double> recorded_s;
    if (labelled) {
      for (int32_t p : pos) recorded_s[p] += dt;
    }
    double static_s = 0.0;
    for (const estimation::Interval& iv : *statics) {
      const std::vector<estimation::LabelRun> runs = labelled
                                                         ? estimation::label_runs(pos, iv.begin, iv.end)
                                                         : std::vector<estimation::LabelRun>{{iv.begin, iv.end, 0}};
      for (const estimation::LabelRun& run : runs) {
        const int32_t p = run.id;
        const size_t b = run.begin, e = run.end;
        size_t k0 = b;
        while (k0 < e && s[k0].t_s < t_skip) ++k0;
        if (p >= 0 && e - k0 >= 2) {
          LabelData& ld = label_data(labelled ? names[static_cast<size_t>(p)] : "");
          LabelTrial& lt = ld.by_trial[ti];
          const double dur = static_cast<double>(e - k0) * dt;
          lt.static_s += dur;
          static_s += dur;
          // Whole windows of window_s within the piece.
          std::array<double, 6> wsum{};
          size_t wn = 0;
          for (size_t k = k0; k < e; ++k) {
            for (size_t c = 0; c < 6; ++c) {
              const double v = c < 3 ? s[k].omega_b_radps[static_cast<int>(c)] : s[k].f_b_mps2[static_cast<int>(c) - 3];
              lt.values[c].push_back(v);
              wsum[c] += v;
            }
            if (static_cast<double>(++wn) * dt >= o.window_s - 1e-9) {
              for (size_t c = 0; c < 6; ++c) lt.window_means[c].push_back(wsum[c] / static_cast<double>(wn));
              wsum = {};
              wn = 0;
            }
          }
          if (dur > ld.longest.duration_s) {
            ld.longest.duration_s = dur;
            ld.longest.dt_s = dt;
            ld.longest.trial = trial.id;
            for (size_t c = 0; c < 6; ++c) {
              ld.longest.values[c].assign(lt.values[c].end() - static_cast<std::ptrdiff_t>(e - k0), lt.values[c].end());
            }
          }
        }
      }
    }
    for (LabelData& ld : labels) {
      const auto it = ld.by_trial.find(ti);
      if (it == ld.by_trial.end()) continue;
      int32_t p = 0;
      if (labelled) p = static_cast<int32_t>(std::find(names.begin(), names.end(), ld.label) - names.begin());
      const double rec = labelled ? recorded_s[p] : static_cast<double>(s.size()) * dt;
      LabelTrial& lt = it->second;
      lt.left_out_s = std::max(0.0, rec - lt.static_s);
      for (size_t c = 0; c < 6; ++c) {
        if (present[ti][c] && !lt.values[c].empty()) lt.mean[c] = estimation::series_mean(lt.values[c]);
        std::vector<double>().swap(lt.values[c]);  // memory: one trial's samples at a time
      }
    }
    if (static_s <= 0.0) {
      return Error::bad_input("trial " + std::to_string(trial.id) + " has no static data after the skip of " +
                              fmt(o.skip_s, 1) +
                              " s (it is shorter than the skip, or moves throughout): lower "
                              "--skip or leave the trial out with --from/--to");
    }
  }

  // Trends need time between the first and the last turn-on.
  {
    const auto [lo, hi] = std::minmax_element(days.begin(), days.end());
    r.span_days = *hi - *lo;
    r.trend_shown = r.trials.size() >= 3 && r.span_days >= kMinTrendSpanDays;
    if (!r.trend_shown) {
      r.notes.push_back("trend left out: the trials span " + fmt(r.span_days * 86400.0, 0) + " s (" +
                        std::to_string(r.trials.size()) +
                        " turn-ons); a trend per day needs 3 or more turn-ons over at least " +
                        fmt(kMinTrendSpanDays, 0) + " day");
    }
  }

  for (LabelData& ld : labels) {
    LabelRepeatability lr;
    lr.label = ld.label;
    for (size_t ti = 0; ti < r.trials.size(); ++ti) {
      const auto it = ld.by_trial.find(ti);
      lr.static_s.push_back(it == ld.by_trial.end() ? 0.0 : it->second.static_s);
      if (it != ld.by_trial.end()) lr.left_out_s += it->second.left_out_s;
    }
    for (size_t c = 0; c < 6; ++c) {
      ChannelRepeatability cr;
      cr.name = std::string(log::column_name(kChannels[c]));
      cr.label = ld.label;
      cr.unit = is_gyro(kChannels[c]) ? "deg/h" : "ug";
      cr.to_display = is_gyro(kChannels[c]) ? units::radps_to_degph(1.0) : units::mps2_to_ug(1.0);
      bool everywhere = true;
      size_t in_run_trials = 0;
      std::vector<std::vector<double>> groups;
      std::vector<double> trial_days;
      for (size_t ti = 0; ti < r.trials.size() && everywhere; ++ti) {
        const auto it = ld.by_trial.find(ti);
        if (it == ld.by_trial.end() || !it->second.mean[c]) {
          everywhere = false;
          break;
        }
        cr.trial_means.push_back(it->second.mean[c]->mean);
        cr.trial_mean_sigmas.push_back(it->second.mean[c]->sigma_mean);
        const std::vector<double>& wm = it->second.window_means[c];
        if (wm.size() > 1) {  // one window says nothing of the in-run spread
          const double sd = estimation::mean_std(wm).std;
          cr.in_run_std += sd * sd;
          ++in_run_trials;
        }
        groups.push_back(wm);
        trial_days.push_back(days[ti]);
      }
      if (!everywhere) continue;
      const size_t n = cr.trial_means.size();
      const estimation::MeanStd ms = estimation::mean_std(cr.trial_means);
      cr.grand_mean = ms.mean;
      cr.turn_on_std = ms.std;
      cr.turn_on_ci = estimation::std_interval(cr.turn_on_std, n);
      // NaN (undetermined, null in JSON) when no trial had two windows.
      cr.in_run_std = in_run_trials ? std::sqrt(cr.in_run_std / static_cast<double>(in_run_trials))
                                    : std::numeric_limits<double>::quiet_NaN();
      cr.anova = estimation::one_way_anova(groups);
      if (r.trend_shown) cr.trend_per_day = estimation::fit_line(trial_days, cr.trial_means);
      const LongestStatic& ls = ld.longest;
      if (ls.dt_s > 0.0 && ls.values[c].size() >= 8) {
        // At most 2^18 points: longer records are averaged in blocks first.
        const size_t block = std::max<size_t>(1, (ls.values[c].size() + (1u << 18) - 1) >> 18);
        std::vector<double> x;
        for (size_t k = 0; k + block <= ls.values[c].size(); k += block)
          x.push_back(std::accumulate(ls.values[c].begin() + static_cast<std::ptrdiff_t>(k),
                                      ls.values[c].begin() + static_cast<std::ptrdiff_t>(k + block), 0.0) /
                      static_cast<double>(block));
        if (auto a = estimation::allan_deviation(x, ls.dt_s * static_cast<double>(block), {})) {
          cr.allan_tau_s = a->tau_s;
          cr.allan_adev = a->adev;
          cr.allan_lo = a->adev_lo;
          cr.allan_hi = a->adev_hi;
          cr.allan_trial = ls.trial;
          cr.allan_record_s = ls.duration_s;
        }
      }
      lr.channels.push_back(cr);
    }
    if (!lr.channels.empty()) r.labels.push_back(std::move(lr));
  }
  if (r.labels.empty()) return Error::bad_input("the trials share no static gyro or accelerometer data");
  r.channels = r.labels.front().channels;

  // Provenance: each trial's software and instruments, from its run.
  {
    std::map<int64_t, db::RunProvenance> runs;
    for (const auto& t : r.trials) {
      if (!runs.count(t.run_id)) {
        Result<db::RunProvenance> p = store.run_provenance(t.run_id);
        if (!p) return p.error();
        runs[t.run_id] = *p;
      }
      r.provenance.push_back(runs[t.run_id]);
    }
  }

  // Every measurement stored with the trials; each trial's are read once.
  std::vector<std::vector<db::Measurement>> stored;
  for (const auto& t : r.trials) {
    Result<std::vector<db::Measurement>> ms = store.measurements(t.id);
    if (!ms) return ms.error();
    stored.push_back(std::move(*ms));
  }
  {
    std::map<std::string, size_t> index;
    for (size_t ti = 0; ti < r.trials.size(); ++ti) {
      std::map<std::string, bool> seen;  // a trial's first value of a name (a retried estimate stores again)
      for (const db::Measurement& m : stored[ti]) {
        if (seen[m.name]) continue;
        seen[m.name] = true;
        auto [it, added] = index.try_emplace(m.name, r.measurements.size());
        if (added) {
          MeasurementRepeatability x;
          x.name = m.name;
          x.unit = m.unit;
          x.circular = is_circular_measurement(m.name, m.unit);
          r.measurements.push_back(x);
        }
        MeasurementRepeatability& x = r.measurements[it->second];
        (m.verdict == "PASS"         ? x.pass
         : m.verdict == "MARGINAL"   ? x.marginal
         : m.verdict == "FAIL"       ? x.fail
         : m.verdict == "UNRESOLVED" ? x.unresolved
                                     : x.info)++;
        if (m.upper_bound) {  // undetermined by that trial's record: its bound, not a value
          x.upper_bounds.push_back(*m.upper_bound);
          x.bound_trials.push_back(r.trials[ti].id);
        }
        if (!std::isfinite(m.value)) continue;  // a FAIL without a value, or a bound (its reason is stored)
        x.values.push_back(m.value);
        x.sigmas.push_back(m.sigma);
        x.trials.push_back(r.trials[ti].id);
      }
    }
    std::erase_if(r.measurements, [&r](const MeasurementRepeatability& x) {
      if (!x.values.empty()) return false;
      r.notes.push_back(x.name + ": no trial gave a value (" + std::to_string(x.fail) + " FAIL" +
                        (x.upper_bounds.empty()
                             ? std::string()
                             : ", " + std::to_string(x.upper_bounds.size()) + " not resolved by the record, at most " +
                                   fmt(*std::max_element(x.upper_bounds.begin(), x.upper_bounds.end())) + " " +
                                   x.unit) +
                        ")");
      return true;
    });
    for (MeasurementRepeatability& x : r.measurements) {
      x.n = x.values.size();
      const estimation::MeanStd ms =
          x.circular ? estimation::circular_mean_std(x.values, 360.0) : estimation::mean_std(x.values);
      x.mean = ms.mean;
      if (x.n >= 2) {
        x.std = ms.std;
        x.std_ci95 = estimation::std_interval(*x.std, x.n);
      }
    }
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
        a.sigmas.push_back(s.value_or(std::numeric_limits<double>::quiet_NaN()));  // null: none stored
        a.trials.push_back(t.id);
      }
    }
    if (a.values.size() >= 2) {
      // Yaw wraps: averaged on the circle.
      const estimation::MeanStd ms =
          a.name == "yaw_deg" ? estimation::circular_mean_std(a.values, 360.0) : estimation::mean_std(a.values);
      a.mean = ms.mean;
      a.std = ms.std;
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

namespace {

nlohmann::json opt(const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(); }

nlohmann::json channel_json(const ChannelRepeatability& c, bool trend_shown) {
  nlohmann::json x;
  x["label"] = c.label;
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
  x["trend_per_day"] = trend_shown ? nlohmann::json(c.trend_per_day.slope) : nlohmann::json();
  x["trend_sigma_per_day"] = trend_shown ? nlohmann::json(c.trend_per_day.sigma_slope) : nlohmann::json();
  x["display_unit"] = c.unit;
  x["turn_on_std_display"] = c.turn_on_std * c.to_display;
  x["allan"] = {{"tau_s", c.allan_tau_s}, {"adev", c.allan_adev},   {"adev_lo", c.allan_lo},
                {"adev_hi", c.allan_hi},  {"trial", c.allan_trial}, {"record_s", c.allan_record_s}};
  return x;
}

std::string instruments_text(const db::RunProvenance& p) {
  std::string s = p.bench_name.empty()  ? ""
                  : p.lab_login.empty() ? p.bench_name + ": "
                                        : p.bench_name + " (delivered by login " + p.lab_login + "): ";
  for (size_t i = 0; i < p.instruments.size(); ++i) {
    const auto& x = p.instruments[i];
    s += (i ? "; " : "") + x.role + " " + x.model + (x.serial.empty() ? "" : " s/n " + x.serial) +
         (x.firmware.empty() ? "" : " fw " + x.firmware) + (x.source == "device" ? "" : " (per bench file)");
  }
  if (p.instruments.empty()) s += "(instruments not recorded)";
  const bool imu_named = std::any_of(p.instruments.begin(), p.instruments.end(),
                                     [](const db::InstrumentRow& x) { return x.role == "imu" && !x.model.empty(); });
  if (!imu_named && !p.imu_model.empty()) s += "; IMU model " + p.imu_model;
  return s;
}

std::string label_title(const std::string& label) { return label.empty() ? "whole trial" : "record '" + label + "'"; }

}  // namespace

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
                 {"estimator", "static samples per record label"}};
  j["trial_ids"] = nlohmann::json::array();
  j["power_on_utc"] = nlohmann::json::array();
  j["trial_simulated"] = nlohmann::json::array();
  for (const auto& t : r.trials) {
    j["trial_ids"].push_back(t.id);
    j["trial_seqs"].push_back(t.seq);  // the trial's number in its run (a retried trial leaves a gap)
    j["power_on_utc"].push_back(t.power_on_utc);
    j["trial_simulated"].push_back(t.simulated);
  }
  j["trial_provenance"] = nlohmann::json::array();
  for (const auto& p : r.provenance) {
    nlohmann::json in = nlohmann::json::array();
    for (const auto& i : p.instruments)
      in.push_back(
          {{"role", i.role}, {"model", i.model}, {"serial", i.serial}, {"firmware", i.firmware}, {"source", i.source}});
    j["trial_provenance"].push_back({{"software_version", p.software_version},
                                     {"bench", p.bench_name},
                                     {"imu_model", p.imu_model},
                                     {"instruments", in}});
    if (!p.lab_login.empty()) j["trial_provenance"].back()["lab_login"] = p.lab_login;  // the lab store's
  }
  j["span_days"] = r.span_days;
  j["trend_shown"] = r.trend_shown;
  j["measurements"] = nlohmann::json::object();
  for (const auto& m : r.measurements) {
    nlohmann::json sig = nlohmann::json::array();
    for (const auto& s : m.sigmas) sig.push_back(opt(s));
    j["measurements"][m.name] = {
        {"n", m.n},
        {"mean", m.mean},
        {"std", opt(m.std)},
        {"std_ci95", m.std_ci95 ? nlohmann::json({m.std_ci95->lo, m.std_ci95->hi}) : nlohmann::json()},
        {"unit", m.unit},
        {"values", m.values},
        {"sigmas", sig},
        {"trials", m.trials},
        {"circular", m.circular},
        {"verdicts",
         {{"PASS", m.pass},
          {"MARGINAL", m.marginal},
          {"FAIL", m.fail},
          {"INFO", m.info},
          {"UNRESOLVED", m.unresolved}}},
        {"upper_bounds", m.upper_bounds},
        {"upper_bound_trials", m.bound_trials}};
  }
  for (const auto& c : r.channels) j["channels"][c.name] = channel_json(c, r.trend_shown);
  j["labels"] = nlohmann::json::object();
  for (const auto& l : r.labels) {
    nlohmann::json x;
    x["static_s"] = l.static_s;
    x["left_out_s"] = l.left_out_s;
    for (const auto& c : l.channels) x["channels"][c.name] = channel_json(c, r.trend_shown);
    j["labels"][l.label] = x;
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

namespace {

std::string g(double v, int digits = 5) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

std::string opt_text(const std::optional<double>& v, int digits = 4) { return v ? g(*v, digits) : "-"; }

}  // namespace

std::string render_markdown(const RepeatabilityReport& r) {
  std::ostringstream o;
  o << "# Turn-on repeatability" << (r.options.imu_serial.empty() ? "" : " of IMU " + r.options.imu_serial) << "\n\n";
  o << r.trials.size() << " trials, " << r.trials.front().power_on_utc << " to " << r.trials.back().power_on_utc
    << "; generated " << r.generated_utc << ".\n\n";
  if (!r.measurements.empty()) {
    o << "## Estimates\n\n| estimate | n | mean | turn-on std (95 % CI) | unit | PASS | MARGINAL | FAIL | UNRESOLVED "
         "|\n"
      << "|---|---|---|---|---|---|---|---|---|\n";
    for (const auto& m : r.measurements) {
      o << "| " << m.name << " | " << m.n << " | " << g(m.mean, 6) << " | " << opt_text(m.std);
      if (m.std_ci95) o << " (" << g(m.std_ci95->lo, 4) << " - " << g(m.std_ci95->hi, 4) << ")";
      o << " | " << m.unit << " | " << m.pass << " | " << m.marginal << " | " << m.fail << " | " << m.unresolved;
      if (!m.upper_bounds.empty()) {
        o << " (at most " << g(*std::max_element(m.upper_bounds.begin(), m.upper_bounds.end()), 4) << ")";
      }
      o << " |\n";
    }
    o << "\nPer turn-on (trial: value, 1-sigma where the estimator gave one):\n\n| estimate | values |\n|---|---|\n";
    for (const auto& m : r.measurements) {
      o << "| " << m.name << " |";
      for (size_t i = 0; i < m.values.size(); ++i) {
        o << (i ? "; " : " ") << m.trials[i] << ": " << g(m.values[i], 6)
          << (m.sigmas[i] ? " +- " + g(*m.sigmas[i], 3) : std::string());
      }
      o << " " << m.unit << " |\n";
    }
    o << "\n";
  }
  for (const auto& l : r.labels) {
    o << "## Static data: " << label_title(l.label) << "\n\n";
    o << "| channel | mean | turn-on std (95 % CI) | in-run | operating | shutdown | F (p) | trend / day | unit |\n";
    o << "|---|---|---|---|---|---|---|---|---|\n";
    for (const auto& c : l.channels) {
      const double k = c.to_display;
      o << "| " << c.name << " | " << fmt(c.grand_mean * k) << " | " << fmt(c.turn_on_std * k) << " ("
        << fmt(c.turn_on_ci.lo * k) << " - " << fmt(c.turn_on_ci.hi * k) << ") | " << fmt(c.in_run_std * k) << " | "
        << fmt(c.anova.sigma_within * k) << " | " << fmt(c.anova.sigma_between * k) << " | " << fmt(c.anova.F, 2)
        << " (" << fmt(c.anova.p_value, 4) << ") | " << (r.trend_shown ? fmt(c.trend_per_day.slope * k) : "-") << " | "
        << c.unit << " |\n";
    }
    o << "\n";
  }
  if (!r.alignment.empty()) {
    o << "| alignment | mean | std | trials |\n|---|---|---|---|\n";
    for (const auto& a : r.alignment) {
      o << "| " << a.name << " | " << fmt(a.mean) << " | " << fmt(a.std) << " | " << a.values.size() << " |\n";
    }
  }
  o << "\n| trial | power on | software | bench and instruments |\n|---|---|---|---|\n";
  for (size_t i = 0; i < r.trials.size(); ++i) {
    o << "| " << r.trials[i].id << " | " << r.trials[i].power_on_utc << " | " << r.provenance[i].software_version
      << " | " << instruments_text(r.provenance[i]) << " |\n";
  }
  o << "\n**Method.** " << method_text(r) << "\n";
  for (const auto& n : r.notes) o << "\nNote: " << n << "\n";
  return o.str();
}

namespace {

// A chart drawn by dygraphs (inlined once per page): error bars, log axes,
// nice ticks, values on hover. `rows` are [x, y...] or, with error bars,
// [x, [y, sigma]...]; `x_turn_on` draws integer ticks only.
struct Chart {
  std::string id, title, xlabel, ylabel;
  std::vector<std::string> series;
  nlohmann::json rows = nlohmann::json::array();
  bool error_bars = false, log_x = false, log_y = false, x_turn_on = false, points_only = false;
};

std::string chart_html(const Chart& c) {
  nlohmann::json opts = {{"title", c.title},
                         {"xlabel", c.xlabel},
                         {"ylabel", c.ylabel},
                         {"labels", nlohmann::json::array()},
                         {"errorBars", c.error_bars},
                         {"sigma", 1.0},
                         {"logscale", c.log_y},
                         {"legend", "always"},
                         {"labelsSeparateLines", true},
                         {"drawPoints", true},
                         {"pointSize", 3},
                         {"strokeWidth", c.points_only ? 0.0 : 1.5},
                         {"maxNumberWidth", 12},  // -1000330 ug, not -1.00e6 six times
                         {"digitsAfterDecimal", 3},
                         {"width", 620},
                         {"height", 300}};
  opts["labels"].push_back(c.xlabel);
  for (const auto& s : c.series) opts["labels"].push_back(s);
  std::ostringstream o;
  o << "<div class='chart' id='" << esc(c.id) << "' data-title='" << esc(c.title) << "'></div><script>rbChart('"
    << esc(c.id) << "'," << c.rows.dump() << "," << opts.dump() << "," << (c.log_x ? "true" : "false") << ","
    << (c.x_turn_on ? "true" : "false") << ");</script>";
  return o.str();
}

// Sets up each chart: integer ticks for turn-ons, log x where asked, and a
// marker in the DOM that the chart drew (the browser test reads it).
constexpr const char* kChartScript = R"js(
function rbChart(id, rows, opts, logX, turnOn) {
  var el = document.getElementById(id);
  opts.axes = {x: {logscale: logX}, y: {axisLabelWidth: 84}};
  if (turnOn) {
    opts.axes.x.ticker = function(a, b, pixels, o, d, vals) {
      return Dygraph.numericTicks(a, b, pixels, o, d, vals).filter(function(t) { return Number.isInteger(t.v); });
    };
    opts.axes.x.valueFormatter = function(v) { return 'turn-on ' + v; };
    opts.dateWindow = [0.5, rows.length + 0.5];
  }
  // Per-turn-on values are separate measurements: a point with a 1-sigma
  // whisker each, never a band that joins them.
  if (turnOn && opts.errorBars) opts.plotter = rbWhiskers;
  opts.drawCallback = function(g, initial) { if (initial) el.setAttribute('data-drawn', rows.length); };
  new Dygraph(el, rows, opts);
}
function rbWhiskers(e) {
  var ctx = e.drawingContext, area = e.plotArea;
  ctx.strokeStyle = e.color;
  ctx.fillStyle = e.color;
  ctx.lineWidth = 1.2;
  e.points.forEach(function(p) {
    if (isNaN(p.canvasy)) return;
    if (!isNaN(p.y_top) && !isNaN(p.y_bottom)) {
      var top = area.y + p.y_top * area.h, bottom = area.y + p.y_bottom * area.h;
      ctx.beginPath();
      ctx.moveTo(p.canvasx, top); ctx.lineTo(p.canvasx, bottom);
      ctx.moveTo(p.canvasx - 4, top); ctx.lineTo(p.canvasx + 4, top);
      ctx.moveTo(p.canvasx - 4, bottom); ctx.lineTo(p.canvasx + 4, bottom);
      ctx.stroke();
    }
    ctx.beginPath();
    ctx.arc(p.canvasx, p.canvasy, 3, 0, 2 * Math.PI);
    ctx.fill();
  });
}
)js";

}  // namespace

std::string render_html(const RepeatabilityReport& r) {
  std::ostringstream o;
  const std::string title =
      "Turn-on repeatability" + (r.options.imu_serial.empty() ? "" : " of IMU " + r.options.imu_serial);
  o << "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>" << esc(title) << "</title><style>"
    << "body{font-family:sans-serif;margin:2em;max-width:1400px}table{border-collapse:collapse;margin-bottom:1em}"
    << "td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}th{background:#eee}td:first-child{text-align:left}"
    << ".plots{display:flex;flex-wrap:wrap;gap:18px}.chart{width:620px;height:300px}"
    << ".method{max-width:900px;color:#333}.fail{color:#b00}</style><style>"
    << std::string_view(kDygraphCss, kDygraphCssSize) << "</style><script>"
    << std::string_view(kDygraphJs, kDygraphJsSize) << "</script><script>" << kChartScript << "</script></head><body>";
  o << "<h1>" << esc(title) << "</h1>";
  o << "<p id='summary'>" << r.trials.size() << " trials, " << esc(r.trials.front().power_on_utc) << " to "
    << esc(r.trials.back().power_on_utc) << ". Generated " << esc(r.generated_utc) << " by ratebench "
    << esc(r.options.software_version) << ".</p>";
  int chart_no = 0;
  const auto next_id = [&chart_no] { return "chart" + std::to_string(++chart_no); };
  if (!r.measurements.empty()) {
    o << "<h2>Estimates</h2><table id='measurements'><tr><th>estimate</th><th>n</th><th>mean</th>"
      << "<th>turn-on std</th><th>95 % CI</th><th>unit</th><th>PASS</th><th>MARGINAL</th><th>FAIL</th>"
      << "<th title='not resolved by the record: an upper bound, neither pass nor fail'>UNRESOLVED</th></tr>";
    for (const auto& m : r.measurements) {
      o << "<tr><td>" << esc(m.name) << "</td><td>" << m.n << "</td><td>" << g(m.mean, 6) << "</td><td>"
        << opt_text(m.std) << "</td><td>"
        << (m.std_ci95 ? g(m.std_ci95->lo, 4) + " - " + g(m.std_ci95->hi, 4) : std::string("-")) << "</td><td>"
        << esc(m.unit) << "</td><td>" << m.pass << "</td><td>" << m.marginal << "</td><td"
        << (m.fail ? " class='fail'" : "") << ">" << m.fail << "</td><td>" << m.unresolved
        << (m.upper_bounds.empty()
                ? std::string()
                : " (at most " + g(*std::max_element(m.upper_bounds.begin(), m.upper_bounds.end()), 4) + ")")
        << "</td></tr>";
    }
    o << "</table><div class='plots'>";
    for (const auto& m : r.measurements) {
      Chart c{next_id(), m.name + " per turn-on", "turn-on", m.unit, {m.name}};
      c.error_bars = true, c.x_turn_on = true, c.points_only = true;
      const double ref = m.mean;  // circular values are drawn unwrapped about their mean
      for (size_t i = 0; i < m.values.size(); ++i) {
        const double v = m.circular ? ref + std::remainder(m.values[i] - ref, 360.0) : m.values[i];
        c.rows.push_back({static_cast<double>(i + 1),
                          {v, m.sigmas[i].value_or(std::numeric_limits<double>::quiet_NaN())}});  // no whisker
      }
      o << chart_html(c);
    }
    o << "</div>";
  }
  for (const auto& l : r.labels) {
    o << "<h2>Static data: " << esc(label_title(l.label)) << "</h2>";
    double used = 0.0;
    for (double s : l.static_s) used += s;
    o << "<p>" << fmt(used, 1) << " s of static samples used over the trials; " << fmt(l.left_out_s, 1)
      << " s of this record left out (motion, warm-up).</p>";
    o << "<table class='channels'" << (&l == &r.labels.front() ? " id='channels'" : "")
      << "><tr><th>channel</th><th>mean</th><th>turn-on std</th><th>95 % CI</th><th>in-run</th><th>operating</th>"
      << "<th>shutdown</th><th>F</th><th>p</th><th>trend / day</th><th>unit</th></tr>";
    for (const auto& c : l.channels) {
      const double k = c.to_display;
      o << "<tr><td>" << c.name << "</td><td>" << fmt(c.grand_mean * k) << "</td><td class='turn-on'>"
        << fmt(c.turn_on_std * k) << "</td><td>" << fmt(c.turn_on_ci.lo * k) << " - " << fmt(c.turn_on_ci.hi * k)
        << "</td><td>" << fmt(c.in_run_std * k) << "</td><td>" << fmt(c.anova.sigma_within * k) << "</td><td>"
        << fmt(c.anova.sigma_between * k) << "</td><td>" << fmt(c.anova.F, 2) << "</td><td>" << fmt(c.anova.p_value, 4)
        << "</td><td>" << (r.trend_shown ? fmt(c.trend_per_day.slope * k) : "-") << "</td><td>" << c.unit
        << "</td></tr>";
    }
    o << "</table><div class='plots'>";
    for (const auto& c : l.channels) {
      Chart ch{next_id(), c.name + " per turn-on, " + label_title(l.label), "turn-on", c.unit, {c.name}};
      ch.error_bars = true, ch.x_turn_on = true, ch.points_only = true;
      for (size_t i = 0; i < c.trial_means.size(); ++i)
        ch.rows.push_back(
            {static_cast<double>(i + 1), {c.trial_means[i] * c.to_display, c.trial_mean_sigmas[i] * c.to_display}});
      o << chart_html(ch);
    }
    // Allan deviation of the longest static interval, gyros and accelerometers apart.
    for (const bool gyro : {true, false}) {
      std::vector<const ChannelRepeatability*> cs;
      for (const auto& c : l.channels) {
        if ((c.unit == "deg/h") == gyro && !c.allan_tau_s.empty()) cs.push_back(&c);
      }
      if (cs.empty()) continue;
      Chart ch{next_id(),
               std::string(gyro ? "Gyro" : "Accelerometer") + " Allan deviation, " + label_title(l.label) + " (trial " +
                   std::to_string(cs.front()->allan_trial) + ", " + fmt(cs.front()->allan_record_s, 0) + " s)",
               "tau (s)",
               gyro ? "deg/h" : "ug",
               {}};
      ch.log_x = true, ch.log_y = true;
      for (const auto* c : cs) ch.series.push_back(c->name);
      std::map<double, nlohmann::json> by_tau;
      for (size_t k = 0; k < cs.size(); ++k) {
        for (size_t i = 0; i < cs[k]->allan_tau_s.size(); ++i) {
          auto& row = by_tau[cs[k]->allan_tau_s[i]];
          if (row.is_null()) row = nlohmann::json::array({cs[k]->allan_tau_s[i]});
          while (row.size() < k + 1) row.push_back(nullptr);
          row.push_back(cs[k]->allan_adev[i] * cs[k]->to_display);
        }
      }
      for (auto& [tau, row] : by_tau) {
        while (row.size() < cs.size() + 1) row.push_back(nullptr);
        ch.rows.push_back(row);
      }
      o << chart_html(ch);
    }
    o << "</div>";
  }
  if (!r.alignment.empty()) {
    o << "<h2>Alignment repeatability</h2><table id='alignment'><tr><th>angle</th><th>mean (deg)</th><th>std (deg)</th>"
      << "<th>trials</th></tr>";
    for (const auto& a : r.alignment) {
      o << "<tr><td>" << a.name << "</td><td>" << fmt(a.mean) << "</td><td>" << fmt(a.std) << "</td><td>"
        << a.values.size() << "</td></tr>";
    }
    o << "</table>";
  }
  if (!r.convergence.empty()) {
    o << "<h2>Alignment convergence, trial " << r.convergence_trial
      << " (estimate and 1-sigma bounds)</h2><div class='plots'>";
    Chart yaw{next_id(), "Yaw (filtered)", "t (s)", "deg", {"yaw"}},
        roll{next_id(), "Roll (smoothed)", "t (s)", "deg", {"roll"}};
    yaw.error_bars = roll.error_bars = true;
    for (const auto& p : r.convergence) {
      yaw.rows.push_back({p.t_s, {p.yaw_deg, p.sigma_yaw_deg}});
      roll.rows.push_back({p.t_s, {p.roll_deg, p.sigma_roll_deg}});
    }
    o << chart_html(yaw) << chart_html(roll) << "</div>";
  }
  o << "<h2>Trials</h2><table id='trials'><tr><th>trial</th><th>power on (UTC)</th><th>samples</th><th>seconds</th>"
    << "<th>procedure</th><th>simulated</th><th>software</th><th>bench and instruments</th></tr>";
  for (size_t i = 0; i < r.trials.size(); ++i) {
    const auto& t = r.trials[i];
    const auto& p = r.provenance[i];
    o << "<tr><td>" << t.id << "</td><td>" << esc(t.power_on_utc) << "</td><td>" << t.samples << "</td><td>"
      << fmt(t.duration_s, 1) << "</td><td>" << esc(t.procedure_name) << "</td><td>" << (t.simulated ? "yes" : "no")
      << "</td><td>" << esc(p.software_version.empty() ? "-" : "ratebench " + p.software_version)
      << "</td><td style='text-align:left'>" << esc(instruments_text(p)) << "</td></tr>";
  }
  o << "</table><h2>Method</h2><p class='method' id='method'>" << esc(method_text(r)) << "</p>";
  for (const auto& n : r.notes) o << "<p class='note'>Note: " << esc(n) << "</p>";
  o << "</body></html>\n";
  return o.str();
}

}  // namespace ratebench::procedures
