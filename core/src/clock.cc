#include "ratebench/core/clock.h"

#include <cassert>
#include <cstdio>
#include <ctime>
#include <thread>

namespace ratebench {

int64_t MonotonicClock::now_ns() const {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void MonotonicClock::sleep_until_ns(int64_t t_ns) {
  const int64_t dt = t_ns - now_ns();
  if (dt > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(dt));
}

ScaledClock::ScaledClock(double speed) : wall_start_(std::chrono::steady_clock::now()), speed_(speed) {
  assert(speed > 0.0);
}

ScaledClock::ScaledClock(double speed, int64_t origin_monotonic_ns)
    : wall_start_(std::chrono::steady_clock::time_point(std::chrono::nanoseconds(origin_monotonic_ns))), speed_(speed) {
  assert(speed > 0.0);
}

int64_t ScaledClock::origin_monotonic_ns() const {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(wall_start_.time_since_epoch()).count();
}

int64_t ScaledClock::now_ns() const {
  const auto wall = std::chrono::steady_clock::now() - wall_start_;
  const double wall_ns = static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(wall).count());
  return static_cast<int64_t>(wall_ns * speed_);
}

void ScaledClock::sleep_until_ns(int64_t t_ns) {
  // Sleep towards the target in wall time; loop because the OS may wake early.
  for (int64_t dt = t_ns - now_ns(); dt > 0; dt = t_ns - now_ns()) {
    std::this_thread::sleep_for(std::chrono::nanoseconds(static_cast<int64_t>(static_cast<double>(dt) / speed_) + 1));
  }
}

void ManualClock::sleep_until_ns(int64_t t_ns) {
  int64_t now = now_ns_.load();
  while (now < t_ns && !now_ns_.compare_exchange_weak(now, t_ns)) {
  }
}

std::string iso8601_utc(std::chrono::system_clock::time_point t, bool milliseconds) {
  const std::time_t s = std::chrono::system_clock::to_time_t(t);
  std::tm tm{};
  gmtime_r(&s, &tm);
  char buf[40];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  if (!milliseconds) return std::string(buf) + "Z";
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(t.time_since_epoch()).count() % 1000;
  char out[48];
  std::snprintf(out, sizeof out, "%s.%03dZ", buf, static_cast<int>(ms));
  return out;
}

}  // namespace ratebench
