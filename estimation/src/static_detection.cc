#include "ratebench/estimation/static_detection.h"

#include <algorithm>
#include <charconv>
#include <cmath>

namespace ratebench::estimation {

bool StaticDetectionOptions::IsValid(std::string* why) const {
  if (!(window_s > 0.0 && init_rest_s >= window_s && variance_factor > 1.0 && rate_threshold_radps > 0.0 &&
        min_static_s >= 0.0 && guard_s >= 0.0 && gyro_raw_per_radps > 0.0 && (use_accel || use_gyro))) {
    if (why) *why = "static detection needs window > 0, initial rest >= window, factor > 1, a rate threshold > 0";
    return false;
  }
  return true;
}

StaticDetectionOptions StaticDetectionOptions::short_holds() {
  StaticDetectionOptions o;
  o.window_s = 0.25;
  o.guard_s = 0.1;
  o.min_static_s = 1.0;
  return o;
}

namespace {

struct WindowStats {
  Eigen::Vector3d mean_g, mean_a;
  double var_g, var_a;
};

WindowStats stats(std::span<const ImuSample> s) {
  WindowStats w{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 0.0, 0.0};
  for (const auto& x : s) {
    w.mean_g += x.omega_b_radps;
    w.mean_a += x.f_b_mps2;
  }
  const double n = static_cast<double>(s.size());
  w.mean_g /= n;
  w.mean_a /= n;
  for (const auto& x : s) {
    w.var_g += (x.omega_b_radps - w.mean_g).squaredNorm();
    w.var_a += (x.f_b_mps2 - w.mean_a).squaredNorm();
  }
  w.var_g /= std::max(1.0, n - 1.0);
  w.var_a /= std::max(1.0, n - 1.0);
  return w;
}

}  // namespace

namespace {

double median_of(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

double quantile_of(std::vector<double> v, double q) {
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

}  // namespace

Result<std::vector<Interval>> detect_static(std::span<const ImuSample> s, const StaticDetectionOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return Error::bad_input(why);
  if (s.size() < 4)
    return Error::bad_input("record too short for static detection: " + std::to_string(s.size()) + " samples");
  const double dt = (s.back().t_s - s.front().t_s) / static_cast<double>(s.size() - 1);
  const size_t win = std::max<size_t>(4, static_cast<size_t>(std::lround(o.window_s / dt)));
  const size_t init = static_cast<size_t>(std::lround(o.init_rest_s / dt));
  if (init + win > s.size() || init < win) {
    return Error::bad_input("record too short: static detection needs an initial rest of " +
                            std::to_string(o.init_rest_s) + " s at the start and motion after it");
  }
  const size_t step = std::max<size_t>(1, win / 2);
  std::vector<size_t> starts;
  std::vector<WindowStats> ws;
  for (size_t b = 0; b < s.size(); b += step) {
    const size_t e = std::min(s.size(), b + win);
    if (e - b < 4) break;
    starts.push_back(b);
    ws.push_back(stats(s.subspan(b, e - b)));
    if (e == s.size()) break;
  }
  // Rest reference: medians over the windows of the initial rest, so that a
  // bump while mounting does not move it. The gyro reference is the median
  // window mean per axis: it carries the (uncalibrated) bias and the earth
  // rate, which every later rest shares up to the earth rate's projection.
  std::vector<double> rest_vg, rest_va, rest_mg[3];
  for (size_t k = 0; k < ws.size() && starts[k] + win <= init; ++k) {
    rest_vg.push_back(ws[k].var_g);
    rest_va.push_back(ws[k].var_a);
    for (int a = 0; a < 3; ++a) rest_mg[a].push_back(ws[k].mean_g[a]);
  }
  const double med_vg = median_of(rest_vg), med_va = median_of(rest_va);
  const Eigen::Vector3d ref_g(median_of(rest_mg[0]), median_of(rest_mg[1]), median_of(rest_mg[2]));
  // A floor keeps quantised (or simulated noise-free) data workable.
  const double thr_g = o.variance_factor * std::max(med_vg, 1e-18);
  const double thr_a = o.variance_factor * std::max(med_va, 1e-14);
  const double thr_rate =
      std::max(o.rate_threshold_radps * o.gyro_raw_per_radps, 6.0 * std::sqrt(med_vg / static_cast<double>(win)));
  const auto is_static = [&](const WindowStats& w) {
    bool st = true;
    if (o.use_accel) st = st && w.var_a < thr_a;
    if (o.use_gyro) st = st && w.var_g < thr_g && (w.mean_g - ref_g).norm() < thr_rate;
    return st;
  };
  // The start must be at rest: its windows as quiet as the quietest tenth of
  // the log, and nearly all of them static by the thresholds they define.
  {
    std::vector<double> all_vg, all_va;
    for (const auto& w : ws) all_vg.push_back(w.var_g), all_va.push_back(w.var_a);
    const double q_vg = quantile_of(all_vg, 0.1), q_va = quantile_of(all_va, 0.1);
    size_t quiet = 0;
    for (size_t k = 0; k < rest_vg.size(); ++k) quiet += is_static(ws[k]);
    const double frac = static_cast<double>(quiet) / static_cast<double>(rest_vg.size());
    const bool loud_g = o.use_gyro && med_vg > o.variance_factor * std::max(q_vg, 1e-18);
    const bool loud_a = o.use_accel && med_va > o.variance_factor * std::max(q_va, 1e-14);
    if (loud_g || loud_a || frac < 0.8) {
      // Numbers as text without an I/O header (estimation does no I/O).
      const auto g3 = [](double v) {
        char b[32];
        const auto r = std::to_chars(b, b + sizeof b, v, std::chars_format::general, 3);
        return std::string(b, r.ptr);
      };
      const double ratio = loud_a && !loud_g ? med_va / std::max(q_va, 1e-300) : med_vg / std::max(q_vg, 1e-300);
      return Error::bad_input("the log does not start at rest: in its first " + g3(o.init_rest_s) + " s the " +
                              (loud_a && !loud_g ? "accelerometer" : "gyro") + " variance is " + g3(ratio) +
                              " times that of the quietest tenth of the log and " + g3(100.0 * frac) +
                              " % of the windows are static; record at least " + g3(o.init_rest_s) +
                              " s without touching the unit before the first move (or set the initial rest)");
    }
  }
  // A sample is static when every window covering it is.
  std::vector<uint8_t> moving(s.size(), 0);
  for (size_t k = 0; k < ws.size(); ++k) {
    if (is_static(ws[k])) continue;
    const size_t b = starts[k], e = std::min(s.size(), b + win);
    std::fill(moving.begin() + static_cast<long>(b), moving.begin() + static_cast<long>(e), 1);
  }
  // Samples after the last full window belong to it.
  const size_t guard = static_cast<size_t>(std::lround(o.guard_s / dt));
  const double resolution_s = 2.0 * static_cast<double>(win) * dt;
  std::vector<Interval> out;
  for (size_t i = 0; i < s.size();) {
    if (moving[i]) {
      ++i;
      continue;
    }
    size_t j = i;
    while (j < s.size() && !moving[j]) ++j;
    const double run_s = s[j - 1].t_s - s[i].t_s;
    size_t b = i, e = j;
    if (b > 0) b = std::min(e, b + guard);
    if (e < s.size()) e = std::max(b, e - std::min(e, guard));
    i = j;
    if (e <= b) continue;
    // A hold of length H leaves a static run between H - 2 windows and H.
    if (run_s + resolution_s < o.min_static_s) continue;
    out.push_back(Interval{b, e, s[b].t_s, s[e - 1].t_s});
  }
  return out;
}

std::vector<Interval> gaps_between(const std::vector<Interval>& statics, std::span<const ImuSample> s) {
  std::vector<Interval> out;
  for (size_t k = 1; k < statics.size(); ++k) {
    const size_t b = statics[k - 1].end, e = statics[k].begin;
    if (e > b) out.push_back({b, e, s[b].t_s, s[e - 1].t_s});
  }
  return out;
}

}  // namespace ratebench::estimation
