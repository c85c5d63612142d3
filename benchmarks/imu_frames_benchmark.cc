// IMU frame decoding throughput (MB/s of wire bytes), with 1 % garbage mixed in.

#include <benchmark/benchmark.h>

#include <random>

#include "ratebench/drivers/imu_frames.h"

namespace {

using namespace ratebench;

template <typename Decoder, typename Encode>
void decode_bench(benchmark::State& state, Encode encode) {
  std::vector<uint8_t> bytes;
  std::mt19937_64 rng(1);
  for (uint32_t i = 0; i < 100000; ++i) {
    ImuSample s;
    s.omega_b_radps = Eigen::Vector3d(1e-4, -2e-4, 3e-4 * static_cast<double>(i % 7));
    s.f_b_mps2 = Eigen::Vector3d(0.01, -0.02, -9.81);
    s.counter = i;
    const auto f = encode(s);
    bytes.insert(bytes.end(), f.begin(), f.end());
    if (i % 100 == 0) bytes.push_back(static_cast<uint8_t>(rng()));
  }
  std::vector<ImuSample> out;
  out.reserve(200000);
  for (auto _ : state) {
    Decoder d;
    out.clear();
    for (size_t pos = 0; pos < bytes.size(); pos += 4096)
      d.feed({bytes.data() + pos, std::min<size_t>(4096, bytes.size() - pos)}, out);
    benchmark::DoNotOptimize(out.size());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * bytes.size()));
}

void BM_DecodeKvh(benchmark::State& state) {
  decode_bench<drivers::KvhDecoder>(state, [](const ImuSample& s) { return drivers::encode_kvh(s); });
}
BENCHMARK(BM_DecodeKvh)->Unit(benchmark::kMillisecond);

void BM_DecodeStim(benchmark::State& state) {
  decode_bench<drivers::StimDecoder>(state, [](const ImuSample& s) { return drivers::encode_stim(s); });
}
BENCHMARK(BM_DecodeStim)->Unit(benchmark::kMillisecond);

}  // namespace
