// Allan, modified Allan and total deviation against plain loop references
// written from the NIST SP 1065 definitions (no cumulative sums), on noise
// generated here (white, random walk, a sum of Gauss-Markov processes),
// recovery of known noise terms, and confidence intervals that cover the
// truth as often as they claim (Monte Carlo, binomial bands).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "ratebench/estimation/allan.h"

namespace ratebench::estimation {
namespace {

// ---------------------------------------------------------------- noise

std::vector<double> white(size_t n, double sd, uint64_t seed, double offset = 0.0) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, sd);
  std::vector<double> y(n);
  for (auto& v : y) v = offset + g(rng);
  return y;
}

// A random walk of the rate: y_i = y_{i-1} + q w_i.
std::vector<double> random_walk(size_t n, double q, uint64_t seed, double start = 0.0) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, q);
  std::vector<double> y(n);
  double v = start;
  for (auto& s : y) s = (v += g(rng));
  return y;
}

// Flicker-like: Gauss-Markov processes with time constants a decade apart
// and equal variance (a 1/f spectrum between 1/(2 pi 1000) and 1/(2 pi)),
// plus a little white noise.
std::vector<double> flicker_like(size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> y(n, 0.0);
  for (double tau : {1.0, 10.0, 100.0, 1000.0}) {
    const double phi = std::exp(-1.0 / tau);
    const double q = std::sqrt(1.0 - phi * phi);
    double s = g(rng);
    for (auto& v : y) {
      s = phi * s + q * g(rng);
      v += s;
    }
  }
  for (auto& v : y) v += 0.1 * g(rng);
  return y;
}

// ---------------------------------------------------------- references

// Averages of m consecutive samples, compared m apart, every start point.
double reference_avar(const std::vector<double>& y, size_t m) {
  const size_t n = y.size();
  std::vector<double> avg;
  for (size_t k = 0; k + m <= n; ++k) {
    double s = 0;
    for (size_t i = k; i < k + m; ++i) s += y[i];
    avg.push_back(s / static_cast<double>(m));
  }
  double sum = 0;
  size_t count = 0;
  for (size_t k = 0; k + m < avg.size(); ++k, ++count) sum += (avg[k + m] - avg[k]) * (avg[k + m] - avg[k]);
  return sum / (2.0 * static_cast<double>(count));
}

// SP 1065 eq. 14 in frequency form: the average over j of
// [sum_{i=j}^{j+m-1} (ybar_{i+m} - ybar_i)]^2 / (2 m^2).
double reference_mvar(const std::vector<double>& y, size_t m) {
  const size_t n = y.size();
  std::vector<double> avg;
  for (size_t k = 0; k + m <= n; ++k) {
    double s = 0;
    for (size_t i = k; i < k + m; ++i) s += y[i];
    avg.push_back(s / static_cast<double>(m));
  }
  double sum = 0;
  size_t count = 0;
  for (size_t j = 0; j + 3 * m <= n + 1; ++j, ++count) {  // the last average used starts at j + 2m - 1
    double inner = 0;
    for (size_t i = j; i < j + m; ++i) inner += avg[i + m] - avg[i];
    sum += inner * inner;
  }
  return sum / (2.0 * static_cast<double>(m * m) * static_cast<double>(count));
}

// SP 1065 eq. 25: the phase x_1..x_N (N = n + 1) extended by reflection
// about both end points, second differences centred at i = 2 .. N-1.
double reference_totvar(const std::vector<double>& y, size_t m) {
  const size_t n = y.size(), N = n + 1;
  std::vector<double> x(N, 0.0);
  for (size_t i = 1; i < N; ++i) {
    double s = 0;
    for (size_t j = 0; j < i; ++j) s += y[j];  // plainly, without a running sum
    x[i] = s;
  }
  // ext[N - 2 + i] = x*_i for i = -(N-2) .. 2N-3 (0-based i).
  std::vector<double> ext(3 * N - 4);
  for (long i = -static_cast<long>(N - 2); i <= static_cast<long>(2 * N - 3); ++i) {
    double v;
    if (i < 0) {
      v = 2 * x[0] - x[static_cast<size_t>(-i)];
    } else if (i >= static_cast<long>(N)) {
      v = 2 * x[N - 1] - x[static_cast<size_t>(2 * static_cast<long>(N - 1) - i)];
    } else {
      v = x[static_cast<size_t>(i)];
    }
    ext[static_cast<size_t>(i + static_cast<long>(N - 2))] = v;
  }
  double sum = 0;
  for (size_t i = 1; i + 1 < N; ++i) {
    const size_t c = i + N - 2;
    const double d = ext[c - m] - 2 * ext[c] + ext[c + m];
    sum += d * d;
  }
  return sum / (2.0 * static_cast<double>(m * m) * static_cast<double>(N - 2));
}

double reference(AllanKind kind, const std::vector<double>& y, size_t m) {
  switch (kind) {
    case AllanKind::adev:
      return reference_avar(y, m);
    case AllanKind::mdev:
      return reference_mvar(y, m);
    case AllanKind::tdev:
      return reference_totvar(y, m);
  }
  return 0.0;
}

// --------------------------------------------------------------- tests

TEST(Allan, EveryKindMatchesTheLoopReferenceAtEveryClusterSize) {
  // Every m from 1 to N/3 on three kinds of noise; tau0 = 1 so the
  // reference needs no scaling.
  const size_t n = 900;
  const std::vector<std::pair<const char*, std::vector<double>>> data = {
      {"white", white(n, 1e-4, 1, 7.3e-5)},  // an offset must not matter
      {"random walk", random_walk(n, 1e-5, 2, 3e-4)},
      {"flicker-like", flicker_like(n, 3)}};
  AllanOptions o;
  for (size_t m = 1; m <= n / 3; ++m) o.cluster_sizes.push_back(m);
  for (AllanKind kind : {AllanKind::adev, AllanKind::mdev, AllanKind::tdev}) {
    o.kind = kind;
    for (const auto& [name, y] : data) {
      const auto c = allan_deviation(y, 1.0, o);
      ASSERT_TRUE(c);
      ASSERT_EQ(c->m.size(), n / 3);
      double worst = 0.0;
      for (size_t i = 0; i < c->m.size(); ++i) {
        const double ref = reference(kind, y, c->m[i]);
        const double rel = std::abs(c->adev[i] * c->adev[i] / ref - 1.0);
        worst = std::max(worst, rel);
        EXPECT_LT(rel, 1e-9) << allan_kind_name(kind) << " " << name << " m = " << c->m[i];
      }
      std::printf("%s, %s: worst relative difference %.2e over m = 1..%zu\n", allan_kind_name(kind), name, worst,
                  n / 3);
    }
  }
}

TEST(Allan, LogSpacedLadderOnALongerRecordMatchesTheReference) {
  const size_t n = 20000;
  std::vector<double> y = white(n, 1e-3, 4, 0.02);
  const auto rw = random_walk(n, 2e-6, 5);
  for (size_t i = 0; i < n; ++i) y[i] += rw[i];
  const double tau0 = 0.01;
  const auto c = allan_deviation(y, tau0, {});
  ASSERT_TRUE(c);
  ASSERT_GE(c->tau_s.size(), 45u);
  EXPECT_LE(c->m.back(), n / 3);
  for (size_t i = 0; i < c->m.size(); ++i) {
    EXPECT_DOUBLE_EQ(c->tau_s[i], tau0 * static_cast<double>(c->m[i]));
    if (c->m[i] > 600) continue;                    // the reference is O(n m)
    const double ref = reference_avar(y, c->m[i]);  // of y, so in y^2: the same scaling as avar
    EXPECT_NEAR(c->adev[i] * c->adev[i] / ref, 1.0, 1e-9) << "m = " << c->m[i];
  }
}

// Past one block of start points (16384), past the longest cluster sizes'
// early end of the block loop, past the modified sum's refresh (65536), on
// two threads: every default cluster size up to N/3 against a long-double
// scalar reference (averages from running sums, no blocks, no vectors).
TEST(Allan, EveryClusterSizeOfALongRecordOnTwoThreadsMatchesAScalarReference) {
  const size_t n = 70000;
  const auto y = flicker_like(n, 8);
  std::vector<long double> S(n + 1, 0.0L);
  for (size_t i = 0; i < n; ++i) S[i + 1] = S[i] + static_cast<long double>(y[i]) + 0.3L;  // an offset too
  const auto avar_ref = [&](size_t m) {
    long double sum = 0.0L;
    size_t count = 0;
    for (size_t k = 0; k + 2 * m <= n; ++k, ++count) {
      const long double d = ((S[k + 2 * m] - S[k + m]) - (S[k + m] - S[k])) / static_cast<long double>(m);
      sum += d * d;
    }
    return static_cast<double>(sum / (2.0L * static_cast<long double>(count)));
  };
  std::vector<double> shifted(y);
  for (double& v : shifted) v += 0.3;
  for (int threads : {1, 2}) {
    AllanOptions o;
    o.threads = threads;
    const auto c = allan_deviation(shifted, 1.0, o);
    ASSERT_TRUE(c);
    EXPECT_GE(c->m.back(), n / 3 - n / 12);
    for (size_t i = 0; i < c->m.size(); ++i) {
      EXPECT_NEAR(c->adev[i] * c->adev[i] / avar_ref(c->m[i]), 1.0, 1e-9) << "threads " << threads << " m " << c->m[i];
    }
    o.kind = AllanKind::mdev;
    const auto md = allan_deviation(shifted, 1.0, o);
    ASSERT_TRUE(md);
    for (size_t i = 0; i < md->m.size() && md->m[i] <= 48; ++i) {
      EXPECT_NEAR(md->adev[i] * md->adev[i] / reference_mvar(shifted, md->m[i]), 1.0, 1e-9)
          << "mdev threads " << threads << " m " << md->m[i];
    }
  }
}

TEST(Allan, TwoThreadsGiveTheSameCurve) {
  const auto y = flicker_like(600000, 6);
  AllanOptions one, two;
  one.threads = 1;
  two.threads = 2;
  for (AllanKind kind : {AllanKind::adev, AllanKind::mdev, AllanKind::tdev}) {
    one.kind = two.kind = kind;
    const auto a = allan_deviation(y, 0.005, one);
    const auto b = allan_deviation(y, 0.005, two);
    ASSERT_TRUE(a && b);
    ASSERT_EQ(a->m, b->m);
    for (size_t i = 0; i < a->m.size(); ++i) EXPECT_NEAR(b->adev[i] / a->adev[i], 1.0, 1e-12) << a->m[i];
  }
}

TEST(Allan, ClusterSizesAreLogSpaced) {
  const auto c = allan_deviation(white(100000, 1.0, 3), 1.0, {});
  ASSERT_TRUE(c);
  for (size_t i = 1; i < c->m.size(); ++i) {
    EXPECT_GT(c->m[i], c->m[i - 1]);
    if (c->m[i] > 16) {
      EXPECT_LT(static_cast<double>(c->m[i]) / static_cast<double>(c->m[i - 1]), 1.25);
    }
  }
  EXPECT_LE(c->m.back(), 100000u / 3);
}

TEST(Allan, WhiteNoiseGivesMinusHalfSlopeAndItsDensity) {
  // Gyro with N = 0.05 deg/sqrt(h) at 200 Hz.
  const double N = 0.05 * M_PI / 180.0 / 60.0;
  const double fs = 200.0;
  const auto y = white(400000, N * std::sqrt(fs), 4);
  const auto c = allan_deviation(y, 1.0 / fs, {});
  ASSERT_TRUE(c);
  for (size_t i = 0; i < c->tau_s.size(); ++i) {
    // Within 4 of the interval's own half-widths (68 %: about 1 sigma).
    const double truth = N / std::sqrt(c->tau_s[i]);
    const double half = truth < c->adev[i] ? c->adev[i] - c->adev_lo[i] : c->adev_hi[i] - c->adev[i];
    EXPECT_LT(std::abs(c->adev[i] - truth), 4.0 * half) << c->tau_s[i];
    if (c->m[i] < 100) {
      EXPECT_EQ(c->alpha[i], 0) << "white FM at m = " << c->m[i];
    }
  }
  const NoiseTerms t = fit_noise_terms(*c);
  EXPECT_NEAR(t.N / N, 1.0, 0.03);
  EXPECT_LT(t.K, 0.1 * N);
}

TEST(Allan, RateRandomWalkIsRecovered) {
  const double fs = 10.0, K = 1e-6, N = 1e-5;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> y(200000);
  double walk = 0;
  for (auto& v : y) {
    walk += K * std::sqrt(1.0 / fs) * g(rng);
    v = walk + N * std::sqrt(fs) * g(rng);
  }
  const auto c = allan_deviation(y, 1.0 / fs, {});
  ASSERT_TRUE(c);
  const NoiseTerms t = fit_noise_terms(*c);
  EXPECT_NEAR(t.N / N, 1.0, 0.05);
  EXPECT_NEAR(t.K / K, 1.0, 0.35);  // few long clusters: K is only known to tens of percent
  EXPECT_EQ(c->alpha.front(), 0);   // white at short tau
  EXPECT_EQ(c->alpha.back(), -2);   // random walk at long tau
}

TEST(Allan, NoiseIdentificationNamesEachPowerLaw) {
  int a = 99;
  ASSERT_TRUE(identify_noise(white(3000, 1.0, 7), 1, &a));
  EXPECT_EQ(a, 0);
  ASSERT_TRUE(identify_noise(random_walk(3000, 1.0, 8), 1, &a));
  EXPECT_EQ(a, -2);
  // White phase noise: the rate is the first difference of white noise.
  const auto x = white(3001, 1.0, 9);
  std::vector<double> y(3000);
  for (size_t i = 0; i < y.size(); ++i) y[i] = x[i + 1] - x[i];
  ASSERT_TRUE(identify_noise(y, 1, &a));
  EXPECT_EQ(a, 2);
  EXPECT_FALSE(identify_noise(white(100, 1.0, 1), 4, &a));  // 25 averages: too few
}

TEST(Allan, EdfOfWhiteFmAgreesWithSp1065Table5) {
  // NIST SP 1065 Table 5, overlapping ADEV, white FM (N phase points):
  //   edf = [3 (N-1) / (2m) - 2 (N-2) / N] 4 m^2 / (4 m^2 + 5),
  // an approximation (stated to a few percent) of the exact value computed here.
  for (size_t N : {1025u, 10001u}) {
    for (size_t m : {1u, 2u, 8u, 64u, 300u}) {
      const double Nd = static_cast<double>(N), md = static_cast<double>(m);
      const double table =
          (3.0 * (Nd - 1.0) / (2.0 * md) - 2.0 * (Nd - 2.0) / Nd) * 4.0 * md * md / (4.0 * md * md + 5.0);
      EXPECT_NEAR(allan_edf(AllanKind::adev, 0, m, N) / table, 1.0, 0.05) << "N " << N << " m " << m;
    }
  }
  // Random-walk FM (Table 5): edf = (N-2)/m ((N-1)^2 - 3 m (N-1) + 4 m^2) / (N-3)^2.
  for (size_t m : {4u, 32u, 200u}) {
    const double Nd = 2001.0, md = static_cast<double>(m);
    const double table =
        (Nd - 2.0) / md * ((Nd - 1.0) * (Nd - 1.0) - 3.0 * md * (Nd - 1.0) + 4.0 * md * md) / ((Nd - 3.0) * (Nd - 3.0));
    EXPECT_NEAR(allan_edf(AllanKind::adev, -2, m, 2001) / table, 1.0, 0.1) << "m " << m;
  }
}

TEST(Allan, GreenhallEdfAgreesWithTheExactComputationAndTheTables) {
  // The flicker types' edf come from Greenhall and Riley's algorithm. For the
  // integer types the same code must reproduce the exact edf (computed from
  // the estimator's finite filter): its basic sum is exact where J <= 100,
  // its tables within a percent or two beyond, for m >= 4. Below, its
  // continuous model (the phase average of mdev, the random walk of the
  // rate) is not the discrete one: 10-25 % apart at m = 1 and 2.
  for (AllanKind kind : {AllanKind::adev, AllanKind::mdev}) {
    for (int alpha : {0, -2}) {
      for (size_t N : {1025u, 100001u}) {
        for (size_t m : {1u, 2u, 5u, 16u, 33u, 64u, 128u}) {
          if (3 * m > N / 4) continue;
          const double exact = allan_edf(kind, alpha, m, N), g = allan_edf_greenhall(kind, alpha, m, N);
          EXPECT_NEAR(g / exact, 1.0, m >= 4 ? 0.03 : 0.25)
              << allan_kind_name(kind) << " alpha " << alpha << " N " << N << " m " << m;
        }
      }
    }
  }
  // Flicker FM against SP 1065 Table 5's approximation, 5 N^2 / (4 m (N + 3 m)) for m >= 2
  // (Greenhall's is the more exact; the table's is stated to about 10-15 %).
  for (size_t m : {2u, 8u, 64u, 256u}) {
    const double Nd = 4097.0, md = static_cast<double>(m);
    const double table = 5.0 * Nd * Nd / (4.0 * md * (Nd + 3.0 * md));
    EXPECT_NEAR(allan_edf(AllanKind::adev, -1, m, 4097) / table, 1.0, 0.2) << "m " << m;
  }
  // Between its neighbours: flicker FM is less smooth than white FM, smoother than random walk.
  for (size_t m : {4u, 64u}) {
    const double ffm = allan_edf(AllanKind::adev, -1, m, 10001);
    EXPECT_LT(ffm, allan_edf(AllanKind::adev, 0, m, 10001)) << m;
    EXPECT_GT(ffm, allan_edf(AllanKind::adev, -2, m, 10001)) << m;
  }
}

// The exact expectation of the Allan variance of the discrete processes
// generated above: white rate of variance s^2: s^2 / m; random walk of the
// rate with steps of variance q^2: q^2 (2 m^2 + 1) / (6 m).
struct Coverage {
  size_t m;
  int covered = 0;
};

void run_coverage(bool walk, size_t n, const std::vector<size_t>& ms, int trials, uint64_t seed0) {
  AllanOptions o;
  o.cluster_sizes = ms;
  std::vector<int> covered(ms.size(), 0);
  for (int r = 0; r < trials; ++r) {
    const uint64_t seed = seed0 + static_cast<uint64_t>(r);
    const auto y = walk ? random_walk(n, 1.0, seed) : white(n, 1.0, seed);
    const auto c = allan_deviation(y, 1.0, o);
    ASSERT_TRUE(c);
    for (size_t i = 0; i < ms.size(); ++i) {
      const double m = static_cast<double>(ms[i]);
      const double truth = std::sqrt(walk ? (2.0 * m * m + 1.0) / (6.0 * m) : 1.0 / m);
      covered[i] += c->adev_lo[i] <= truth && truth <= c->adev_hi[i];
    }
  }
  // Binomial: with T trials a calibrated 68.27 % interval covers a fraction
  // with standard deviation sqrt(p (1-p) / T); 1000 trials give 1.47 %, so
  // the +-5 % band is 3.4 standard deviations wide.
  const double p = 0.6826894921370859;
  const double sd = std::sqrt(p * (1.0 - p) / trials);
  for (size_t i = 0; i < ms.size(); ++i) {
    const double frac = static_cast<double>(covered[i]) / trials;
    std::printf(
        "%s, N = %zu, m = %4zu: 68.3 %% interval covered the truth in %.1f %% of %d records (binomial sd %.1f %%)\n",
        walk ? "random walk" : "white", n, ms[i], 100.0 * frac, trials, 100.0 * sd);
    EXPECT_NEAR(frac, p, 0.05) << (walk ? "random walk" : "white") << " m = " << ms[i];
  }
}

// Flicker FM, approximated as in the exactness tests by a sum of AR(1)
// (Gauss-Markov) processes with time constants an octave apart and equal
// variances: a 1/f spectrum between about 1/(2 pi 512) and 1/(2 pi 2) per
// sample. Its exact Allan variance is the sum of each AR(1)'s:
//   avar(m) = (Var(S) - Cov(S1, S2)) / m^2, S a sum of m consecutive samples,
//   Var(S) = s^2 [m + 2 sum_{k<m} (m - k) phi^k], Cov = s^2 phi (1 - phi^m)^2 / (1 - phi)^2.
// The intervals at taus inside the band, where flicker FM is identified,
// use Greenhall's edf; they must cover at their stated rate.
TEST(AllanMonteCarlo, IntervalsCoverFlickerFmInsideItsBand) {
  constexpr size_t n = 16384;
  constexpr int kProcesses = 10;  // tau_c = 1, 2, 4 .. 512 samples
  const std::vector<size_t> ms = {8, 16, 32, 64};
  const int trials = 400;
  const auto avar_ar1 = [](double m, double phi) {
    double var_s = m;
    double pk = 1.0;
    for (int k = 1; k < static_cast<int>(m); ++k) {
      pk *= phi;
      var_s += 2.0 * (m - k) * pk;
    }
    const double cov = phi * (1.0 - std::pow(phi, m)) * (1.0 - std::pow(phi, m)) / ((1.0 - phi) * (1.0 - phi));
    return (var_s - cov) / (m * m);
  };
  AllanOptions o;
  o.cluster_sizes = ms;
  std::vector<int> covered(ms.size(), 0), flicker(ms.size(), 0);
  std::mt19937_64 rng(777);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int r = 0; r < trials; ++r) {
    std::vector<double> y(n, 0.0);
    for (int p = 0; p < kProcesses; ++p) {
      const double phi = std::exp(-1.0 / std::pow(2.0, p)), drive = std::sqrt(1.0 - phi * phi);
      double x = g(rng);  // stationary start, unit variance
      for (size_t i = 0; i < n; ++i) {
        y[i] += x;
        x = phi * x + drive * g(rng);
      }
    }
    const auto c = allan_deviation(y, 1.0, o);
    ASSERT_TRUE(c);
    for (size_t i = 0; i < ms.size(); ++i) {
      double truth = 0.0;
      for (int p = 0; p < kProcesses; ++p)
        truth += avar_ar1(static_cast<double>(ms[i]), std::exp(-1.0 / std::pow(2.0, p)));
      truth = std::sqrt(truth);
      covered[i] += c->adev_lo[i] <= truth && truth <= c->adev_hi[i];
      flicker[i] += c->alpha[i] == -1;
    }
  }
  const double p = 0.6826894921370859, sd = std::sqrt(p * (1.0 - p) / trials);
  for (size_t i = 0; i < ms.size(); ++i) {
    const double frac = static_cast<double>(covered[i]) / trials;
    std::printf(
        "flicker FM, N = %zu, m = %3zu: identified as flicker FM in %d of %d; 68.3 %% interval covered in %.1f %% "
        "(binomial sd %.1f %%)\n",
        n, ms[i], flicker[i], trials, 100.0 * frac, 100.0 * sd);
    // Lag-1 identification of ~500-2000 averages names the nearest type; the
    // neighbours (white FM, random walk) take the rest, and their edf too.
    EXPECT_GE(flicker[i], trials * 35 / 100) << "m = " << ms[i];
    EXPECT_NEAR(frac, p, 0.05 + sd) << "m = " << ms[i];
  }
}

TEST(AllanMonteCarlo, IntervalsCoverWhiteNoiseAtShortAndLongTau) {
  run_coverage(false, 1024, {1, 4, 10, 64, 128, 256}, 1000, 1000);
}

TEST(AllanMonteCarlo, IntervalsCoverRandomWalkAtShortAndLongTau) {
  run_coverage(true, 1024, {1, 4, 10, 64, 128, 256}, 1000, 50000);
}

TEST(Allan, RejectsTooShortRecordsAndBadOptions) {
  const auto c = allan_deviation(white(5, 1.0, 1), 1.0, {});
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("too short"), std::string::npos);
  EXPECT_FALSE(allan_deviation(white(100, 1.0, 1), 0.0, {}));
  AllanOptions o;
  o.cluster_sizes = {40};
  EXPECT_FALSE(allan_deviation(white(100, 1.0, 1), 1.0, o));  // beyond n / 3
  AllanKind k;
  EXPECT_TRUE(parse_allan_kind("mdev", &k));
  EXPECT_EQ(k, AllanKind::mdev);
  EXPECT_FALSE(parse_allan_kind("hdev", &k));
}

TEST(Allan, ChiSquareQuantilesAreExact) {
  // Tabulated: chi2(0.975; 10) = 20.483, chi2(0.025; 10) = 3.247, chi2(0.5; 100) = 99.334.
  EXPECT_NEAR(chi_square_quantile(0.975, 10), 20.4832, 5e-4);
  EXPECT_NEAR(chi_square_quantile(0.025, 10), 3.24697, 5e-5);
  EXPECT_NEAR(chi_square_quantile(0.5, 100), 99.3341, 5e-4);
  EXPECT_NEAR(chi_square_quantile(0.025, 1), 0.000982069, 1e-8);
}

}  // namespace
}  // namespace ratebench::estimation
