#pragma once
// The bench's clock. Everything that waits (drivers polling a table, the
// runner settling, the simulated lab producing samples) takes its time from a
// Clock, never from a bare sleep, so that a simulated bench can run faster
// than the wall clock and a unit test can run as fast as the CPU allows.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>

namespace ratebench {

class Clock {
 public:
  virtual ~Clock() = default;
  // Bench time in nanoseconds; monotonic, arbitrary origin.
  virtual int64_t now_ns() const = 0;
  // Blocks until now_ns() >= t_ns (returns at once if already past).
  virtual void sleep_until_ns(int64_t t_ns) = 0;

  void sleep_for_ns(int64_t dt_ns) { sleep_until_ns(now_ns() + dt_ns); }
  void sleep_for_s(double dt_s) { sleep_for_ns(static_cast<int64_t>(dt_s * 1e9)); }
  double now_s() const { return static_cast<double>(now_ns()) * 1e-9; }
};

// UTC as ISO 8601 ("2026-12-17T13:47:48Z"; with `milliseconds`,
// "2026-12-17T13:47:48.123Z"): the one format of every stored and printed time.
std::string iso8601_utc(std::chrono::system_clock::time_point t, bool milliseconds = false);

// Real benches: the OS monotonic clock.
class MonotonicClock final : public Clock {
 public:
  int64_t now_ns() const override;
  void sleep_until_ns(int64_t t_ns) override;
};

// Simulated benches: simulated time runs `speed` times faster than the wall
// clock, starting at 0 when the clock is made. A sleep of one simulated second
// takes 1/speed wall seconds. Another process on the same machine builds the
// same clock from its speed and origin (CLOCK_MONOTONIC is system-wide):
// that is how drivers in `ratebench run` share the simulated lab's time.
class ScaledClock final : public Clock {
 public:
  explicit ScaledClock(double speed);
  ScaledClock(double speed, int64_t origin_monotonic_ns);
  int64_t now_ns() const override;
  void sleep_until_ns(int64_t t_ns) override;
  double speed() const { return speed_; }
  int64_t origin_monotonic_ns() const;

 private:
  std::chrono::steady_clock::time_point wall_start_;
  double speed_;
};

// Unit tests: time moves only when someone sleeps or calls advance(), so a
// test of an hour of bench time takes no wall time at all.
class ManualClock final : public Clock {
 public:
  explicit ManualClock(int64_t start_ns = 0) : now_ns_(start_ns) {}
  int64_t now_ns() const override { return now_ns_.load(); }
  void sleep_until_ns(int64_t t_ns) override;
  void advance_ns(int64_t dt_ns) { now_ns_ += dt_ns; }

 private:
  std::atomic<int64_t> now_ns_;
};

}  // namespace ratebench
