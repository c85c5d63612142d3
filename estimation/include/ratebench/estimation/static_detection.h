#pragma once
// Static-interval detection, shared by every method that needs rest periods
// (multi-position calibration, the rotation method, alignment on a table).
//
// The record is cut into windows of `window_s` that overlap by half. A window
// is static when, compared with the initial rest period (the first
// `init_rest_s`, which must be static):
//   - the accelerometer variance (sum over axes) is below k * its rest value,
//   - the gyro variance is below k * its rest value, and
//   - the gyro mean differs from the rest mean by less than
//     max(rate_threshold, 6 sigma of a window mean at rest) (catches
//     constant-rate turns, whose variance is low; rotation about the
//     vertical does not change the accelerometers at all).
// The rest reference is robust: medians over the initial period's windows
// (variances, and the gyro mean per axis), so a bump while mounting does not
// move it. Nothing is compared with nominal values, so uncalibrated units
// work: a gyro bias (1 deg/s or more) is the same at every rest and cancels
// against the reference; scale and misalignment errors act on the earth rate
// only at rest (micro-deg/s); accelerometer bias and scale change only means,
// and only variances are used on the accelerometers.
// A sample is static when every window covering it is; runs of static
// samples, trimmed by guard_s at each inner edge, are the intervals. A hold of
// length H leaves a run between H - 2 window_s and H: a run is kept when it
// could come from a hold of min_static_s or longer (run + 2 window_s >=
// min_static_s). The start of the log must be at rest: if its windows are
// much louder than the quietest tenth of the log, or fewer than 80 % of them
// pass their own thresholds, that is an error saying so.
// Limits: a motion that starts more slowly than the noise can show (below
// the rate threshold over a window) is rest until it shows; variances are
// computed directly per window (two passes), never from running sums of
// squares, which lose the micro-g variances under g^2.

#include <span>
#include <string>
#include <vector>

#include "ratebench/core/result.h"
#include "ratebench/core/samples.h"

namespace ratebench::estimation {

struct StaticDetectionOptions {
  double window_s = 1.0;  // see short_holds()
  double init_rest_s = 10.0;
  double variance_factor = 8.0;          // k
  double rate_threshold_radps = 3.5e-4;  // 0.02 deg/s (72 deg/h): far above earth rate changes
  double gyro_raw_per_radps = 1.0;       // nominal gyro unit of raw logs (57.3 for deg/s), for the threshold
  double min_static_s = 5.0;             // the shortest hold kept (to within the 2-window resolution above)
  double guard_s = 0.5;                  // trimmed from each inner edge: the slow start and end of a move
  bool use_accel = true;                 // false: logs without accelerometers
  bool use_gyro = true;                  // false: logs without gyros
  bool IsValid(std::string* why) const;

  // The defaults suit long holds (rotation method, alignment): 1 s windows
  // and 0.5 s trimmed at each edge, so that even a slow, smooth turn (30 deg
  // in 20 s) leaves no motion in a static interval. short_holds() suits
  // multi-position logs with holds of 1 s and more between brisk moves
  // (imu_tk's protocol holds 1-4 s): 0.25 s windows, 0.1 s guard, min_static
  // 1 s. Its limit: the first few tenths of a second of a turn that starts
  // below the rate threshold count as rest.
  static StaticDetectionOptions short_holds();
};

struct Interval {
  size_t begin = 0;  // first sample
  size_t end = 0;    // one past the last sample
  double t_begin_s = 0.0;
  double t_end_s = 0.0;
  size_t size() const { return end - begin; }
  double duration_s() const { return t_end_s - t_begin_s; }
};

// Static intervals in time order. Bad input (a record shorter than the
// initial rest period, or one whose start is not at rest) is an error that
// says what to record instead.
Result<std::vector<Interval>> detect_static(std::span<const ImuSample> samples, const StaticDetectionOptions& options);

// The gaps between consecutive static intervals: the motions.
std::vector<Interval> gaps_between(const std::vector<Interval>& statics, std::span<const ImuSample> samples);

}  // namespace ratebench::estimation
