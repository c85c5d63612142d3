#pragma once
// Turn-on repeatability reports over the trials in the store.
//
// Method (stated in every report): per trial, samples before `skip_s`
// (warm-up) are left out; the rest is cut into windows of `window_s` (from
// the store's one-second chunk summaries, so the report never reads raw
// samples except for the one convergence plot). Per channel:
//   trial mean            mean of the trial's samples after the skip
//   turn-on repeatability sample standard deviation of the trial means
//                         (vendors define it differently: this is the one)
//   in-run stability      rms over trials of the standard deviation of the
//                         window means within each trial
//   operating/shutdown    one-way ANOVA of window means grouped by trial:
//                         within (operating) and between (shutdown) sigmas,
//                         F and its p-value (the classic lab split)
//   trend                 least-squares slope of trial means over days
// Confidence: 95 % interval of the turn-on standard deviation (chi-square).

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

struct ChannelRepeatability {
  std::string name;                       // canonical CSV channel (gx ... az)
  std::string unit;                       // display unit: deg/h or ug
  double to_display = 1;                  // SI -> display
  std::vector<double> trial_means;        // SI, one per trial
  std::vector<double> trial_mean_sigmas;  // SI
  double grand_mean = 0.0;
  double turn_on_std = 0.0;  // SI
  estimation::Interval95 turn_on_ci;
  double in_run_std = 0.0;  // SI
  estimation::Anova anova;
  estimation::LineFit trend_per_day;            // SI per day
  std::vector<double> allan_tau_s, allan_adev;  // from the longest trial's one-second means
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
  std::vector<ChannelRepeatability> channels;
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
std::string render_html(const RepeatabilityReport& r);  // one self-contained file with SVG plots

}  // namespace ratebench::procedures
