#include "ratebench/estimation/statistics.h"

#include <cassert>
#include <cmath>

namespace ratebench::estimation {

TriadMean triad_mean(std::span<const ImuSample> samples, bool gyro, int batches) {
  assert(batches >= 2);
  TriadMean out;
  out.n = samples.size();
  if (samples.empty()) return out;
  const auto get = [gyro](const ImuSample& s) -> const Eigen::Vector3d& { return gyro ? s.omega_b_radps : s.f_b_mps2; };
  for (const auto& s : samples) out.mean += get(s);
  const double n = static_cast<double>(samples.size());
  out.mean /= n;
  Eigen::Vector3d ss = Eigen::Vector3d::Zero();
  for (const auto& s : samples) ss += (get(s) - out.mean).cwiseAbs2();
  out.std = (ss / std::max(1.0, n - 1.0)).cwiseSqrt();
  const size_t per = samples.size() / static_cast<size_t>(batches);
  if (per < 2) {
    out.sigma_mean = out.std / std::sqrt(n);
    return out;
  }
  // Batch means over the first batches*per samples.
  Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sum2 = Eigen::Vector3d::Zero();
  for (int b = 0; b < batches; ++b) {
    Eigen::Vector3d m = Eigen::Vector3d::Zero();
    for (size_t i = static_cast<size_t>(b) * per; i < static_cast<size_t>(b + 1) * per; ++i) m += get(samples[i]);
    m /= static_cast<double>(per);
    sum += m;
    sum2 += m.cwiseAbs2();
  }
  const double B = batches;
  const Eigen::Vector3d var_batch = ((sum2 - sum.cwiseAbs2() / B) / (B - 1.0)).cwiseMax(0.0);
  // Scale from batch-mean variance to the variance of the mean of all n samples.
  out.sigma_mean = (var_batch / B * (B * static_cast<double>(per) / n)).cwiseSqrt();
  return out;
}

}  // namespace ratebench::estimation
