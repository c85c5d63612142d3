// Estimation throughput: the figures issue-level requirements ask for.
//   BM_FineAlignment:  one hour at 400 Hz (1.44 M samples), filter + smoother
//   BM_AllanDeviation: 10 M samples, six channels, 4 cluster sizes per octave
//   BM_AllanOtherKinds: mdev and tdev, one 10 M-sample channel
//   BM_MultiposOrientationFree: 40 positions at 100 Hz

#include <benchmark/benchmark.h>

#include <random>

#include "ratebench/core/attitude.h"
#include "ratebench/core/units.h"
#include "ratebench/drivers_sim/scenarios.h"
#include "ratebench/drivers_sim/truth.h"
#include "ratebench/estimation/allan.h"
#include "ratebench/estimation/fine_alignment.h"
#include "ratebench/estimation/multiposition.h"

namespace {

using namespace ratebench;

void BM_FineAlignment(benchmark::State& state) {
  const double lat = units::deg_to_rad(47.92);
  sim::Scenario sc(dcm_from_euler({0.003, -0.002, 1.0}), {sim::Segment::hold(3600.0)});
  sim::ImuSimulator imu(sim::Site{lat}, sc, sim::ImuErrorModel::tactical(), 400.0, 1);
  const auto s = imu.all();
  estimation::FineAlignmentOptions o;
  o.lat_rad = lat;
  for (auto _ : state) {
    auto r = estimation::fine_align(s, o);
    benchmark::DoNotOptimize(r.ok());
  }
  state.counters["samples/s"] =
      benchmark::Counter(static_cast<double>(state.iterations() * s.size()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_FineAlignment)->Unit(benchmark::kMillisecond)->Iterations(3);

// Fully overlapping Allan deviation (every start point at every tau), 10 M
// samples x 6 channels, 4 cluster sizes per octave (81 of them), with the
// per-tau noise identification and intervals; Arg = threads (1: one core).
void BM_AllanDeviation(benchmark::State& state) {
  const size_t n = 10'000'000;
  std::vector<std::vector<double>> ch(6, std::vector<double>(n));
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0.0, 1.0);
  for (auto& c : ch) {
    for (auto& v : c) v = g(rng);
  }
  estimation::AllanOptions o;
  o.threads = static_cast<int>(state.range(0));
  size_t taus = 0;
  for (auto _ : state) {
    for (const auto& c : ch) {
      auto r = estimation::allan_deviation(c, 0.0025, o);
      benchmark::DoNotOptimize(r.ok());
      taus = r->m.size();
    }
  }
  state.counters["taus"] = static_cast<double>(taus);
  state.counters["samples/s"] =
      benchmark::Counter(static_cast<double>(state.iterations() * n * 6), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_AllanDeviation)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();

// The modified and total deviations on one 10 M-sample channel, one core.
void BM_AllanOtherKinds(benchmark::State& state) {
  const size_t n = 10'000'000;
  std::vector<double> c(n);
  std::mt19937_64 rng(2);
  std::normal_distribution<double> g(0.0, 1.0);
  for (auto& v : c) v = g(rng);
  estimation::AllanOptions o;
  o.threads = 1;
  o.kind = state.range(0) == 0 ? estimation::AllanKind::mdev : estimation::AllanKind::tdev;
  for (auto _ : state) {
    auto r = estimation::allan_deviation(c, 0.0025, o);
    benchmark::DoNotOptimize(r.ok());
  }
}
BENCHMARK(BM_AllanOtherKinds)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1);

void BM_MultiposOrientationFree(benchmark::State& state) {
  const sim::Scenario sc = sim::tumble(40, 8.0, 3.0, 3, false);
  const double lat = units::deg_to_rad(45.0);
  sim::ImuSimulator imu(sim::Site{lat}, sc, sim::ImuErrorModel::tactical(), 100.0, 9);
  const auto s = imu.all();
  estimation::MultiposOptions o;
  o.lat_rad = lat;
  for (auto _ : state) {
    auto r = estimation::multipos_orientation_free(s, o);
    benchmark::DoNotOptimize(r.ok());
  }
}
BENCHMARK(BM_MultiposOrientationFree)->Unit(benchmark::kMillisecond);

}  // namespace
