// Fail-safe motion, with real processes, real signals and real protocols:
// `ratebench sim` serves the table (Modbus TCP, Modbus RTU on a pty, ASCII),
// `ratebench table rate|move` and `ratebench run` command it, and the test
// ends them with SIGINT, SIGTERM, SIGHUP, SIGQUIT and SIGPIPE mid-move and
// mid-rate, closes their output pipe, or kills them outright. It watches the
// table through a second connection that only looks (which must not keep
// the table alive). Bench time comes from the bench file's clock, shared
// with the simulated lab, so the bounds hold however loaded the machine is.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "ratebench/db/store.h"
#include "ratebench/drivers/bench_file.h"
#include "ratebench/drivers/factory.h"
#include "ratebench/testutil/testutil.h"

namespace ratebench {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr double kSpeed = 10.0;          // simulated seconds per wall second
constexpr double kWatchdog_s = 2.0;      // the simulated bench file's watchdog, wall seconds
constexpr double kRate_degps = 10.0;     // every test motion
constexpr double kAccel_degps2 = 20.0;   // every test motion
constexpr double kWallDeadline_s = 120;  // generous bound on any wait: a failure, not a timing figure

using Wall = std::chrono::steady_clock;

double wall_since(Wall::time_point t0) { return std::chrono::duration<double>(Wall::now() - t0).count(); }

// A child process with stdout and stderr to a file (or to a pipe).
pid_t spawn(const std::vector<std::string>& args, const fs::path& log, int* pipe_read_fd = nullptr) {
  int fds[2] = {-1, -1};
  if (pipe_read_fd && pipe(fds) != 0) return -1;
  const pid_t pid = fork();
  if (pid == 0) {
    setpgid(0, 0);  // its own group: a signal to it reaches nobody else
    int out = -1;
    if (pipe_read_fd) {
      out = fds[1];
      close(fds[0]);
    } else {
      out = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    }
    dup2(out, STDOUT_FILENO);
    dup2(out, STDERR_FILENO);
    const int devnull = open("/dev/null", O_RDONLY);
    dup2(devnull, STDIN_FILENO);
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  if (pipe_read_fd) {
    close(fds[1]);
    *pipe_read_fd = fds[0];
  }
  return pid;
}

// Waits (bounded) for the child; its wait status, or -1 after killing it.
int wait_exit(pid_t pid) {
  const auto t0 = Wall::now();
  for (;;) {
    int status = 0;
    const pid_t r = waitpid(pid, &status, WNOHANG);
    if (r == pid) return status;
    if (wall_since(t0) > kWallDeadline_s) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// `ratebench sim` in its own process, and a connection that only looks.
class Lab {
 public:
  Lab(const fs::path& dir, const std::string& table) : dir_(dir) {
    // The viewer watches through the same table's Modbus TCP front end: an
    // RTU line has room for one master only.
    const fs::path bench = dir / "bench.yaml", view = dir / "view.yaml";
    pid_ = spawn({RATEBENCH_BIN, "sim", "--bench-out", bench.string(), "--view-bench-out", view.string(), "--table",
                  table, "--speed", std::to_string(kSpeed)},
                 dir / "sim.log");
    const auto t0 = Wall::now();
    while (wall_since(t0) < kWallDeadline_s) {
      if (fs::exists(bench)) {
        auto b = drivers::load_bench_file(view.string());
        if (b) {
          bench_ = std::move(*b);
          break;
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (!bench_.table) return;
    clock_ = drivers::make_clock(bench_);
    auto t = drivers::connect_table(bench_);
    EXPECT_TRUE(t) << t.error().message;
    if (t) viewer_ = std::move(*t);
  }
  ~Lab() {
    viewer_.reset();
    kill(pid_, SIGTERM);
    wait_exit(pid_);
  }
  bool ok() const { return viewer_ != nullptr; }
  std::string bench_file() const { return (dir_ / "bench.yaml").string(); }
  Clock& clock() { return *clock_; }
  TableAxisState state() {
    auto s = viewer_->state(0);
    EXPECT_TRUE(s) << s.error().message;
    return s ? *s : TableAxisState{};
  }
  // Waits (bounded in wall time) until the axis state satisfies `ok`.
  bool wait_for(const std::function<bool(const TableAxisState&)>& ok) {
    const auto t0 = Wall::now();
    while (wall_since(t0) < kWallDeadline_s) {
      if (ok(state())) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return false;
  }

 private:
  fs::path dir_;
  pid_t pid_ = -1;
  drivers::BenchConfig bench_;
  std::unique_ptr<Clock> clock_;
  std::unique_ptr<drivers::RateTable> viewer_;
};

struct Signal {
  int number;
  const char* name;
};
const Signal kSignals[] = {
    {SIGINT, "SIGINT"}, {SIGTERM, "SIGTERM"}, {SIGHUP, "SIGHUP"}, {SIGQUIT, "SIGQUIT"}, {SIGPIPE, "SIGPIPE"}};

std::string procedure(const fs::path& dir, const std::string& motion) {
  const fs::path p = dir / (motion + ".yaml");
  std::ofstream out(p);
  out << "procedure: safety-" << motion << "\nversion: 1\ndescription: turn until stopped\nroles: [table]\n"
      << "steps:\n";
  if (motion == "rate") {
    out << "  - rate: {axis: 1, rate: 10 deg/s, accel: 20 deg/s^2}\n";
  } else {
    out << "  - move: {axis: 1, by: 36000 deg, rate: 10 deg/s, accel: 20 deg/s^2, timeout: 10 h}\n";
  }
  // Short steps, each printing a line: a closed output pipe shows at once.
  out << "  - repeat:\n      count: 3600\n      steps:\n        - settle: {time: 1 s}\n";
  return p.string();
}

struct Case {
  std::string command;  // "table rate", "table move", "run rate", "run move"
  bool rate() const { return command.find("rate") != std::string::npos; }
};

std::vector<std::string> command_line(const Case& c, const Lab& lab, const fs::path& dir, const fs::path& db) {
  if (c.command == "table rate") {
    return {RATEBENCH_BIN, "table", "rate",    "--bench", lab.bench_file(), "--axis", "1",
            "--rate",      "10",    "--accel", "20"};
  }
  if (c.command == "table move") {
    return {RATEBENCH_BIN, "table", "move",    "--bench", lab.bench_file(), "--axis", "1", "--by", "36000",
            "--rate",      "10",    "--accel", "20",      "--timeout",      "36000"};
  }
  return {RATEBENCH_BIN,
          "run",
          procedure(dir, c.rate() ? "rate" : "move"),
          "--bench",
          lab.bench_file(),
          "--imu",
          "SN-SAFE",
          "--db",
          db.string(),
          "--yes"};
}

bool in_motion(const TableAxisState& s, const Case& c) {
  return c.rate() ? s.flags.at_rate : (s.flags.moving && s.mode == AxisMode::kPosition);
}

// Every signal, mid-move and mid-rate, for `table` and `run`: the table is
// at rest when the process ends, the exit status is 3, and a run is closed
// as aborted with the signal named.
void signals_stop_the_table(const std::string& table) {
  testutil::TempDir dir;
  Lab lab(dir.path(), table);
  ASSERT_TRUE(lab.ok()) << slurp(dir.path() / "sim.log");
  for (const char* command : {"table rate", "table move", "run rate", "run move"}) {
    for (const Signal& sig : kSignals) {
      const Case c{command};
      SCOPED_TRACE(table + " / " + c.command + " / " + sig.name);
      std::string name = c.command + "-" + sig.name;
      for (char& ch : name) ch = ch == ' ' ? '-' : ch;
      const fs::path db = dir.path() / (name + ".sqlite");
      const fs::path log = dir.path() / "child.log";
      const pid_t pid = spawn(command_line(c, lab, dir.path(), db), log);
      ASSERT_TRUE(lab.wait_for([&](const TableAxisState& s) { return in_motion(s, c); })) << slurp(log);
      const double before_deg = lab.state().position_deg;
      const auto t0 = Wall::now();
      kill(pid, sig.number);
      const int status = wait_exit(pid);
      const double latency_ms = wall_since(t0) * 1e3;
      const TableAxisState after = lab.state();
      ASSERT_TRUE(WIFEXITED(status)) << "status " << status << "\n" << slurp(log);
      EXPECT_EQ(WEXITSTATUS(status), 3) << slurp(log);
      EXPECT_FALSE(after.flags.moving) << "the table still turns after the process ended";
      EXPECT_EQ(after.rate_degps, 0.0);
      EXPECT_THAT(slurp(log), HasSubstr(sig.name));
      std::printf("stop latency %-6s %-10s %-8s: %7.1f ms wall to exit at rest, %.2f deg turned after the signal\n",
                  table.c_str(), c.command.c_str(), sig.name, latency_ms, std::abs(after.position_deg - before_deg));
      if (c.command.rfind("run", 0) == 0) {
        auto store = db::Store::open(db.string());
        ASSERT_TRUE(store) << store.error().message;
        auto runs = store->runs();
        ASSERT_TRUE(runs && runs->size() == 1u);
        EXPECT_EQ((*runs)[0].outcome, "aborted");
        EXPECT_THAT((*runs)[0].abort_reason, HasSubstr(sig.name));
        auto trials = store->trials("SN-SAFE");
        ASSERT_TRUE(trials && trials->size() == 1u);
        EXPECT_EQ((*trials)[0].state, "aborted");
      }
    }
  }
}

// The output pipe closed under a running procedure (as `| head` does): the
// next line it prints raises SIGPIPE, and the table stops.
void a_closed_pipe_stops_the_table(const std::string& table) {
  testutil::TempDir dir;
  Lab lab(dir.path(), table);
  ASSERT_TRUE(lab.ok()) << slurp(dir.path() / "sim.log");
  const Case c{"run rate"};
  int read_fd = -1;
  const fs::path db = dir.path() / "pipe.sqlite";
  const pid_t pid = spawn(command_line(c, lab, dir.path(), db), {}, &read_fd);
  ASSERT_TRUE(lab.wait_for([&](const TableAxisState& s) { return in_motion(s, c); }));
  close(read_fd);
  const int status = wait_exit(pid);
  ASSERT_TRUE(WIFEXITED(status)) << "status " << status;
  EXPECT_EQ(WEXITSTATUS(status), 3);
  EXPECT_FALSE(lab.state().flags.moving);
  auto store = db::Store::open(db.string());
  ASSERT_TRUE(store);
  auto runs = store->runs();
  ASSERT_TRUE(runs && runs->size() == 1u);
  EXPECT_EQ((*runs)[0].outcome, "aborted");
  EXPECT_THAT((*runs)[0].abort_reason, HasSubstr("SIGPIPE"));
}

// SIGKILL mid-rate: nothing of ratebench is left to stop the table; the
// controller's watchdog does, within its timeout (bench time: the timeout
// times the simulated speed), plus the deceleration.
void sigkill_leaves_it_to_the_watchdog(const std::string& table) {
  testutil::TempDir dir;
  Lab lab(dir.path(), table);
  ASSERT_TRUE(lab.ok()) << slurp(dir.path() / "sim.log");
  const Case c{"table rate"};
  const fs::path log = dir.path() / "child.log";
  const pid_t pid = spawn(command_line(c, lab, dir.path(), {}), log);
  ASSERT_TRUE(lab.wait_for([&](const TableAxisState& s) { return s.flags.at_rate; })) << slurp(log);
  const TableAxisState before = lab.state();
  kill(pid, SIGKILL);
  const double killed_s = lab.clock().now_s();
  wait_exit(pid);
  // Looking (this connection) must not keep the table alive.
  ASSERT_TRUE(lab.wait_for([](const TableAxisState& s) { return !s.flags.moving; }));
  const TableAxisState after = lab.state();
  EXPECT_TRUE(after.flags.watchdog_tripped);
  // The last feed came before the kill: the table turned at most for the
  // watchdog's time after it, then decelerated.
  const double bound_deg = kRate_degps * ((killed_s - before.t_s) + kWatchdog_s * kSpeed) +
                           kRate_degps * kRate_degps / (2 * kAccel_degps2) + 0.01;
  const double turned_deg = std::abs(after.position_deg - before.position_deg);
  std::printf("SIGKILL %-6s: %.1f deg turned after the kill (bound %.1f deg: watchdog %.0f s x %.0f)\n", table.c_str(),
              turned_deg, bound_deg, kWatchdog_s, kSpeed);
  EXPECT_LE(turned_deg, bound_deg);
  // The next process that commands motion sees the trip, and may go on.
  const pid_t again = spawn({RATEBENCH_BIN, "table", "move", "--bench", lab.bench_file(), "--to", "0", "--rate", "100",
                             "--accel", "100", "--timeout", "36000"},
                            log);
  EXPECT_EQ(wait_exit(again), 0) << slurp(log);
}

// A second process may look and stop, but not command a held table.
void the_bench_lock_names_its_holder(const std::string& table) {
  testutil::TempDir dir;
  Lab lab(dir.path(), table);
  ASSERT_TRUE(lab.ok());
  const Case c{"table rate"};
  const fs::path log = dir.path() / "holder.log";
  const pid_t holder = spawn(command_line(c, lab, dir.path(), {}), log);
  ASSERT_TRUE(lab.wait_for([](const TableAxisState& s) { return s.flags.at_rate; }));
  const fs::path second = dir.path() / "second.log";
  const pid_t mover = spawn(command_line(Case{"table move"}, lab, dir.path(), {}), second);
  const int st = wait_exit(mover);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 3) << slurp(second);
  EXPECT_THAT(slurp(second), HasSubstr("is held by ratebench table rate"));
  EXPECT_TRUE(lab.state().flags.at_rate);  // the holder's motion goes on
  // Modbus TCP serves many clients: anyone may look and stop. A serial line
  // (RTU) or the ASCII dialect carries one conversation: the holder's.
  const bool shared = table == "modbus";
  const pid_t looker = spawn({RATEBENCH_BIN, "table", "status", "--bench", lab.bench_file()}, second);
  EXPECT_EQ(wait_exit(looker), shared ? 0 : 3 << 8) << slurp(second);
  if (!shared) {
    EXPECT_THAT(slurp(second), HasSubstr("is held by ratebench table rate"));
  }
  const pid_t stopper = spawn({RATEBENCH_BIN, "table", "stop", "--bench", lab.bench_file()}, second);
  EXPECT_EQ(wait_exit(stopper), shared ? 0 : 3 << 8) << slurp(second);
  if (shared) {
    EXPECT_TRUE(lab.wait_for([](const TableAxisState& s) { return !s.flags.moving; }));  // `table stop` stopped it
  }
  kill(holder, SIGTERM);
  wait_exit(holder);
  EXPECT_FALSE(lab.state().flags.moving);
}

class Protocols : public ::testing::TestWithParam<std::string> {};

TEST_P(Protocols, EverySignalStopsTheTableBeforeTheProcessEnds) { signals_stop_the_table(GetParam()); }
TEST_P(Protocols, AClosedOutputPipeStopsTheTable) { a_closed_pipe_stops_the_table(GetParam()); }
TEST_P(Protocols, AfterSigkillTheControllersWatchdogStopsTheTable) { sigkill_leaves_it_to_the_watchdog(GetParam()); }
TEST_P(Protocols, ASecondProcessMayLookAndStopButNotCommand) { the_bench_lock_names_its_holder(GetParam()); }

INSTANTIATE_TEST_SUITE_P(Tables, Protocols, ::testing::Values("modbus", "rtu", "ascii"),
                         [](const ::testing::TestParamInfo<std::string>& i) { return i.param; });

}  // namespace
}  // namespace ratebench
