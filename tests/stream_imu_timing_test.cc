// The IMU stream's sample times on a link that delivers late, in bursts and
// with bytes lost (a loaded host: a pty's buffer overflows while the reader
// is held up), and on a unit that is power-cycled unannounced: the times
// never go back, and a frame keeps its slot when the counter says so.
#include <gtest/gtest.h>

#include <deque>
#include <random>

#include "ratebench/core/clock.h"
#include "ratebench/drivers/imu_frames.h"
#include "ratebench/drivers/stream_instruments.h"

namespace ratebench::drivers {
namespace {

// A link that holds what the unit sent, up to `capacity` bytes (the rest is
// lost, as a full pty or socket buffer loses it), and hands it over in
// pieces of random size.
class BufferedLink final : public ByteStream {
 public:
  BufferedLink(size_t capacity, std::mt19937_64& rng) : capacity_(capacity), rng_(rng) {}
  Result<size_t> read(std::span<uint8_t> out, int) override {
    std::uniform_int_distribution<size_t> piece(1, 3 * kKvhFrameBytes);
    const size_t n = std::min({out.size(), held_.size(), piece(rng_) * 40});
    for (size_t i = 0; i < n; ++i) {
      out[i] = held_.front();
      held_.pop_front();
    }
    return n;
  }
  Status write(std::span<const uint8_t>) override { return Status::success(); }
  void flush_input() override { held_.clear(); }
  const std::string& name() const override { return name_; }
  // The unit's side: a frame into the buffer, or lost if it is full.
  bool send(const std::array<uint8_t, kKvhFrameBytes>& f) {
    if (held_.size() + f.size() > capacity_) return false;
    held_.insert(held_.end(), f.begin(), f.end());
    return true;
  }

 private:
  size_t capacity_;
  std::mt19937_64& rng_;
  std::deque<uint8_t> held_;
  std::string name_ = "test link";
};

struct Trace {
  int lost = 0, stalls = 0, power_cycles = 0;
};

// `seconds` of a 1 kHz unit read by a reader that polls every 1-5 ms of
// bench time and is held up now and then (0.2-3 s of bench time, a quarter
// as much wall time or the same: speed 4 or 1); the unit's counter restarts
// at each unannounced power cycle, after an off time of 0.5-2 s.
// `fast`: the unit's clock runs this much faster than the bench's (a
// crystal's ppm over a long record; or a paced bench clock that slowed).
Trace run(uint64_t seed, double seconds, double speed, size_t capacity, bool power_cycles, double fast = 0.0) {
  std::mt19937_64 rng(seed);
  ManualClock bench, wall;
  auto owned = std::make_unique<BufferedLink>(capacity, rng);
  BufferedLink* link = owned.get();
  StreamImuConfig c;
  c.rate_hz = 1000.0;
  c.stale_s = 1e9;  // silences are this test's subject, not a fault
  StreamImu imu(std::move(owned), c, bench, &wall);
  const auto dt_ns = static_cast<int64_t>(1e6 / (1.0 + fast));  // the unit's frame period in bench time
  int64_t next_frame_ns = 0, off_until_ns = -1;
  uint32_t counter = 0;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Trace tr;
  double last_t = -1e300;
  std::vector<ImuSample> out;
  while (bench.now_ns() < static_cast<int64_t>(seconds * 1e9)) {
    // The reader waits (or is held up); the unit sends meanwhile.
    double wait_s = 0.001 + 0.004 * u(rng);
    if (u(rng) < 0.01) {
      wait_s = 0.2 + 2.8 * u(rng);
      ++tr.stalls;
    }
    const int64_t until_ns = bench.now_ns() + static_cast<int64_t>(wait_s * 1e9);
    for (; next_frame_ns <= until_ns; next_frame_ns += dt_ns) {
      if (next_frame_ns < off_until_ns) continue;
      if (power_cycles && u(rng) < 2e-5) {  // off now, on again after 0.5-2 s, counter from 0
        off_until_ns = next_frame_ns + static_cast<int64_t>((0.5 + 1.5 * u(rng)) * 1e9);
        counter = 0;
        ++tr.power_cycles;
        continue;
      }
      ImuSample s;
      s.counter = counter++;
      s.f_b_mps2 = Eigen::Vector3d(0.0, 0.0, -9.8);
      if (!link->send(encode_kvh(s))) ++tr.lost;
    }
    bench.advance_ns(until_ns - bench.now_ns());
    wall.advance_ns(static_cast<int64_t>(wait_s / speed * 1e9));
    out.clear();
    auto n = imu.poll(out, 4096);
    EXPECT_TRUE(n) << n.error().message;
    if (!n) break;
    for (const ImuSample& s : out) {
      EXPECT_GT(s.t_s, last_t) << "seed " << seed << ": the time went back by " << last_t - s.t_s << " s at bench "
                               << bench.now_s() << " s";
      if (s.t_s <= last_t) return tr;
      // On the bench's clock, a stamp is never ahead by more than the half second the driver allows.
      if (fast == 0.0) {
        EXPECT_LT(s.t_s, bench.now_s() + 0.5) << "seed " << seed;
      }
      last_t = s.t_s;
    }
  }
  return tr;
}

TEST(StreamImuTiming, TimesNeverGoBackWhenTheLinkIsLateBurstyOrLosesBytes) {
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    // 16 kB: a reader held up for more than 0.45 s loses frames.
    const Trace tr = run(seed, 120.0, seed % 2 ? 4.0 : 1.0, 16 * 1024, false);
    EXPECT_GT(tr.stalls, 0) << seed;
    EXPECT_GT(tr.lost, 0) << seed;
    if (HasFailure()) return;
  }
}

TEST(StreamImuTiming, TimesNeverGoBackAcrossAnUnannouncedPowerCycle) {
  int cycles = 0;
  for (uint64_t seed = 101; seed <= 120; ++seed) {
    const Trace tr = run(seed, 120.0, seed % 2 ? 4.0 : 1.0, 16 * 1024, true);
    cycles += tr.power_cycles;
    if (HasFailure()) return;
  }
  EXPECT_GT(cycles, 20);
}

// A unit whose clock runs 1 % fast (its stamps, by its counter, run ahead
// of the bench clock by 1.2 s over 120 s), without and with the rest.
TEST(StreamImuTiming, TimesNeverGoBackWhenTheUnitsClockRunsFast) {
  for (uint64_t seed = 201; seed <= 210; ++seed) {
    run(seed, 120.0, 1.0, 1 << 30, false, 0.01);
    run(seed, 120.0, 4.0, 16 * 1024, true, 0.01);
    if (HasFailure()) return;
  }
}

}  // namespace
}  // namespace ratebench::drivers
