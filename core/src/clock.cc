#include "ratebench/core/clock.h"

#include <algorithm>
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

namespace {
int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
}  // namespace

ScaledClock::ScaledClock(double speed) : ScaledClock(speed, steady_ns()) {}

ScaledClock::ScaledClock(double speed, int64_t origin_monotonic_ns)
    : max_speed_(speed), fixed_{origin_monotonic_ns, 0, speed} {
  assert(speed > 0.0);
}

ScaledClock::ScaledClock(double speed, Pacing pacing)
    : max_speed_(speed), paced_(true), pacing_(pacing), fixed_{steady_ns(), 0, speed} {
  assert(speed > 0.0 && pacing.min_speed > 0.0 && pacing.lag_limit_s > 0.0);
  pacing_.min_speed = std::min(pacing_.min_speed, speed);
  seg_ = fixed_;
  lowest_speed_ = speed;
}

int64_t ScaledClock::origin_monotonic_ns() const { return fixed_.wall0_ns; }

ScaledClock::Segment ScaledClock::segment() const {
  if (!paced_) return fixed_;
  std::lock_guard<std::mutex> lock(mu_);
  return seg_;
}

int64_t ScaledClock::sim_at(const Segment& g, int64_t wall_ns) const {
  return g.sim0_ns + static_cast<int64_t>(static_cast<double>(wall_ns - g.wall0_ns) * g.speed);
}

int64_t ScaledClock::now_ns() const {
  if (!paced_) return sim_at(fixed_, steady_ns());
  // Read the wall under the lock: a segment change cannot fall between the
  // two, so time never goes back.
  std::lock_guard<std::mutex> lock(mu_);
  return sim_at(seg_, steady_ns());
}

double ScaledClock::speed() const { return segment().speed; }

int ScaledClock::slowdowns() const {
  std::lock_guard<std::mutex> lock(mu_);
  return slowdowns_;
}

double ScaledClock::lowest_speed() const {
  if (!paced_) return max_speed_;
  std::lock_guard<std::mutex> lock(mu_);
  return lowest_speed_;
}

// Multiplicative decrease on a late thread, slow increase after a quiet
// spell: the speed settles where the machine keeps every thread on time.
void ScaledClock::witness(int64_t late_ns) {
  constexpr int64_t kStepWall_ns = 20'000'000;    // at most one change per 20 ms
  constexpr int64_t kQuietWall_ns = 200'000'000;  // on time this long before speeding up
  const int64_t limit_ns = static_cast<int64_t>(pacing_.lag_limit_s * 1e9);
  std::lock_guard<std::mutex> lock(mu_);
  const int64_t wall = steady_ns();
  double next = seg_.speed;
  if (late_ns > limit_ns) {
    last_late_wall_ns_ = wall;
    if (wall - last_change_wall_ns_ < kStepWall_ns) return;
    next = std::max(pacing_.min_speed, seg_.speed * 0.7);
    if (next < seg_.speed) ++slowdowns_;
  } else {
    if (seg_.speed >= max_speed_ || wall - last_late_wall_ns_ < kQuietWall_ns ||
        wall - last_change_wall_ns_ < kStepWall_ns)
      return;
    next = std::min(max_speed_, seg_.speed * 1.05);
  }
  if (next == seg_.speed) return;
  seg_ = Segment{wall, sim_at(seg_, wall), next};
  last_change_wall_ns_ = wall;
  lowest_speed_ = std::min(lowest_speed_, next);
}

void ScaledClock::report_lag() {
  if (paced_) witness(static_cast<int64_t>(pacing_.lag_limit_s * 1e9) + 1);
}

void ScaledClock::sleep_until_ns(int64_t t_ns) {
  // This thread's last wake on a paced clock: a target after it is the
  // thread's own schedule, so being past it is lag (an old deadline is not).
  thread_local const ScaledClock* woke_on = nullptr;
  thread_local int64_t woke_ns = 0;
  if (woke_on != this) woke_on = this, woke_ns = now_ns();
  int64_t now = now_ns();
  const bool own_schedule = paced_ && t_ns > woke_ns;
  if (own_schedule && now > t_ns) witness(now - t_ns);
  bool slept = false;
  // Sleep towards the target in wall time; loop because the OS may wake
  // early and a paced clock may change speed (short steps keep up with it).
  for (int64_t dt = t_ns - now; dt > 0; dt = t_ns - (now = now_ns())) {
    double wall_ns = static_cast<double>(dt) / speed();
    if (paced_) wall_ns = std::min(wall_ns, 2e6);
    std::this_thread::sleep_for(std::chrono::nanoseconds(static_cast<int64_t>(wall_ns) + 1));
    slept = true;
  }
  if (own_schedule && slept) witness(now - t_ns);
  woke_ns = now;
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
