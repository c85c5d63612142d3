// IEEE 952 noise terms with their uncertainty, on noise generated here from
// the definitions (not ratebench's simulator, not the estimator's model):
// each term recovered within its own stated sigma, unresolved terms given as
// upper bounds, and a Monte Carlo showing that the stated 1-sigma of N and K
// covers the truth as often as it claims.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include "ratebench/estimation/allan.h"

namespace ratebench::estimation {
namespace {

// ---------------------------------------------------------------- noise
// A rate record sampled every dt: white rate noise of density N (the rate's
// sample sd is N / sqrt(dt)); a random walk of the rate, K (steps of sd
// K sqrt(dt)); a ramp R t; Gauss-Markov components (sigma, Tc), exact AR(1)
// discretisation, stationary start; and the angle quantised in steps of q
// (the rate is the difference of the quantised angle over dt; quantisation
// noise of Q = q / sqrt(12) while the angle moves by more than q per step).
struct Spec {
  double dt = 0.01;
  size_t n = 0;
  double N = 0.0, K = 0.0, R = 0.0, q = 0.0;
  std::vector<std::pair<double, double>> gm;  // (sigma, Tc)
};

std::vector<double> generate(const Spec& s, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> gm_state, phi;
  for (const auto& [sig, tc] : s.gm) {
    gm_state.push_back(sig * g(rng));
    phi.push_back(std::exp(-s.dt / tc));
  }
  std::vector<double> y(s.n);
  double walk = 0.0, angle = 0.0, quantised_prev = 0.0;
  for (size_t i = 0; i < s.n; ++i) {
    double v = s.N / std::sqrt(s.dt) * g(rng) + walk + s.R * static_cast<double>(i) * s.dt;
    walk += s.K * std::sqrt(s.dt) * g(rng);
    for (size_t k = 0; k < gm_state.size(); ++k) {
      v += gm_state[k];
      gm_state[k] = phi[k] * gm_state[k] + s.gm[k].first * std::sqrt(1.0 - phi[k] * phi[k]) * g(rng);
    }
    if (s.q > 0.0) {
      angle += v * s.dt;
      const double quantised = s.q * std::floor(angle / s.q);
      v = (quantised - quantised_prev) / s.dt;
      quantised_prev = quantised;
    }
    y[i] = v;
  }
  return y;
}

// Allan variance of a first-order Gauss-Markov process (IEEE 952 Annex C).
double avar_gm(double tau, double sigma, double tc) {
  const double x = tau / tc;
  return 2.0 * sigma * sigma * tc / tau * (1.0 - tc / (2.0 * tau) * (3.0 - 4.0 * std::exp(-x) + std::exp(-2.0 * x)));
}

NoiseTerms terms_of(const std::vector<double>& y, double dt) {
  const auto c = allan_deviation(y, dt, {});
  EXPECT_TRUE(c);
  return fit_noise_terms(*c);
}

void print(const char* what, const NoiseTerms& t) {
  const char* names[] = {"Q", "N", "B", "K", "R"};
  const NoiseTermEstimate* e[] = {&t.Q_term, &t.N_term, &t.B_term, &t.K_term, &t.R_term};
  std::printf("%s: chi2/dof %.2f, sigma scale %.2f\n", what, t.chi2_per_dof, t.sigma_scale);
  for (int k = 0; k < 5; ++k) {
    if (e[k]->resolved) {
      std::printf("  %s = %.5g +- %.3g\n", names[k], e[k]->value, e[k]->sigma);
    } else {
      std::printf("  %s < %.5g (fit %.3g)\n", names[k], e[k]->upper_bound, e[k]->value);
    }
  }
  std::printf("  B_flat = %.5g (%.5g .. %.5g) at %.4g s%s\n", t.B_flat.value, t.B_flat.lo, t.B_flat.hi, t.B_flat_tau_s,
              t.B_flat.resolved ? "" : " (upper bound)");
}

// Within `band` stated sigmas.
void expect_within(const NoiseTermEstimate& e, double truth, double band, const char* what) {
  ASSERT_TRUE(e.resolved) << what << " not resolved; upper bound " << e.upper_bound << ", truth " << truth;
  EXPECT_LT(std::abs(e.value - truth), band * e.sigma)
      << what << " = " << e.value << " +- " << e.sigma << ", truth " << truth;
}

constexpr double kDeg = std::numbers::pi / 180.0;

TEST(NoiseTerms, WhiteNoiseAloneGivesNAndUpperBoundsForTheRest) {
  Spec s;
  s.dt = 0.01;
  s.n = 200000;
  s.N = 0.1 * kDeg / 60.0;  // 0.1 deg/sqrt(h)
  const NoiseTerms t = terms_of(generate(s, 11), s.dt);
  print("white", t);
  expect_within(t.N_term, s.N, 4.0, "N");
  EXPECT_EQ(t.N, t.N_term.value);
  EXPECT_EQ(t.B, t.B_term.upper_bound);  // the plain numbers of an unresolved term are its bound
  EXPECT_EQ(t.K, t.K_term.upper_bound);
  for (const NoiseTermEstimate* e : {&t.Q_term, &t.B_term, &t.K_term, &t.R_term, &t.B_flat}) {
    EXPECT_FALSE(e->resolved);
    EXPECT_TRUE(std::isfinite(e->upper_bound));
    EXPECT_TRUE(std::isnan(e->sigma));  // a bound, not a number with sigma 0
  }
}

TEST(NoiseTerms, RateRandomWalkAndWhiteNoise) {
  Spec s;
  s.dt = 0.1;
  s.n = 200000;
  s.N = 1e-5;
  s.K = 1e-6;
  const NoiseTerms t = terms_of(generate(s, 12), s.dt);
  print("white + rate random walk", t);
  expect_within(t.N_term, s.N, 4.0, "N");
  expect_within(t.K_term, s.K, 4.0, "K");
  EXPECT_FALSE(t.R_term.resolved);
}

TEST(NoiseTerms, QuantisationOfTheAngle) {
  Spec s;
  s.dt = 0.01;
  s.n = 200000;
  s.N = 2e-4;        // rad/sqrt(s): the angle moves about 2e-5 rad per sample, several quanta
  s.q = 1e-5 * 4.0;  // rad
  const NoiseTerms t = terms_of(generate(s, 13), s.dt);
  print("quantised angle", t);
  expect_within(t.Q_term, s.q / std::sqrt(12.0), 4.0, "Q");
  expect_within(t.N_term, s.N, 4.0, "N");
}

TEST(NoiseTerms, RateRamp) {
  Spec s;
  s.dt = 0.1;
  s.n = 100000;
  s.N = 1e-4;
  s.R = 1e-8;  // rad/s^2
  const NoiseTerms t = terms_of(generate(s, 14), s.dt);
  print("ramp", t);
  expect_within(t.R_term, s.R, 4.0, "R");
  expect_within(t.N_term, s.N, 4.0, "N");
}

TEST(NoiseTerms, BiasInstabilityFromAFlickerLikeSumOfGaussMarkovProcesses) {
  // Equal variances at time constants a factor 2 apart give a 1/f spectrum
  // between about 1/(2 pi 2^14) and 1/(2 pi 0.5) Hz: a plateau of the Allan
  // deviation, whose exact value (the sum of the components' Allan
  // variances) is the truth for B.
  Spec s;
  s.dt = 0.05;
  s.n = 400000;
  s.N = 2e-5;
  for (int k = -1; k <= 14; ++k) s.gm.emplace_back(0.8e-5, std::pow(2.0, k));
  const auto y = generate(s, 15);
  const NoiseTerms t = terms_of(y, s.dt);
  print("flicker-like", t);
  const auto plateau = [&](double tau) {
    double v = 0;
    for (const auto& [sig, tc] : s.gm) v += avar_gm(tau, sig, tc);
    return v;
  };
  double lo = INFINITY, hi = 0;
  for (double tau = 10; tau <= 1000; tau *= 1.2) {
    lo = std::min(lo, plateau(tau));
    hi = std::max(hi, plateau(tau));
  }
  const double f = 2.0 * std::numbers::ln2 / std::numbers::pi;
  const double b_truth = std::sqrt(0.5 * (lo + hi) / f);
  std::printf("plateau B %.4g (%.4g .. %.4g over 10 .. 1000 s)\n", b_truth, std::sqrt(lo / f), std::sqrt(hi / f));
  expect_within(t.B_term, b_truth, 4.0, "B");
  ASSERT_TRUE(t.B_flat.resolved);
  EXPECT_LT(std::abs(t.B_flat.value - b_truth), 3.0 * (t.B_flat.hi - t.B_flat.lo));
}

TEST(NoiseTerms, MemsGyroWithAGaussMarkovDriftHasItsBiasInstability) {
  // White noise 0.3 deg/sqrt(h) and a Gauss-Markov drift of 3 deg/h, 300 s,
  // an hour at 100 Hz. The truth for B is the flat-region reading of this
  // process's exact Allan deviation (its minimum over the taus known to 8
  // degrees of freedom, over 0.664: 3.05 deg/h). The earlier fit gave 0 on a
  // third of such records and a median of 0.9 deg/h.
  Spec s;
  s.dt = 0.01;
  s.n = 360000;
  s.N = 0.3 * kDeg / 60.0;
  s.gm.emplace_back(3.0 * kDeg / 3600.0, 300.0);
  const double degph = kDeg / 3600.0;
  const int records = 12;
  std::vector<double> b_fit, b_flat;
  int zero = 0, resolved = 0;
  double truth = INFINITY, flat_sigma = 0.0;
  for (int r = 0; r < records; ++r) {
    const auto c = allan_deviation(generate(s, 100 + static_cast<uint64_t>(r)), s.dt, {});
    ASSERT_TRUE(c);
    if (r == 0) {
      for (size_t i = 0; i < c->tau_s.size(); ++i) {
        const double tau = c->tau_s[i];
        const double exact = std::sqrt(s.N * s.N / tau + avar_gm(tau, s.gm[0].first, s.gm[0].second));
        if (c->edf[i] >= 8.0) truth = std::min(truth, exact / std::sqrt(2.0 * std::numbers::ln2 / std::numbers::pi));
      }
    }
    const NoiseTerms t = fit_noise_terms(*c);
    b_fit.push_back(t.B / degph);
    b_flat.push_back(t.B_flat.value / degph);
    if (t.B_flat.resolved) flat_sigma = std::max(flat_sigma, t.B_flat.sigma / degph);
    zero += t.B == 0.0;
    if (t.B_term.resolved) {
      ++resolved;
      EXPECT_LT(std::abs(t.B_term.value - truth), 3.0 * t.B_term.sigma) << "record " << r;
    }
  }
  std::sort(b_fit.begin(), b_fit.end());
  std::sort(b_flat.begin(), b_flat.end());
  const double median_fit = 0.5 * (b_fit[records / 2 - 1] + b_fit[records / 2]);
  const double median_flat = 0.5 * (b_flat[records / 2 - 1] + b_flat[records / 2]);
  std::printf(
      "mems, %d records: B (flat) median %.3f deg/h, B (fit) median %.3f deg/h, resolved on %d, 0 on %d; truth %.3f "
      "deg/h\n",
      records, median_flat, median_fit, resolved, zero, truth / degph);
  EXPECT_LE(zero, 2);
  // The lowest of a dozen scattered points is biased low by about one point's
  // sigma (allan.h): the median of 12 within that below, 3 standard errors above.
  EXPECT_GT(median_flat, truth / degph - 1.0 * flat_sigma - 3.0 * 1.25 * flat_sigma / std::sqrt(double(records)));
  EXPECT_LT(median_flat, truth / degph + 3.0 * 1.25 * flat_sigma / std::sqrt(double(records)));
}

// Coverage of the stated 1-sigma of N and K on white noise plus a random
// walk of the rate. 150 records; a calibrated 68.3 % covers with binomial
// sd 3.8 %: the band is 3 sd.
TEST(NoiseTermsMonteCarlo, OneSigmaOfNAndKCoversTheTruth) {
  Spec s;
  s.dt = 0.1;
  s.n = 30000;
  s.N = 1e-5;
  s.K = 1e-6;
  const int records = 150;
  int cover_n = 0, cover_k = 0, resolved_k = 0, bound_k = 0;
  std::vector<double> zn, zk;
  for (int r = 0; r < records; ++r) {
    const NoiseTerms t = terms_of(generate(s, 5000 + static_cast<uint64_t>(r)), s.dt);
    ASSERT_TRUE(t.N_term.resolved);
    cover_n += std::abs(t.N_term.value - s.N) < t.N_term.sigma;
    if (t.K_term.resolved) {
      ++resolved_k;
      cover_k += std::abs(t.K_term.value - s.K) < t.K_term.sigma;
    } else {
      bound_k += s.K < t.K_term.upper_bound;
    }
  }
  const double p = 0.6826894921370859, sd = std::sqrt(p * (1 - p) / records);
  const double fn = double(cover_n) / records, fk = double(cover_k) / std::max(1, resolved_k);
  std::printf(
      "N: 1-sigma covered the truth in %.1f %% of %d records; K: in %.1f %% of the %d where it was resolved (%d "
      "bounds, %d above the truth); binomial sd %.1f %%\n",
      100 * fn, records, 100 * fk, resolved_k, records - resolved_k, bound_k, 100 * sd);
  EXPECT_NEAR(fn, p, 3 * sd);
  EXPECT_GE(resolved_k, records * 9 / 10);
  EXPECT_NEAR(fk, p, 3 * sd);
  EXPECT_EQ(bound_k, records - resolved_k);
}

// White noise has no floor: its Allan deviation falls to the longest tau,
// and the lowest of its scattered last points must not be read as a bias
// instability. Over many records the flat minimum and the fitted B come out
// as upper bounds, each resolved at most at the fit's own false-alarm rate
// (a term resolved at 2 sigma of itself: about 2.3 % one-sided).
TEST(NoiseTermsMonteCarlo, WhiteNoiseHasNoBiasInstabilityFloor) {
  Spec s;
  s.dt = 0.01;
  s.n = 40000;
  s.N = 0.1 * kDeg / 60.0;
  const int records = 120;
  int flat = 0, fitted = 0, above = 0;
  for (int r = 0; r < records; ++r) {
    const NoiseTerms t = terms_of(generate(s, 9000 + static_cast<uint64_t>(r)), s.dt);
    flat += t.B_flat.resolved;
    fitted += t.B_term.resolved;
    above += !t.B_flat.resolved && t.B_flat.upper_bound > 0.0;
  }
  std::printf("white noise, %d records: B_flat resolved on %d, fitted B resolved on %d\n", records, flat, fitted);
  // Binomial: at 2.3 % of 120 records (2.8 expected), P(more than 8) < 0.3 %.
  EXPECT_LE(flat, 8);
  EXPECT_LE(fitted, 8);
  EXPECT_EQ(above, records - flat);
}

}  // namespace
}  // namespace ratebench::estimation
