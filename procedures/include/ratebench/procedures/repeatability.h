#pragma once
// Turn-on repeatability reports over the trials in the store.
//
// Method (stated in every report):
//   estimates      every measurement stored with the trials (the runner's
//                  estimates, analyze --save): per-trial values with their
//                  1-sigma, mean, turn-on standard deviation with its exact
//                  chi-square 95 % interval, verdict counts. Angles named
//                  azimuth or yaw are averaged on the circle. These come first.
//   static data    per record label (before, after, +x up ...): the samples of
//                  that label the static detector keeps (motion, the samples
//                  outside records and the warm-up `skip_s` are left out); a
//                  trial without labels (an imported log) is one static
//                  segment. Per label and channel:
//     trial mean            mean of the trial's static samples
//     turn-on repeatability sample standard deviation of the trial means
//     in-run stability      rms over trials of the standard deviation of the
//                           `window_s` window means within each static interval
//     operating/shutdown    one-way ANOVA of window means grouped by trial
//     trend                 least-squares slope of trial means over days, shown
//                           only when the trials span kMinTrendSpanDays or more
//     Allan deviation       of the longest static interval of any trial
//                           (never across a motion)
//   `channels` are the first label's (the procedure's first record).
#include <optional>
#include <string>
#include <vector>

#include "ratebench/core/result.h"
#include "ratebench/db/store.h"
#include "ratebench/estimation/statistics.h"

namespace ratebench::procedures {

struct RepeatabilityOptions {
  std::string imu_serial;  // empty: every IMU (say which in the report)
  std::string from_utc, to_utc;
  double skip_s = 0.0;
  double window_s = 10.0;
  bool convergence = true;  // rerun the alignment of one trial for the convergence plot
  std::string software_version;
  // Trials from the simulated lab are left out (and counted) unless asked for.
  bool include_simulated = false;
};

// A trend over less time than this says nothing about drift per day.
inline constexpr double kMinTrendSpanDays = 1.0;

struct ChannelRepeatability {
  std::string name;                       // canonical CSV channel (gx ... az)
  std::string label;                      // the record label ("" for unlabelled trials)
  std::string unit;                       // display unit: deg/h or ug
  double to_display = 1;                  // SI -> display
  std::vector<double> trial_means;        // SI, one per trial
  std::vector<double> trial_mean_sigmas;  // SI
  double grand_mean = 0.0;
  double turn_on_std = 0.0;  // SI
  estimation::Interval95 turn_on_ci;
  double in_run_std = 0.0;  // SI
  estimation::Anova anova;
  estimation::LineFit trend_per_day;            // SI per day; meaningful only if the report's trend_shown
  std::vector<double> allan_tau_s, allan_adev;  // of the longest static interval
  std::vector<double> allan_lo, allan_hi;       // its 68 % interval
  int64_t allan_trial = 0;
  double allan_record_s = 0.0;
};

// The static statistics of one record label over the trials.
struct LabelRepeatability {
  std::string label;  // "" : trials without labels (one static segment each)
  std::vector<ChannelRepeatability> channels;
  std::vector<double> static_s;  // static seconds used, per trial
  double left_out_s = 0.0;       // of this label's samples, rejected as motion (all trials)
};

// One stored measurement over the trials that have it.
struct MeasurementRepeatability {
  std::string name, unit;
  std::vector<double> values;
  std::vector<std::optional<double>> sigmas;  // 1-sigma as stored; none if the estimator gave none
  std::vector<int64_t> trials;
  size_t n = 0;
  double mean = 0.0;
  std::optional<double> std;  // turn-on standard deviation (n >= 2)
  std::optional<estimation::Interval95> std_ci95;
  bool circular = false;  // averaged on the circle (deg)
  int pass = 0, marginal = 0, fail = 0, info = 0;
  int unresolved = 0;                 // the record could not decide (an unresolved noise term): neither pass nor fail
  std::vector<double> upper_bounds;   // of the trials whose record left the value undetermined
  std::vector<int64_t> bound_trials;  // their trials
};

struct AlignmentRepeatability {
  std::string name;                    // roll_deg, pitch_deg, yaw_deg
  std::vector<double> values, sigmas;  // per trial that has it
  std::vector<int64_t> trials;
  double mean = 0.0, std = 0.0;
};

struct ConvergencePoint {
  double t_s, roll_deg, pitch_deg, yaw_deg, sigma_roll_deg, sigma_pitch_deg, sigma_yaw_deg;
};

struct RepeatabilityReport {
  RepeatabilityOptions options;
  std::string generated_utc;
  std::vector<db::TrialRow> trials;
  std::vector<db::RunProvenance> provenance;  // per trial: its run's software and instruments
  std::vector<MeasurementRepeatability> measurements;
  std::vector<LabelRepeatability> labels;      // in first-seen order
  std::vector<ChannelRepeatability> channels;  // labels.front()'s
  bool trend_shown = false;
  double span_days = 0.0;
  std::vector<AlignmentRepeatability> alignment;
  std::vector<ConvergencePoint> convergence;  // one trial's fine alignment, if any trial was aligned
  int64_t convergence_trial = 0;
  std::vector<std::string> notes;
  int simulated_left_out = 0;
};

Result<RepeatabilityReport> build_repeatability(db::Store& store, const RepeatabilityOptions& options);

std::string render_json(const RepeatabilityReport& r);
std::string render_csv(const RepeatabilityReport& r);
std::string render_markdown(const RepeatabilityReport& r);
std::string render_html(const RepeatabilityReport& r);  // one self-contained file (charts: dygraphs, inlined)

}  // namespace ratebench::procedures
