#include "ratebench/estimation/rate_test.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <vector>

#include "ratebench/estimation/statistics.h"

namespace ratebench::estimation {

std::optional<double> parse_rate_label_degps(const std::string& label) {
  if (label.rfind("rate:", 0) != 0) return std::nullopt;
  double v = 0.0;
  const char* b = label.data() + 5;
  if (b < label.data() + label.size() && *b == '+') ++b;  // from_chars takes no sign '+'
  const char* e = label.data() + label.size();
  const auto [p, ec] = std::from_chars(b, e, v);
  if (ec != std::errc() || p != e || !std::isfinite(v)) return std::nullopt;
  return v;
}

Result<RateScaleFit> fit_rate_scale(std::span<const RatePoint> points) {
  std::vector<double> x, y, s;
  for (const RatePoint& p : points) {
    x.push_back(p.commanded_radps), y.push_back(p.measured_radps), s.push_back(p.sigma_radps);
  }
  const auto [lo, hi] = std::minmax_element(x.begin(), x.end());
  if (points.size() < 2 || *lo == *hi) {
    return Error::bad_input("the rate test needs records at two different rates or more");
  }
  const WeightedLineFit f = fit_line_weighted(x, y, s);
  RateScaleFit r;
  r.points = points.size();
  r.scale_factor = f.slope - 1.0;
  r.sigma_scale_factor = f.sigma_slope;
  r.bias_radps = f.intercept;
  r.sigma_bias_radps = f.sigma_intercept;
  double worst = 0.0, full = 0.0;
  for (size_t i = 0; i < x.size(); ++i) {
    worst = std::max(worst, std::abs(y[i] - (f.slope * x[i] + f.intercept)));
    full = std::max(full, std::abs(x[i]));
  }
  r.linearity = worst / (std::abs(f.slope) * full);
  return r;
}

}  // namespace ratebench::estimation
