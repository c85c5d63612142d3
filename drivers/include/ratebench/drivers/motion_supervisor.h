#pragma once
// The one owner of "the table may be moving". Every process that commands
// motion (`ratebench run`, `table move|home|rate`) talks to the table through
// a MotionSupervisor, which sits in front of either table driver and:
//  - holds the bench lock, so a second process may look at the table but not
//    command it (`table stop` is always allowed: it takes no lock);
//  - checks every command once, for every protocol, against the bench's
//    limits (refused, never clipped), with finite and bounded values, and
//    reads interlock, e-stop, fault and watchdog before it sends motion;
//  - sends relative moves as absolute ones, so a command repeated after a
//    lost reply cannot move twice;
//  - arms the controller's host-loss watchdog and feeds it from its own
//    thread, so that no blocking call on the control thread (a slow store, an
//    estimate) starves it; if the process dies the controller stops the table;
//  - when a stop is requested (a signal), stops every axis from that thread
//    at once, whatever the control thread is doing;
//  - stops every axis on every exit: stop_all() (bounded in time, retried,
//    its own failure reported) and its destructor.
// Every call to the table goes through one mutex.
//
// Times: limits and stop timeouts are bench time (the Clock); the watchdog
// guards against a host that hangs, which happens in wall time, so it is fed
// on the wall clock (the simulated controller scales its timeout likewise).

#include <atomic>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "ratebench/core/clock.h"
#include "ratebench/drivers/instruments.h"

namespace ratebench::drivers {

struct SupervisorOptions {
  std::vector<AxisLimits> limits;  // one per axis, from the bench file
  // The controller's host-loss timeout, armed before the first motion; 0:
  // the table has no host-loss stop (then constant rate and moves on a
  // slip-ring axis need allow_unguarded_motion).
  double watchdog_s = 2.0;
  bool allow_unguarded_motion = false;
  // The bench file says simulated (and so a faster clock): honoured only when
  // the table identifies as ratebench's simulated lab.
  bool expect_simulated = false;
  double stop_timeout_s = 60.0;  // bench seconds for every axis to reach rest after a stop
  int stop_attempts = 3;         // stop commands per axis before the stop is reported failed
  // Polled by the supervisor's thread every few milliseconds: a signal-safe flag.
  std::function<bool()> stop_requested;
  std::function<std::string()> stop_reason;  // "SIGTERM", for messages
  // The bench lock, taken before the table was connected; held as long as
  // the supervisor lives. Null: no lock (unit tests).
  std::shared_ptr<class BenchLock> lock;
};

// The bench lock: one process commands a table. A file lock (released by
// the kernel when the process dies, however it dies) in $RATEBENCH_LOCK_DIR
// (default /tmp), named after the table's endpoint, holding who holds it.
// It is taken before the table is connected: a serial line has room for one
// master only.
class BenchLock {
 public:
  static Result<std::shared_ptr<BenchLock>> acquire(const std::string& name, const std::string& holder);
  // Who holds it ("ratebench run p.yaml (pid 42, since ...)"); empty when free.
  static std::string holder(const std::string& name);
  ~BenchLock();
  BenchLock(const BenchLock&) = delete;
  BenchLock& operator=(const BenchLock&) = delete;

 private:
  explicit BenchLock(int fd) : fd_(fd) {}
  int fd_;
};

// Whether an identity is the simulated lab's (its models start "RB-SIM").
bool identifies_as_simulated(const Identity& id);

// An interlock, e-stop, controller fault or tripped watchdog on an axis, as
// a motion fault (Error::motion); success when none is set.
Status check_axis_flags(int axis, const TableAxisState& s);

class MotionSupervisor final : public RateTable {
 public:
  // Takes the table; checks the limits against its axes and takes the lock.
  static Result<std::unique_ptr<MotionSupervisor>> create(std::unique_ptr<RateTable> table, Clock& clock,
                                                          SupervisorOptions options);
  ~MotionSupervisor() override;
  MotionSupervisor(const MotionSupervisor&) = delete;
  MotionSupervisor& operator=(const MotionSupervisor&) = delete;

  Result<Identity> identify() override;
  int axes() const override { return axes_; }
  Result<TableAxisState> state(int axis) override;
  Status home(int axis) override;
  Status move_absolute(int axis, double position_deg, double rate_degps, double accel_degps2) override;
  Status move_relative(int axis, double delta_deg, double rate_degps, double accel_degps2) override;
  Status constant_rate(int axis, double rate_degps, double accel_degps2) override;
  Status stop(int axis) override;
  // The watchdog is fed by the supervisor's thread; this reports its health
  // (a failed feed is a fault) without touching the wire.
  Status keep_alive() override;
  Status arm_watchdog(double timeout_s) override;
  std::string endpoint() const override { return endpoint_; }

  // Stops every axis (each stop retried up to stop_attempts) and waits,
  // bounded by stop_timeout_s of bench time, until every axis is at rest.
  Status stop_all();
  // Interlock, e-stop, fault and watchdog of every axis (Error::motion).
  Status watch();
  // After an operator acknowledged a motion fault: the watchdog is armed
  // anew, which clears its trip (an interlock or e-stop clears at the table).
  Status acknowledge();
  bool may_be_moving() const { return may_move_.load(); }
  bool guarded() const { return o_.watchdog_s > 0.0; }

  // For a terminate handler: a stop to every axis of every live supervisor,
  // without waiting for rest. Never throws.
  static void emergency_stop_all() noexcept;

 private:
  MotionSupervisor(std::unique_ptr<RateTable> table, Clock& clock, SupervisorOptions o);
  // rate_accel: the motion's rate and acceleration to check against the
  // limits; none for a home, whose profile is the controller's.
  Status before_motion(int axis, std::optional<std::pair<double, double>> rate_accel);
  Status send_stops();
  void feeder();

  std::unique_ptr<RateTable> table_;
  Clock& clock_;
  SupervisorOptions o_;
  int axes_ = 0;
  std::string endpoint_;
  std::mutex table_mu_;  // every call to table_
  std::atomic<bool> may_move_{false};
  std::atomic<bool> armed_{false};
  std::atomic<bool> stop_sent_{false};

  std::mutex feed_mu_;
  std::condition_variable feed_cv_;
  bool quit_ = false;
  std::string feed_error_;  // with feed_mu_
  std::thread feeder_;
};

struct TableSpec;
// Limits and watchdog from the bench file's table; the caller adds the stop
// request and the lock.
SupervisorOptions supervisor_options(const TableSpec& table);
// The bench lock's name for a bench file's table: its link.
std::string table_lock_name(const TableSpec& table);
// Whether the table's link carries one conversation only (a serial line,
// or the ASCII dialect, served one client at a time).
bool single_conversation(const TableSpec& table);

}  // namespace ratebench::drivers
