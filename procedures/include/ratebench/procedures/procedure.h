#pragma once
// The procedure format (YAML; docs/procedures.md). A procedure names the
// roles it needs (table, level, imu, power), declares typed parameters with
// units, defaults and bounds, and lists steps. Units are written in the file
// and converted once, here; `$name` in any value is a parameter (or a
// for-each variable), substituted on load. Every error reads
// file:line:column: message.

#include <map>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "ratebench/config/quantity.h"
#include "ratebench/core/result.h"
#include "ratebench/drivers/instruments.h"
#include "ratebench/drivers/noise_figures.h"

namespace ratebench::procedures {

enum class PowerAction { kOn, kOff, kCycle };

// How long a step waits for the bench when its file gives no timeout.
inline constexpr double kStepTimeout_s = 600.0;

struct Band {  // [lo, hi] in the output's unit
  double lo = 0.0, hi = 0.0;
};

struct Output {
  std::string name;  // stored measurement name
  std::string key;   // the method's result key
  std::string unit;  // the key's unit, as stored
  std::optional<Band> pass, marginal;
  std::string where;
  // An angle on the circle (azimuth, yaw): a band is the arc from lo
  // clockwise to hi, so [350 deg, 10 deg] holds north.
  bool circular = false;
  bool within(const Band& b, double value) const;
};

// One typed struct per kind of step; axes count from 0 here (from 1 in the file).
struct HomeStep {
  int axis = 0;
  double timeout_s = kStepTimeout_s;
};
struct MoveStep {
  int axis = 0;
  std::optional<double> to_deg, by_deg;  // exactly one
  double rate_degps = 0.0, accel_degps2 = 0.0;
  double timeout_s = kStepTimeout_s;
  // Not empty: the motion, from rest to rest, is recorded with this CSV pos
  // label (a turn "rot:AXIS:DEG" of the positions method), the moving axis's
  // encoder angle with it.
  std::string label;
};
struct RateStep {  // constant rate until the next motion or stop
  int axis = 0;
  double rate_degps = 0.0, accel_degps2 = 0.0;
};
struct StopStep {
  std::optional<int> axis;  // none: every axis
};
struct SettleStep {
  enum class Until { kTime, kInPosition, kLevelStable };  // kTime: the time alone
  double time_s = 0.0;
  Until until = Until::kTime;
  double level_tolerance_deg = 0.001;
  double timeout_s = kStepTimeout_s;
};
struct RecordStep {
  double duration_s = 0.0;
  std::string label;  // the CSV pos label of the segment
};
struct PowerStep {
  PowerAction action = PowerAction::kOn;
  double off_s = 0.0;  // cycle: the time off
};
struct PromptStep {
  std::string message, image;
  bool needs_answer = false;  // a prompt --yes cannot answer
  std::string mount;          // a remount prompt: the body axis to mount up ("+x" ... "-z")
};
struct Step;
// repeat (the same body count times) or for-each (one body per value).
struct GroupStep {
  bool for_each = false;
  std::vector<std::vector<Step>> bodies;
  int retry = 0;
};
struct EstimateStep {
  std::string method;
  std::vector<Output> outputs;
  std::string calibration_file;  // positions: also write the calibration here (YAML)
  // rate: heading of the table's tilt axis (the plate's x at table zero), deg,
  // for the earth's rate along a horizontal axis; none: unknown ("unknown").
  std::optional<double> heading_deg;
  // align: "rotation" takes the gyro biases, with their sigmas, from the
  // rotation estimate made earlier in the same trial (the paper's chain).
  std::string gyro_bias;
  std::string base = "auto";  // align: static, disturbed or auto
  // rotation, rate: the gyro's noise figures (a long static record's Allan or
  // Gauss-Markov fit, or the data sheet), so that the drift between the
  // static periods (the rate records) is in the sigmas (and the rotation's
  // chi-square test); NaN: not given
  // (the bench file's `imu: gyro_noise:` then, if it has one; else the
  // estimator resolves what the periods can). Technician units:
  // deg/sqrt(h), deg/h/sqrt(h), deg/h, s.
  using GyroNoise = drivers::GyroNoise;
  GyroNoise gyro_noise;
};
struct ReportStep {
  std::string kind;  // repeatability
};

struct Step {
  std::string where;  // file:line:column of the step
  std::string text;   // one line for the plan and progress
  std::variant<HomeStep, MoveStep, RateStep, StopStep, SettleStep, RecordStep, PowerStep, PromptStep, GroupStep,
               EstimateStep, ReportStep>
      body;
};

// The step's kind as the file names it ("home", "move", ... "repeat",
// "for-each", "estimate", "report"); the store keeps it in steps.kind.
const char* step_kind_name(const Step& s);

struct Parameter {
  std::string name, type, description;
  std::string value;  // as text, after defaults and overrides
};

struct Procedure {
  std::string file, text;  // where it came from and its whole text (kept with the run)
  std::string name, version, description;
  std::vector<std::string> roles;
  std::vector<Parameter> parameters;
  std::vector<Step> steps;
};

// `overrides`: name -> value text (`--set name=value`), checked like defaults.
Result<Procedure> load_procedure(const std::string& path, const std::map<std::string, std::string>& overrides = {});
Result<Procedure> parse_procedure(const std::string& text, const std::string& file,
                                  const std::map<std::string, std::string>& overrides = {});

// What validation checks the motions against: the bench's table and which
// instruments it has.
struct BenchCapabilities {
  std::vector<drivers::AxisLimits> limits;  // empty: no table
  bool has_level = false, has_imu = false, has_power = false;
  double imu_boot_s = 0.5;   // counted into the duration estimate
  double imu_rate_hz = 0.0;  // 0: unknown (the estimate window is then not checked)
};

// Limits that keep a procedure's plan and its estimate windows in memory.
inline constexpr double kMaxExpandedSteps = 1e6;   // steps, nested repeats expanded
inline constexpr double kMaxWindowSamples = 16e6;  // IMU samples in one estimate's window (about 1 GB)

struct Plan {
  std::vector<std::string> lines;  // the dry run, one per step, indented by group
  double duration_s = 0.0;
  int trials = 0;
  int prompts = 0;
};

// Type-checks the whole procedure against the bench: every role present,
// every motion within the limits (travel followed through relative moves),
// estimates that have records. Moves nothing.
Result<Plan> validate(const Procedure& p, const BenchCapabilities& bench);

}  // namespace ratebench::procedures
