#pragma once
// Static-interval detection, shared by every method that needs rest periods
// (multi-position calibration, the rotation method, alignment on a table).
//
// The record is cut into windows of `window_s` that overlap by half. A window
// is static when, compared with the initial rest period (the first
// `init_rest_s`, which must be static):
//   - the accelerometer variance (sum over axes) is below k * its rest value,
//   - the gyro variance is below k * its rest value, and
//   - the gyro mean differs from the rest mean by less than rate_threshold
//     (catches constant-rate turns, whose variance is low; rotation about
//     the vertical does not change the accelerometers at all).
// A sample is static when every window covering it is. Runs of static samples
// shorter than min_static_s are dropped. Variances are computed directly per
// window (two passes), never from running sums of squares, which lose the
// micro-g variances under g^2.

#include <span>
#include <string>
#include <vector>

#include "ratebench/core/result.h"
#include "ratebench/core/samples.h"

namespace ratebench::estimation {

struct StaticDetectionOptions {
  double window_s = 1.0;
  double init_rest_s = 10.0;
  double variance_factor = 8.0;          // k
  double rate_threshold_radps = 3.5e-4;  // 0.02 deg/s (72 deg/h): far above earth rate changes
  double gyro_raw_per_radps = 1.0;       // nominal gyro unit of raw logs (57.3 for deg/s), for the threshold
  double min_static_s = 5.0;
  double guard_s = 0.5;   // trimmed from each inner edge: the slow start and end of a move
  bool use_accel = true;  // false: logs without accelerometers
  bool use_gyro = true;   // false: logs without gyros
  bool IsValid(std::string* why) const;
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
