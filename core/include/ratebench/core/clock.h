#pragma once
// The bench's clock. Everything that waits (drivers polling a table, the
// runner settling, the simulated lab producing samples) takes its time from a
// Clock, never from a bare sleep, so that a simulated bench can run faster
// than the wall clock and a unit test can run as fast as the CPU allows.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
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
//
// Paced (one process's simulated lab and the controller driving it): `speed`
// is the most, and the clock slows down when the machine cannot keep up,
// so that load changes how long a run takes and never what it measures. At
// 100x a millisecond of scheduling delay is 0.1 s of bench time, enough to
// starve a level's settle check or a table's host watchdog. Every sleeper
// is a witness: a thread that wakes, or asks to sleep until, more than
// `lag_limit_s` of bench time after its target is behind; the clock then
// drops its speed by a factor (never below `min_speed`) and creeps back up
// while every thread is on time. Only a process-local clock can do this:
// a paced clock's origin means nothing to another process.
class ScaledClock final : public Clock {
 public:
  struct Pacing {
    double min_speed = 1.0;
    double lag_limit_s = 0.05;
  };
  explicit ScaledClock(double speed);
  ScaledClock(double speed, int64_t origin_monotonic_ns);
  ScaledClock(double speed, Pacing pacing);
  int64_t now_ns() const override;
  void sleep_until_ns(int64_t t_ns) override;
  // The speed now (a paced clock's changes; otherwise the constructor's).
  double speed() const;
  double max_speed() const { return max_speed_; }
  bool paced() const { return paced_; }
  // A producer whose consumer is behind (a full link): lag, as a late sleeper.
  void report_lag();
  // Times a paced clock slowed down, and its lowest speed so far.
  int slowdowns() const;
  double lowest_speed() const;
  int64_t origin_monotonic_ns() const;

 private:
  struct Segment {  // bench time = sim0 + (wall - wall0) * speed
    int64_t wall0_ns = 0;
    int64_t sim0_ns = 0;
    double speed = 1.0;
  };
  Segment segment() const;
  int64_t sim_at(const Segment& g, int64_t wall_ns) const;
  void witness(int64_t late_ns);

  double max_speed_;
  bool paced_ = false;
  Pacing pacing_;
  Segment fixed_;          // the unpaced clock's one segment (immutable)
  mutable std::mutex mu_;  // a paced clock's segment and counters
  Segment seg_;
  int64_t last_change_wall_ns_ = 0;
  int64_t last_late_wall_ns_ = 0;
  int slowdowns_ = 0;
  double lowest_speed_ = 0.0;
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
