#pragma once
// Means with honest uncertainties. A sensor's noise is rarely white over a
// whole record (bias drift, Gauss-Markov states), so the sigma of a mean is
// taken from batch means: the record is cut into B equal batches and the
// spread of their means gives sigma_mean = std(batch means) / sqrt(B). For
// white noise this equals std / sqrt(n); for correlated noise it does not
// pretend the samples are independent.

#include <Eigen/Core>
#include <span>

#include "ratebench/core/samples.h"

namespace ratebench::estimation {

struct TriadMean {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Vector3d sigma_mean = Eigen::Vector3d::Zero();  // 1-sigma of the mean, per axis
  Eigen::Vector3d std = Eigen::Vector3d::Zero();         // sample standard deviation
  size_t n = 0;
};

// Mean and its sigma of the gyro (gyro = true) or accelerometer triad of the
// samples; `batches` >= 2 (fewer samples than batches falls back to std/sqrt(n)).
TriadMean triad_mean(std::span<const ImuSample> samples, bool gyro, int batches = 20);

}  // namespace ratebench::estimation
