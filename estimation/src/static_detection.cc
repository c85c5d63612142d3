#include "ratebench/estimation/static_detection.h"

#include <algorithm>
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

Result<std::vector<Interval>> detect_static(std::span<const ImuSample> s, const StaticDetectionOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return Error::bad_input(why);
  if (s.size() < 4)
    return Error::bad_input("record too short for static detection: " + std::to_string(s.size()) + " samples");
  const double dt = (s.back().t_s - s.front().t_s) / static_cast<double>(s.size() - 1);
  const size_t win = std::max<size_t>(4, static_cast<size_t>(std::lround(o.window_s / dt)));
  const size_t init = static_cast<size_t>(std::lround(o.init_rest_s / dt));
  if (init + win > s.size()) {
    return Error::bad_input("record too short: static detection needs an initial rest of " +
                            std::to_string(o.init_rest_s) + " s at the start and motion after it");
  }
  // Rest reference: the median of the windows of the initial period, so one
  // bump while mounting does not raise the threshold.
  std::vector<double> rest_vg, rest_va;
  const WindowStats rest_all = stats(s.subspan(0, init));
  for (size_t b = 0; b + win <= init; b += win / 2) {
    const WindowStats w = stats(s.subspan(b, win));
    rest_vg.push_back(w.var_g);
    rest_va.push_back(w.var_a);
  }
  const auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  // A floor keeps quantised (or simulated noise-free) data workable.
  const double thr_g = o.variance_factor * std::max(median(rest_vg), 1e-18);
  const double thr_a = o.variance_factor * std::max(median(rest_va), 1e-14);
  const double thr_rate = std::max(o.rate_threshold_radps * o.gyro_raw_per_radps,
                                   6.0 * std::sqrt(median(rest_vg) / static_cast<double>(win)));

  std::vector<uint8_t> moving(s.size(), 0);
  const size_t step = std::max<size_t>(1, win / 2);
  for (size_t b = 0; b < s.size(); b += step) {
    const size_t e = std::min(s.size(), b + win);
    const WindowStats w = stats(s.subspan(b, e - b));
    bool is_static = true;
    if (o.use_accel) is_static = is_static && w.var_a < thr_a;
    if (o.use_gyro) {
      is_static = is_static && w.var_g < thr_g && (w.mean_g - rest_all.mean_g).norm() < thr_rate;
    }
    if (!is_static) std::fill(moving.begin() + static_cast<long>(b), moving.begin() + static_cast<long>(e), 1);
    if (e == s.size()) break;
  }
  const size_t guard = static_cast<size_t>(std::lround(o.guard_s / dt));
  std::vector<Interval> out;
  for (size_t i = 0; i < s.size();) {
    if (moving[i]) {
      ++i;
      continue;
    }
    size_t j = i;
    while (j < s.size() && !moving[j]) ++j;
    size_t b = i, e = j;
    if (b > 0) b = std::min(e, b + guard);
    if (e < s.size()) e = std::max(b, e - std::min(e, guard));
    i = j;
    if (e <= b) continue;
    const Interval iv{b, e, s[b].t_s, s[e - 1].t_s};
    if (iv.duration_s() >= o.min_static_s) out.push_back(iv);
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
