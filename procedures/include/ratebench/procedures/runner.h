#pragma once
// The runner: drives the instruments through their interfaces, on the
// bench's clock, and records everything in the store as it goes. A trial is
// one IMU turn-on (from power on to power off; the whole run when the
// procedure has no power role); every IMU sample of a trial streams to the
// store, with the table angle and, inside a record step, the record's label.
// Estimates use the samples since the previous estimate, so nothing
// accumulates over a campaign.
//
// Abort (a stop request, an instrument fault, a limit, an open interlock)
// brings the table to a controlled stop, switches the power as the teardown
// says (off), marks the run and the open trial aborted with the reason and
// flushes what was recorded. Teardown has a timeout.

#include <functional>
#include <string>
#include <vector>

#include "ratebench/core/clock.h"
#include "ratebench/db/store.h"
#include "ratebench/drivers/instruments.h"
#include "ratebench/drivers/motion_supervisor.h"
#include "ratebench/drivers/noise_figures.h"
#include "ratebench/procedures/procedure.h"

namespace ratebench::procedures {

struct Instruments {
  Clock* clock = nullptr;
  // The table behind its motion supervisor: the one owner of motion, which
  // stops it on every way out of the run.
  drivers::MotionSupervisor* table = nullptr;
  drivers::Level* level = nullptr;
  drivers::Imu* imu = nullptr;
  drivers::PowerSwitch* power = nullptr;
};

// What the terminal shows while a run goes on.
struct Progress {
  std::string step;  // the step's text
  int step_index = 0, steps = 0;
  int trial = 0;  // the turn-on under way, from 1 (0: none yet)
  double bench_s = 0.0, left_s = 0.0;
  drivers::ImuHealth imu;
  double table_deg = 0.0;
  bool have_level = false;
  double level_x_deg = 0.0, level_y_deg = 0.0;
};

// An instrument of the run as it identified itself (provenance).
struct InstrumentRecord {
  std::string role;  // table, level, imu, power
  drivers::Identity identity;
};

struct RunOptions {
  std::string imu_serial, imu_model;
  std::vector<InstrumentRecord> instruments;  // stored with the run
  std::string operator_name;
  std::string bench_name, bench_text;
  std::string software_version;
  double lat_deg = 0.0;
  double g_mps2 = 0.0;  // 0: normal gravity
  double height_m = 0.0;
  // The IMU's noise figures from the bench file (NaN: not given; `where`
  // their file:line:column, for the run's record), for the estimators that
  // take them; a step's own gyro_noise replaces the gyro's.
  drivers::GyroNoise gyro_noise;
  drivers::AccelNoise accel_noise;
  bool yes = false;        // answer prompts that need only a confirmation
  bool simulated = false;  // the instruments are the simulated lab's: trials are marked so
  std::function<bool()> stop_requested;
  std::function<std::string()> stop_reason;  // "SIGTERM", for the run's record
  // Asks the operator; returns false to abort. Unset: prompts need --yes.
  std::function<bool(const std::string& message, const std::string& image)> ask;
  // Carries out a remount prompt (`mount: +x`) where no person is needed:
  // the simulated lab remounts its IMU. Returns false when it cannot.
  std::function<bool(const std::string& face)> remount;
  std::function<void(const Progress&)> on_progress;      // every half second of wall time or so
  std::function<void(const std::string& line)> on_line;  // step starts, measurements, events
  std::string report_path;                               // where a report step writes (HTML)
};

struct RunResult {
  int exit_code = 0;  // 0 pass, 1 a limit failed, 3 fault or abort
  int64_t run_id = 0;
  std::string outcome;  // complete, fail (a limit failed), aborted
  std::string reason;
  int trials = 0, passed = 0, marginal = 0, failed = 0;
  int unresolved = 0;  // limits the record could not decide (an unresolved noise term): neither pass nor fail
  std::vector<std::string> reports;  // files written
};

// The procedure must have passed validate() against the same bench.
RunResult run_procedure(const Procedure& p, const Instruments& in, db::Store& store, const RunOptions& options);

}  // namespace ratebench::procedures
