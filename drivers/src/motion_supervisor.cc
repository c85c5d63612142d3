#include "ratebench/drivers/motion_supervisor.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <set>

#include "ratebench/core/clock.h"
#include "ratebench/drivers/bench_file.h"
#include "ratebench/drivers/limits.h"

namespace ratebench::drivers {

namespace {

// The live supervisors, for emergency_stop_all().
std::mutex g_live_mu;
std::set<MotionSupervisor*>& live() {
  static std::set<MotionSupervisor*> s;
  return s;
}

// Largest relative move accepted in one command: far beyond any test, small
// enough that position + delta stays exact in the table's registers.
constexpr double kMaxRelativeMove_deg = 1e6;

std::string lock_file_name(const std::string& endpoint) {
  std::string n = "ratebench-table-";
  for (char c : endpoint) n += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return n + ".lock";
}

}  // namespace

bool identifies_as_simulated(const Identity& id) { return id.model.rfind("RB-SIM", 0) == 0; }

Status check_axis_flags(int axis, const TableAxisState& s) {
  const std::string a = "table axis " + std::to_string(axis + 1);
  if (s.flags.estop) return Error::motion(a + ": the emergency stop is pressed");
  if (s.flags.interlock_open) return Error::motion(a + ": the interlock is open");
  if (s.flags.fault) return Error::motion(a + ": the controller reports a fault");
  if (s.flags.watchdog_tripped) {
    return Error::motion(a + ": the controller's host-loss watchdog stopped the table (the host went quiet)");
  }
  return Status::success();
}

MotionSupervisor::MotionSupervisor(std::unique_ptr<RateTable> table, Clock& clock, SupervisorOptions o)
    : table_(std::move(table)), clock_(clock), o_(std::move(o)) {
  axes_ = table_->axes();
  endpoint_ = table_->endpoint();
}

Result<std::unique_ptr<MotionSupervisor>> MotionSupervisor::create(std::unique_ptr<RateTable> table, Clock& clock,
                                                                   SupervisorOptions o) {
  if (static_cast<int>(o.limits.size()) < table->axes()) {
    return Error::bad_input("the bench file gives limits for " + std::to_string(o.limits.size()) +
                            " axes; the table on " + table->endpoint() + " has " + std::to_string(table->axes()));
  }
  if (!(o.watchdog_s >= 0.0 && o.watchdog_s <= 60.0)) {
    return Error::bad_input("watchdog " + std::to_string(o.watchdog_s) + " s: must be 0 to 60 s");
  }
  if (o.expect_simulated) {
    RB_TRY(id, table->identify());
    if (!identifies_as_simulated(id)) {
      return Error::bad_input("the bench file says simulated: true, but the table on " + table->endpoint() +
                              " identifies as " + id.model + " " + id.serial +
                              ": a real table is never run on a simulated clock");
    }
  }
  std::unique_ptr<MotionSupervisor> m(new MotionSupervisor(std::move(table), clock, std::move(o)));
  {
    std::lock_guard<std::mutex> l(g_live_mu);
    live().insert(m.get());
  }
  m->feeder_ = std::thread([p = m.get()] { p->feeder(); });
  return m;
}

MotionSupervisor::~MotionSupervisor() {
  if (may_move_) {
    if (Status s = stop_all(); !s) {
      // Nothing else can report it now; the watchdog stays armed and stops the table.
      const std::string m = "ratebench: " + s.error().message + "\n";
      (void)!::write(STDERR_FILENO, m.data(), m.size());
    }
  }
  {
    std::lock_guard<std::mutex> l(feed_mu_);
    quit_ = true;
  }
  feed_cv_.notify_all();
  if (feeder_.joinable()) feeder_.join();
  {
    std::lock_guard<std::mutex> l(g_live_mu);
    live().erase(this);
  }
  if (armed_ && !may_move_) {
    std::lock_guard<std::mutex> l(table_mu_);
    (void)table_->arm_watchdog(0.0);  // at rest: a quiet host is no longer a hazard
  }
  // o_.lock (the bench lock) is released with the supervisor.
}

namespace {
std::string lock_path(const std::string& name) {
  const char* dir = std::getenv("RATEBENCH_LOCK_DIR");
  return std::string(dir && *dir ? dir : "/tmp") + "/" + lock_file_name(name);
}

std::string read_holder(int fd) {
  char buf[512] = {};
  const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
  std::string holder = n > 0 ? std::string(buf, static_cast<size_t>(n)) : "another process";
  while (!holder.empty() && (holder.back() == '\n' || holder.back() == '\r')) holder.pop_back();
  return holder;
}
}  // namespace

Result<std::shared_ptr<BenchLock>> BenchLock::acquire(const std::string& name, const std::string& holder) {
  const std::string path = lock_path(name);
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666);
  if (fd < 0) return Error::fault("bench lock " + path + ": " + std::strerror(errno));
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const std::string who = read_holder(fd);
    ::close(fd);
    return Error::fault("the table on " + name + " is held by " + who +
                        ": only that process may command it (stop it with Ctrl-C or SIGTERM, which stops the table)");
  }
  const std::string text = (holder.empty() ? std::string("ratebench") : holder) + " (pid " +
                           std::to_string(::getpid()) + ", since " + iso8601_utc(std::chrono::system_clock::now()) +
                           ")\n";
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, text.data(), text.size(), 0) < 0) {
    ::close(fd);
    return Error::fault("bench lock " + path + ": " + std::strerror(errno));
  }
  return std::shared_ptr<BenchLock>(new BenchLock(fd));
}

std::string BenchLock::holder(const std::string& name) {
  const int fd = ::open(lock_path(name).c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return "";
  std::string who;
  if (::flock(fd, LOCK_SH | LOCK_NB) != 0) who = read_holder(fd);  // someone holds it
  ::close(fd);
  return who;
}

BenchLock::~BenchLock() {
  if (fd_ >= 0) ::close(fd_);  // releases the lock
}

void MotionSupervisor::feeder() {
  using namespace std::chrono;
  // Feed at a fifth of the timeout: a slow exchange on the control thread
  // (retries included) still leaves the controller fed in time.
  const auto period = duration_cast<steady_clock::duration>(duration<double>(std::clamp(o_.watchdog_s / 5, 0.02, 0.4)));
  auto next_feed = steady_clock::now();
  std::unique_lock<std::mutex> l(feed_mu_);
  while (!quit_) {
    feed_cv_.wait_for(l, milliseconds(5));
    if (quit_) break;
    l.unlock();
    if (o_.stop_requested && o_.stop_requested() && may_move_ && !stop_sent_.exchange(true)) {
      (void)send_stops();  // at once, whatever the control thread does; stop_all() waits for rest
    }
    std::string error;
    if (armed_ && steady_clock::now() >= next_feed) {
      next_feed = steady_clock::now() + period;
      // Waits for a call of the control thread to end: each is bounded by
      // its link's timeout.
      std::lock_guard<std::mutex> t(table_mu_);
      if (Status s = table_->keep_alive(); !s) error = s.error().message;
    }
    l.lock();
    if (!error.empty() && feed_error_.empty()) feed_error_ = "feeding the table's watchdog: " + error;
  }
}

Status MotionSupervisor::send_stops() {
  Status first = Status::success();
  for (int k = 0; k < axes_; ++k) {
    Status s = Status::success();
    for (int attempt = 0; attempt < std::max(1, o_.stop_attempts); ++attempt) {
      std::lock_guard<std::mutex> l(table_mu_);
      s = table_->stop(k);
      if (s) break;
    }
    if (!s && first) first = s;
  }
  return first;
}

Status MotionSupervisor::stop_all() {
  Status sent = send_stops();
  const double until = clock_.now_s() + o_.stop_timeout_s;
  std::string last_error = sent ? "" : sent.error().message;
  // Bounded by bench time, and by at least stop_attempts rounds: a link's
  // timeouts run in wall time, which on a fast simulated clock spans more
  // bench time than the whole bound.
  for (int round = 1;; ++round) {
    bool at_rest = true, answered = true;
    for (int k = 0; k < axes_ && answered; ++k) {
      Result<TableAxisState> st = state(k);
      if (!st) {
        answered = false;
        last_error = st.error().message;
      } else {
        at_rest = at_rest && !st->flags.moving;
      }
    }
    if (answered && at_rest) {
      may_move_ = false;
      stop_sent_ = false;
      return Status::success();
    }
    if (clock_.now_s() > until && round >= o_.stop_attempts) break;
    if (!answered) (void)send_stops();  // the link may be back: say it again
    clock_.sleep_for_s(0.02);
  }
  return Error::fault("stopping the table on " + endpoint_ + ": not at rest within " +
                      std::to_string(static_cast<int>(o_.stop_timeout_s)) + " s of bench time" +
                      (last_error.empty() ? std::string() : " (" + last_error + ")") +
                      (armed_ ? "; its watchdog stays armed" : ""));
}

Status MotionSupervisor::watch() {
  for (int k = 0; k < axes_; ++k) {
    RB_TRY(s, state(k));
    RB_CHECK(check_axis_flags(k, s));
  }
  return keep_alive();
}

Status MotionSupervisor::acknowledge() {
  if (o_.watchdog_s > 0.0) return arm_watchdog(o_.watchdog_s);
  return Status::success();
}

Result<Identity> MotionSupervisor::identify() {
  std::lock_guard<std::mutex> l(table_mu_);
  return table_->identify();
}

Result<TableAxisState> MotionSupervisor::state(int axis) {
  std::lock_guard<std::mutex> l(table_mu_);
  return table_->state(axis);
}

Status MotionSupervisor::keep_alive() {
  std::lock_guard<std::mutex> l(feed_mu_);
  if (!feed_error_.empty()) return Error::fault(feed_error_);
  return Status::success();
}

Status MotionSupervisor::arm_watchdog(double timeout_s) {
  std::lock_guard<std::mutex> l(table_mu_);
  RB_CHECK(table_->arm_watchdog(timeout_s));
  armed_ = timeout_s > 0.0;
  return Status::success();
}

Status MotionSupervisor::before_motion(int axis, std::optional<std::pair<double, double>> rate_accel) {
  if (axis < 0 || axis >= axes_) {
    return Error::bad_input("axis " + std::to_string(axis + 1) + " does not exist: the table on " + endpoint_ +
                            " has " + std::to_string(axes_));
  }
  if (o_.stop_requested && o_.stop_requested()) {
    return Error::fault("stopped by " + (o_.stop_reason ? o_.stop_reason() : std::string("request")) +
                        ": no further motion");
  }
  if (rate_accel) {
    RB_CHECK(check_rate_and_accel(o_.limits[static_cast<size_t>(axis)], axis, rate_accel->first, rate_accel->second));
  }
  RB_CHECK(keep_alive());
  if (o_.watchdog_s > 0.0 && !armed_) RB_CHECK(arm_watchdog(o_.watchdog_s));
  // The controller must be ready: the driver reads interlock, e-stop and
  // fault before it commands a move.
  RB_TRY(st, state(axis));
  return check_axis_flags(axis, st);
}

Status MotionSupervisor::home(int axis) {
  RB_CHECK(before_motion(axis, std::nullopt));
  // Home is 0 deg: it must lie within the travel.
  RB_CHECK(check_travel(o_.limits[static_cast<size_t>(axis)], axis, 0.0));
  may_move_ = true;
  std::lock_guard<std::mutex> l(table_mu_);
  return table_->home(axis);
}

Status MotionSupervisor::move_absolute(int axis, double position_deg, double rate, double accel) {
  RB_CHECK(before_motion(axis, std::pair{rate, accel}));
  RB_CHECK(check_travel(o_.limits[static_cast<size_t>(axis)], axis, position_deg));
  may_move_ = true;  // before it is sent: the command may arrive although its answer is lost
  std::lock_guard<std::mutex> l(table_mu_);
  return table_->move_absolute(axis, position_deg, rate, accel);
}

Status MotionSupervisor::move_relative(int axis, double delta_deg, double rate, double accel) {
  if (!(std::isfinite(delta_deg) && std::abs(delta_deg) <= kMaxRelativeMove_deg)) {
    return Error::bad_input("refused: a relative move of " + std::to_string(delta_deg) + " deg on axis " +
                            std::to_string(axis + 1) + " (at most " + std::to_string(kMaxRelativeMove_deg) +
                            " deg in one move)");
  }
  RB_CHECK(before_motion(axis, std::pair{rate, accel}));
  const AxisLimits& l = o_.limits[static_cast<size_t>(axis)];
  if (!travel_limited(l) && !guarded() && !o_.allow_unguarded_motion) {
    return Error::bad_input("refused: a move on slip-ring axis " + std::to_string(axis + 1) +
                            " of a table without a host-loss stop (the bench file has watchdog: none without "
                            "allow_unguarded_motion: true)");
  }
  RB_TRY(st, state(axis));
  return move_absolute(axis, st.position_deg + delta_deg, rate, accel);
}

Status MotionSupervisor::constant_rate(int axis, double rate, double accel) {
  RB_CHECK(before_motion(axis, std::pair{rate, accel}));
  if (travel_limited(o_.limits[static_cast<size_t>(axis)])) {
    return Error::bad_input("refused: constant rate on axis " + std::to_string(axis + 1) + ", whose travel is limited");
  }
  if (!guarded() && !o_.allow_unguarded_motion) {
    return Error::bad_input(
        "refused: constant rate on a table without a host-loss stop (the bench file has "
        "watchdog: none without allow_unguarded_motion: true)");
  }
  may_move_ = true;
  std::lock_guard<std::mutex> l(table_mu_);
  return table_->constant_rate(axis, rate, accel);
}

Status MotionSupervisor::stop(int axis) {
  std::lock_guard<std::mutex> l(table_mu_);
  return table_->stop(axis);
}

void MotionSupervisor::emergency_stop_all() noexcept {
  try {
    std::unique_lock<std::mutex> g(g_live_mu, std::defer_lock);
    if (!g.try_lock()) return;
    for (MotionSupervisor* m : live()) {
      // The thread that holds the table's lock may be the one that failed
      // mid-exchange: wait up to a second for it; a link still busy is left
      // to the controller's watchdog.
      std::unique_lock<std::mutex> l(m->table_mu_, std::defer_lock);
      for (int i = 0; i < 100 && !l.try_lock(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
      if (!l.owns_lock()) continue;
      for (int k = 0; k < m->axes_; ++k) (void)m->table_->stop(k);
    }
  } catch (...) {
  }
}

SupervisorOptions supervisor_options(const TableSpec& t) {
  SupervisorOptions o;
  o.limits = t.limits;
  o.watchdog_s = t.watchdog_s;
  o.allow_unguarded_motion = t.allow_unguarded_motion;
  o.expect_simulated = t.simulated;
  return o;
}

std::string table_lock_name(const TableSpec& t) {
  return t.link.describe() +
         (t.protocol == TableSpec::Protocol::kModbus ? " unit " + std::to_string(t.modbus.unit_id) : "");
}

bool single_conversation(const TableSpec& t) {
  return t.link.kind == LinkSpec::Kind::kSerial || t.protocol == TableSpec::Protocol::kAscii;
}

}  // namespace ratebench::drivers
