#include "ratebench/drivers_sim/table_kinematics.h"

#include <algorithm>
#include <cmath>

namespace ratebench::sim {

namespace {
constexpr double kHomeRate_degps = 10.0, kHomeAccel_degps2 = 20.0;
}

TableKinematics::TableKinematics(Clock& clock, int axes)
    : clock_(clock),
      axes_(static_cast<size_t>(axes)),
      last_ns_(clock.now_ns()),
      watchdog_fed_ns_(last_ns_),
      hist_t_(kHistorySteps),
      hist_pos_(kHistorySteps * static_cast<size_t>(axes)),
      before_(static_cast<size_t>(axes)) {
  remember(last_ns_);
}

void TableKinematics::remember(int64_t t_ns, const std::vector<double>& pos) {
  const size_t n = axes_.size();
  const size_t at = (hist_head_ + hist_size_) % kHistorySteps;
  hist_t_[at] = t_ns;
  for (size_t k = 0; k < n; ++k) hist_pos_[at * n + k] = pos.empty() ? axes_[k].pos : pos[k];
  if (hist_size_ < kHistorySteps) {
    ++hist_size_;
  } else {
    hist_head_ = (hist_head_ + 1) % kHistorySteps;
  }
}

void TableKinematics::step(Axis& a, double dt) {
  double v_des = 0.0;
  if (a.stopping || a.mode == AxisMode::kIdle) {
    v_des = 0.0;
  } else if (a.mode == AxisMode::kRate) {
    v_des = a.rate_cmd;
  } else {  // position or homing: a trapezoid towards the target
    const double err = a.target - a.pos;
    v_des = std::copysign(std::min(a.vmax, std::sqrt(2.0 * a.accel * std::abs(err))), err);
  }
  a.rate += std::clamp(v_des - a.rate, -a.accel * dt, a.accel * dt);
  a.pos += a.rate * dt;
  if ((a.mode == AxisMode::kPosition || a.mode == AxisMode::kHoming) && std::abs(a.target - a.pos) < 1e-4 &&
      std::abs(a.rate) < a.accel * 2e-3) {
    a.pos = a.target;
    a.rate = 0.0;
    if (a.mode == AxisMode::kHoming) a.homed = true;
    a.mode = AxisMode::kIdle;
  }
  if (a.stopping && a.rate == 0.0) a.stopping = false;
}

void TableKinematics::advance() {
  const int64_t now = clock_.now_ns();
  while (last_ns_ < now) {
    const int64_t dt_ns = std::min<int64_t>(now - last_ns_, 1'000'000);
    // A hold leaves one entry at each end: the one before the first move is
    // written when motion starts, so interpolation across the hold is exact.
    if (held_) {
      for (size_t k = 0; k < axes_.size(); ++k) before_[k] = axes_[k].pos;
    }
    bool moved = false;
    for (auto& a : axes_) {
      const double was = a.pos;
      step(a, static_cast<double>(dt_ns) * 1e-9);
      moved = moved || a.pos != was;
    }
    if (moved && held_) remember(last_ns_, before_);
    last_ns_ += dt_ns;
    if (moved) remember(last_ns_);
    held_ = !moved;
    if (watchdog_timeout_ms_ > 0 &&
        static_cast<double>(last_ns_ - watchdog_fed_ns_) > watchdog_timeout_ms_ * 1e6 * watchdog_speed_) {
      for (auto& a : axes_) {
        if (a.mode != AxisMode::kIdle || a.rate != 0.0) {
          a.mode = AxisMode::kIdle, a.stopping = true;  // the host went quiet: stop
          watchdog_tripped_ = true;
        }
      }
    }
  }
}

bool TableKinematics::move_absolute(int axis, double position, double rate, double accel) {
  std::lock_guard<std::mutex> l(mu_);
  advance();
  Axis& a = axes_[static_cast<size_t>(axis)];
  if (blocked(a)) return false;
  watchdog_tripped_ = false;
  a.target = position, a.vmax = std::abs(rate), a.accel = std::max(1e-6, accel);
  a.mode = AxisMode::kPosition, a.stopping = false;
  return true;
}

bool TableKinematics::move_relative(int axis, double delta, double rate, double accel) {
  double from = 0.0;
  {
    std::lock_guard<std::mutex> l(mu_);
    advance();
    from = axes_[static_cast<size_t>(axis)].pos;
  }
  return move_absolute(axis, from + delta, rate, accel);
}

bool TableKinematics::constant_rate(int axis, double rate, double accel) {
  std::lock_guard<std::mutex> l(mu_);
  advance();
  Axis& a = axes_[static_cast<size_t>(axis)];
  if (blocked(a)) return false;
  watchdog_tripped_ = false;
  a.rate_cmd = rate, a.accel = std::max(1e-6, accel);
  a.mode = AxisMode::kRate, a.stopping = false;
  return true;
}

bool TableKinematics::home(int axis) {
  std::lock_guard<std::mutex> l(mu_);
  advance();
  Axis& a = axes_[static_cast<size_t>(axis)];
  if (blocked(a)) return false;
  watchdog_tripped_ = false;
  a.target = 0.0, a.vmax = kHomeRate_degps, a.accel = kHomeAccel_degps2;
  a.mode = AxisMode::kHoming, a.stopping = false;
  return true;
}

void TableKinematics::stop(int axis) {
  std::lock_guard<std::mutex> l(mu_);
  advance();
  Axis& a = axes_[static_cast<size_t>(axis)];
  a.mode = AxisMode::kIdle, a.stopping = true;
}

void TableKinematics::reset_fault(int axis) {
  std::lock_guard<std::mutex> l(mu_);
  axes_[static_cast<size_t>(axis)].fault = 0;
}

void TableKinematics::feed_watchdog() {
  std::lock_guard<std::mutex> l(mu_);
  advance();
  watchdog_fed_ns_ = last_ns_;
}

void TableKinematics::set_watchdog_timeout_ms(int ms) {
  std::lock_guard<std::mutex> l(mu_);
  advance();
  watchdog_timeout_ms_ = ms;
  watchdog_fed_ns_ = last_ns_;
  watchdog_tripped_ = false;  // armed anew: the host is back
}

void TableKinematics::set_interlock_open(bool open) {
  std::lock_guard<std::mutex> l(mu_);
  advance();
  interlock_open_ = open;
  if (open) {
    for (auto& a : axes_) a.mode = AxisMode::kIdle, a.stopping = true;  // an open door stops the table
  }
}

void TableKinematics::trip_watchdog() {
  std::lock_guard<std::mutex> l(mu_);
  advance();
  for (auto& a : axes_) a.mode = AxisMode::kIdle, a.stopping = true;
  watchdog_tripped_ = true;
}

void TableKinematics::set_estop(bool pressed) {
  std::lock_guard<std::mutex> l(mu_);
  advance();
  estop_ = pressed;
  if (pressed) {
    for (auto& a : axes_) a.mode = AxisMode::kIdle, a.stopping = true;  // e-stop: every axis to rest
  }
}

void TableKinematics::set_fault(uint16_t code) {
  std::lock_guard<std::mutex> l(mu_);
  advance();
  for (auto& a : axes_) a.fault = code, a.mode = AxisMode::kIdle, a.stopping = true;
}

double TableKinematics::positions_deg(std::vector<double>& out) {
  std::lock_guard<std::mutex> l(mu_);
  advance();
  out.resize(axes_.size());
  for (size_t k = 0; k < axes_.size(); ++k) out[k] = axes_[k].pos;
  return static_cast<double>(last_ns_) * 1e-9;
}

void TableKinematics::positions_at(const std::vector<double>& times_s, std::vector<double>& out) {
  std::lock_guard<std::mutex> l(mu_);
  advance();
  const size_t n = axes_.size();
  out.resize(times_s.size() * n);
  const auto entry_t = [this](size_t i) { return hist_t_[(hist_head_ + i) % kHistorySteps]; };
  const auto entry = [this, n](size_t i, size_t k) { return hist_pos_[((hist_head_ + i) % kHistorySteps) * n + k]; };
  for (size_t j = 0; j < times_s.size(); ++j) {
    const auto t = static_cast<int64_t>(std::llround(times_s[j] * 1e9));
    double* o = &out[j * n];
    if (hist_size_ == 0 || t >= entry_t(hist_size_ - 1)) {  // since the last motion: where the axes are now
      for (size_t k = 0; k < n; ++k) o[k] = axes_[k].pos;
      continue;
    }
    if (t <= entry_t(0)) {  // older than the history: its oldest entry
      for (size_t k = 0; k < n; ++k) o[k] = entry(0, k);
      continue;
    }
    size_t lo = 0, hi = hist_size_ - 1;  // entry_t(lo) < t <= entry_t(hi)
    while (hi - lo > 1) {
      const size_t mid = (lo + hi) / 2;
      (entry_t(mid) < t ? lo : hi) = mid;
    }
    const double w = static_cast<double>(t - entry_t(lo)) / static_cast<double>(entry_t(hi) - entry_t(lo));
    for (size_t k = 0; k < n; ++k) o[k] = entry(lo, k) + w * (entry(hi, k) - entry(lo, k));
  }
}

TableAxisState TableKinematics::state(int axis) {
  std::lock_guard<std::mutex> l(mu_);
  advance();
  const Axis& a = axes_[static_cast<size_t>(axis)];
  TableAxisState s;
  s.t_s = static_cast<double>(last_ns_) * 1e-9;
  s.position_deg = a.pos;
  s.rate_degps = a.rate;
  s.mode = a.mode;
  s.flags.in_position = a.mode == AxisMode::kIdle && a.rate == 0.0 && !a.stopping;
  s.flags.at_rate = a.mode == AxisMode::kRate && std::abs(a.rate - a.rate_cmd) < 1e-6;
  s.flags.moving = a.rate != 0.0;
  s.flags.homed = a.homed;
  s.flags.fault = a.fault != 0;
  s.flags.interlock_open = interlock_open_;
  s.flags.estop = estop_;
  s.flags.watchdog_tripped = watchdog_tripped_;
  return s;
}

uint16_t TableKinematics::fault_code(int axis) {
  std::lock_guard<std::mutex> l(mu_);
  return axes_[static_cast<size_t>(axis)].fault;
}

bool TableKinematics::interlock_open() {
  std::lock_guard<std::mutex> l(mu_);
  return interlock_open_;
}

}  // namespace ratebench::sim
