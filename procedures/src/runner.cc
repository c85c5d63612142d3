#include "ratebench/procedures/runner.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>

#include <malloc.h>

#include "ratebench/core/attitude.h"
#include "ratebench/core/clock.h"
#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/estimation/allan.h"
#include "ratebench/estimation/coarse_alignment.h"
#include "ratebench/estimation/fine_alignment.h"
#include "ratebench/estimation/multiposition.h"
#include "ratebench/estimation/rate_test.h"
#include "ratebench/estimation/rotation_method.h"
#include "ratebench/estimation/segments.h"
#include "ratebench/estimation/statistics.h"
#include "ratebench/procedures/method_outputs.h"
#include "ratebench/procedures/repeatability.h"
#include "text.h"

namespace ratebench::procedures {

namespace {

using log::Column;
using nlohmann::json;

const char* kEstimatorVersion = "1";

std::string fmt(double v, int digits = 4) { return format_g(v, digits); }

class Runner {
 public:
  Runner(const Procedure& p, const Instruments& in, db::Store& store, const RunOptions& o)
      : p_(p), in_(in), store_(store), o_(o) {}

  RunResult run();

 private:
  // Steps; an error aborts the run.
  Status steps(const std::vector<Step>& list);
  Status step(const Step& s);
  // One per kind, chosen by the step's type.
  Status perform(const Step& s, const HomeStep& h);
  Status perform(const Step& s, const MoveStep& m);
  Status perform(const Step& s, const RateStep& r);
  Status perform(const Step& s, const StopStep& st);
  Status perform(const Step& s, const SettleStep& st);
  Status perform(const Step& s, const RecordStep& r);
  Status perform(const Step& s, const PowerStep& pw);
  Status perform(const Step& s, const PromptStep& pr);
  Status perform(const Step& s, const GroupStep& g);
  Status perform(const Step& s, const EstimateStep& est);
  Status perform(const Step& s, const ReportStep& r);
  // Records (a record step, or a move with a label): open the window and
  // label what follows; close it, checking that samples came.
  Status begin_record(const std::string& label);
  Status end_record(const Step& s, Status st, double duration_s);
  Status recorded_move(const Step& s, const MoveStep& m);
  // Waits on the bench clock until `done` (or t_end), keeping everything alive.
  Status wait(double t_end_s, const std::function<bool()>& done = {}, const char* what = nullptr);
  Status pump();
  bool imu_live() const;  // powered and in a trial: samples are coming
  // How long a record's end waits for its last samples (bench time).
  static constexpr double kSampleDelivery_s = 10.0;
  Status watch_table();
  // Whether axis k's state (or every axis's) satisfies `ok`; false when the
  // state cannot be read (the wait then times out or watch_table reports).
  bool axis_is(int k, const std::function<bool(const TableAxisState&)>& ok);
  bool all_axes(const std::function<bool(const TableAxisState&)>& ok);
  Status begin_trial(std::optional<double> off_before_s);
  Status end_trial(const std::string& state);
  Status write_calibration(const Step& s, const EstimateStep& est, const estimation::PositionsResult& a);
  // The gyro's noise figures for a rotation or rate estimate: the step's,
  // else the bench file's, else none; an event says which.
  estimation::RotationNoise gyro_noise_figures(const Step& s, const EstimateStep& est, const std::string& method) {
    const bool step_noise = est.gyro_noise.given();
    const EstimateStep::GyroNoise& gn = step_noise ? est.gyro_noise : o_.gyro_noise;
    event("estimate", s.where + ": " + method + ": gyro noise figures " +
                          (step_noise              ? "from the procedure step (" + est.gyro_noise.where + ")"
                           : o_.gyro_noise.given() ? "from the bench file (" + o_.gyro_noise.where + ")"
                                                   : std::string("not given (neither the step nor the bench file)")));
    estimation::RotationNoise n;
    n.white_radpsqrts.setConstant(units::deg_to_rad(gn.arw_degpsqrth) / 60.0);
    n.rate_random_walk_radpsps.setConstant(units::degph_to_radps(gn.rrw_degphpsqrth) / 60.0);
    n.bias_instability_radps.setConstant(units::degph_to_radps(gn.bias_instability_degph));
    n.gm_sigma_radps.setConstant(units::degph_to_radps(gn.gm_sigma_degph));
    n.gm_tau_s.setConstant(gn.gm_tau_s);
    return n;
  }
  // upper_bound (finite): the value is undetermined (NaN) and at most this (an
  // unresolved noise term): stored UNRESOLVED, or PASS when the bound proves the limit.
  Status measurement(const std::string& name, const std::string& unit, double value, std::optional<double> sigma,
                     const Output* limits, double upper_bound = std::numeric_limits<double>::quiet_NaN());
  void line(const std::string& s) const {
    if (o_.on_line) o_.on_line(s);
  }
  // An event that cannot be stored is a store fault: the run stops (the
  // first such error is kept and returned by the next step).
  void event(const std::string& kind, const std::string& message) {
    Status st = store_.add_event(run_id_, trial_id_ ? std::optional<int64_t>(trial_id_) : std::nullopt, kind, message);
    if (!st && store_fault_.empty()) store_fault_ = st.error().message;
    line(kind + ": " + message);
  }
  Status teardown();
  Error stopped() const;  // the stop request, named

  const Procedure& p_;
  Instruments in_;
  db::Store& store_;
  const RunOptions& o_;
  int64_t run_id_ = 0, imu_id_ = 0, trial_id_ = 0;
  int trial_seq_ = 0;
  std::optional<db::StreamWriter> stream_, level_stream_;
  log::LogData pending_;
  std::vector<ImuSample> batch_;
  // The estimation window: samples (and labels) since the first record after
  // the previous estimate.
  std::vector<ImuSample> window_;
  std::vector<int32_t> window_label_;     // index into labels_, -1 = none
  std::vector<double> window_table_deg_;  // the table's first axis at each sample (rotation's encoder turns)
  std::vector<std::string> labels_;
  bool window_open_ = false;
  uint64_t window_lost_frames_ = 0;  // the IMU's counter gaps when the window opened
  std::string label_;                // the current record's label
  bool recording_ = false;
  size_t record_begin_ = 0;  // window index where the last record began
  size_t record_end_ = 0;
  // A record holds the samples stamped in [record_t0_, record_t1_], the
  // bench times it began and ended, whenever they arrive: on a loaded
  // machine or a buffered serial adapter the last of a move's samples come
  // after the move has stopped.
  double record_t0_ = 0.0, record_t1_ = 0.0;
  bool record_has_samples_ = false;
  double last_sample_t_ = -1e300;          // the latest sample's stamp
  size_t next_reading_ = 0;                // the first table reading without its `at`
  std::vector<double> level_x_, level_y_;  // during the last record
  // The table's readings during records (the rate method's measured rate),
  // `at` the window index when read.
  // A table reading belongs to the samples of its bench time: `at` is the
  // first window sample stamped at or after `t_s` (set when it arrives).
  struct TableReading {
    double t_s = 0.0;
    size_t at = SIZE_MAX;
    std::vector<double> rate_degps, position_deg;  // per axis
  };
  std::vector<TableReading> table_readings_;
  // The recorded moves of the window: their samples [begin, end) and the axis that moved.
  struct RecordedMove {
    size_t begin = 0, end = 0;
    int axis = 0;
  };
  std::vector<RecordedMove> record_axes_;
  double table_deg_ = 0.0;
  bool powered_ = false;
  double power_off_at_s_ = -1.0;
  double last_watch_s_ = -1e9, last_level_s_ = -1e9;
  std::chrono::steady_clock::time_point last_progress_{};
  Progress progress_;
  RunResult result_;
  double lat_rad_ = 0.0, g_mps2_ = 9.80665;
  // The last rotation estimate's gyro biases and sigmas, and its trial (for
  // align's gyro_bias: rotation); none when its test found it not usable.
  std::optional<std::pair<Eigen::Vector3d, Eigen::Vector3d>> rotation_bias_;
  std::string rotation_bias_refused_;  // why not, when there are none
  int64_t rotation_bias_trial_ = -1;
  bool has_power_role_ = false;
  int64_t bench_id_ = 0;
  int64_t imu_instrument_id_ = 0;                  // the IMU's instruments row
  std::optional<drivers::Identity> imu_recorded_;  // what that row holds, once the unit said it
  int imu_identity_checked_ = 0;                   // the turn-on whose identification was checked
  Status check_imu_identity();
  std::string store_fault_;  // the first store write that failed outside a Status path
  // Bench time: trial times are the bench clock's (simulated time on the lab), from the run's start.
  std::chrono::system_clock::time_point utc_at_start_{};
  double bench_s_at_start_ = 0.0;
  std::string bench_utc() const;
};

RunResult Runner::run() {
  lat_rad_ = units::deg_to_rad(o_.lat_deg);
  g_mps2_ = o_.g_mps2 > 0 ? o_.g_mps2 : earth::normal_gravity_mps2(lat_rad_, o_.height_m);
  for (const std::string& r : p_.roles) has_power_role_ = has_power_role_ || r == "power";
  result_.outcome = "aborted";
  utc_at_start_ = std::chrono::system_clock::now();
  bench_s_at_start_ = in_.clock->now_s();
  Result<int64_t> imu = store_.imu(o_.imu_serial, o_.imu_model);
  Result<int64_t> bench = store_.bench(o_.bench_name, o_.bench_text);
  if (!imu || !bench) {
    result_.exit_code = 3;
    result_.reason = !imu ? imu.error().message : bench.error().message;
    return result_;
  }
  imu_id_ = *imu;
  db::RunInfo info{p_.name, p_.text, o_.bench_text, o_.software_version, o_.operator_name, *bench, imu_id_};
  Result<int64_t> run = store_.begin_run(info);
  if (!run) {
    result_.exit_code = 3;
    result_.reason = run.error().message;
    return result_;
  }
  run_id_ = *run;
  result_.run_id = run_id_;
  bench_id_ = *bench;
  for (const InstrumentRecord& i : o_.instruments) {
    const drivers::Identity& d = i.identity;
    Result<int64_t> id = store_.add_instrument(*bench, {i.role, d.model, d.serial, d.firmware, d.source}, run_id_);
    if (!id && store_fault_.empty()) store_fault_ = id.error().message;
    if (id && i.role == "imu") imu_instrument_id_ = *id;
  }
  progress_.steps = static_cast<int>(p_.steps.size());
  Status s = Status::success();
  if (in_.table && !in_.table->guarded()) {
    line("warning: the table has no host-loss stop (bench file watchdog: none): if ratebench dies, nothing stops it");
  }
  // A store that already failed (the instruments) is a fault before anything moves.
  if (!store_fault_.empty()) s = Error::fault("the store: " + store_fault_);
  if (s && !has_power_role_) s = begin_trial(std::nullopt);
  if (s) s = steps(p_.steps);
  if (s) {
    if (trial_id_) s = end_trial("complete");
    if (s && in_.table) s = in_.table->stop_all();
  }
  if (!s) {
    // The table comes to rest before anything is written or printed: a
    // closed pipe or a slow store must not stand between a fault and the stop.
    const Status at_rest = teardown();
    result_.exit_code = s.error().exit_code() == 1 ? 1 : 3;
    result_.reason = s.error().message;
    // A signal may also interrupt a call on the wire: the signal is the cause.
    if (o_.stop_requested && o_.stop_requested() && o_.stop_reason && !o_.stop_reason().empty() &&
        result_.reason.find(o_.stop_reason()) == std::string::npos) {
      result_.reason = stopped().message + " (" + result_.reason + ")";
    }
    if (!at_rest) result_.reason += "; " + at_rest.error().message;
    event("abort", result_.reason);
    result_.outcome = "aborted";
    if (Status closed = store_.end_run(run_id_, "aborted", result_.reason); !closed) {
      result_.exit_code = 3;
      result_.reason += "; the run could not be closed in the store: " + closed.error().message;
    }
    return result_;
  }
  // The store's vocabulary (docs/schema.md): fail when a limit failed.
  result_.outcome = result_.failed > 0 ? "fail" : "complete";
  result_.exit_code = result_.failed > 0 ? 1 : 0;
  if (Status closed = store_.end_run(run_id_, result_.outcome); !closed) {
    result_.exit_code = 3;
    result_.outcome = "aborted";
    result_.reason = "the run could not be closed in the store: " + closed.error().message;
  }
  return result_;
}

std::string Runner::bench_utc() const {
  const double since_s = in_.clock->now_s() - bench_s_at_start_;
  const auto t = utc_at_start_ + std::chrono::duration_cast<std::chrono::system_clock::duration>(
                                     std::chrono::duration<double>(since_s));
  return iso8601_utc(t);
}

Status Runner::teardown() {
  // A controlled stop of every axis, waiting (bounded) for rest; then the
  // streams and the trial are closed and the IMU switched off.
  Status stopped = in_.table ? in_.table->stop_all() : Status::success();
  if (stream_) (void)stream_->append(pending_), (void)stream_->flush();
  if (level_stream_) (void)level_stream_->flush();
  pending_.clear();
  level_stream_.reset();
  if (trial_id_) {
    (void)store_.end_trial(trial_id_, "aborted");
    trial_id_ = 0;
  }
  stream_.reset();
  if (in_.power && powered_) (void)in_.power->set(false);  // the teardown leaves the IMU off
  return stopped;
}

Error Runner::stopped() const {
  const std::string why = o_.stop_reason ? o_.stop_reason() : "";
  return Error::fault(why.empty() ? "stopped by the operator" : "stopped by " + why);
}

Status Runner::steps(const std::vector<Step>& list) {
  for (const Step& s : list) RB_CHECK(step(s));
  return Status::success();
}

Status Runner::step(const Step& s) {
  if (o_.stop_requested && o_.stop_requested()) return stopped();
  progress_.step = s.text;
  ++progress_.step_index;
  line("[" + fmt(in_.clock->now_s(), 6) + " s] " + s.text);
  Result<int64_t> id = store_.add_step(run_id_, trial_id_ ? std::optional<int64_t>(trial_id_) : std::nullopt,
                                       progress_.step_index, s.text, step_kind_name(s));
  Status st = std::visit([&](const auto& body) { return perform(s, body); }, s.body);
  if (id) {
    Status ended = store_.end_step(
        *id, st ? "done" : "failed",
        st ? "" : json{{"error", st.error().message}}.dump(-1, ' ', false, json::error_handler_t::replace));
    if (st && !ended) st = Error::fault(ended.error().message);
  } else if (st) {
    st = Error::fault(id.error().message);
  }
  if (st && !store_fault_.empty()) st = Error::fault(store_fault_);
  return st;
}

Status Runner::perform(const Step&, const HomeStep& h) {
  RB_CHECK(in_.table->home(h.axis));
  in_.clock->sleep_for_s(0.05);
  return wait(
      in_.clock->now_s() + h.timeout_s,
      [&] { return axis_is(h.axis, [](const TableAxisState& a) { return a.flags.homed && a.flags.in_position; }); },
      "homing");
}

Status Runner::perform(const Step& s, const MoveStep& m) {
  if (!m.label.empty()) return recorded_move(s, m);
  drivers::MotionSupervisor* t = in_.table;
  RB_TRY(start, t->state(m.axis));
  const double target = m.to_deg ? *m.to_deg : start.position_deg + *m.by_deg;
  RB_CHECK(m.to_deg ? t->move_absolute(m.axis, *m.to_deg, m.rate_degps, m.accel_degps2)
                    : t->move_relative(m.axis, *m.by_deg, m.rate_degps, m.accel_degps2));
  double end_deg = target;
  in_.clock->sleep_for_s(0.05);
  RB_CHECK(wait(
      in_.clock->now_s() + m.timeout_s,
      [&] {
        Result<TableAxisState> a = t->state(m.axis);
        if (a) end_deg = a->position_deg;
        return a && a->flags.in_position;
      },
      "the move"));
  // A move the controller cut short (a watchdog, a fault cleared) is not done.
  if (std::abs(end_deg - target) > 0.01) {
    RB_CHECK(watch_table());  // the cause, when the controller says it (an interlock, a fault)
    return Error::fault(s.where + ": the move stopped at " + fmt(end_deg, 7) + " deg, not at its target " +
                        fmt(target, 7) + " deg");
  }
  return Status::success();
}

Status Runner::perform(const Step&, const RateStep& r) {
  RB_CHECK(in_.table->constant_rate(r.axis, r.rate_degps, r.accel_degps2));
  return wait(
      in_.clock->now_s() + kStepTimeout_s,
      [&] { return axis_is(r.axis, [](const TableAxisState& a) { return a.flags.at_rate; }); }, "reaching rate");
}

Status Runner::perform(const Step&, const StopStep& st) {
  for (int k = 0; k < in_.table->axes(); ++k) {
    if (!st.axis || *st.axis == k) RB_CHECK(in_.table->stop(k));
  }
  return wait(
      in_.clock->now_s() + kStepTimeout_s,
      [&] { return all_axes([](const TableAxisState& a) { return !a.flags.moving; }); }, "stopping");
}

Status Runner::perform(const Step& s, const GroupStep& g) {
  int n = 0;
  for (const std::vector<Step>& body : g.bodies) {
    ++n;
    for (int attempt = 0;; ++attempt) {
      line("  " + s.text + ": " + std::to_string(n) + " of " + std::to_string(g.bodies.size()) +
           (attempt ? " (retry " + std::to_string(attempt) + ")" : ""));
      Status st = steps(body);
      if (st) break;
      const bool stop = o_.stop_requested && o_.stop_requested();
      if (attempt >= g.retry || stop || st.error().exit_code() != 3) return st;
      // Start the group again from a known state: the table at rest first.
      if (in_.table) {
        if (Status rest = in_.table->stop_all(); !rest) return rest;
      }
      if (st.error().motion_fault) {
        // An interlock, an e-stop, a controller fault or a tripped watchdog
        // needs a person: no retry without an acknowledgement (--yes aborts).
        const std::string ask =
            s.where + ": " + st.error().message + ". The table is at rest. Clear the cause, then acknowledge to retry";
        if (!o_.ask || !o_.ask(ask, "")) return st;
        event("acknowledged", ask);
        if (in_.table) RB_CHECK(in_.table->acknowledge());
      }
      event("retry", s.where + ": " + st.error().message);
      if (trial_id_) RB_CHECK(end_trial("aborted"));
      if (in_.power && powered_) {
        RB_CHECK(in_.power->set(false));
        powered_ = false;
        power_off_at_s_ = in_.clock->now_s();
      }
      if (!has_power_role_) RB_CHECK(begin_trial(std::nullopt));
    }
  }
  return Status::success();
}

Status Runner::begin_trial(std::optional<double> off_before_s) {
  db::TrialInfo t;
  t.run_id = run_id_;
  t.imu_id = imu_id_;
  t.seq = ++trial_seq_;
  // The bench's time of the turn-on: on the simulated lab, simulated time.
  t.power_on_utc = bench_utc();
  t.off_before_s = off_before_s;
  t.source = "live";
  t.simulated = o_.simulated;
  json header;
  header["comments"] = json::array({"recorded by ratebench run " + p_.name});
  char lat[32];
  std::snprintf(lat, sizeof lat, "%.8f", o_.lat_deg);
  header["metadata"] = json::array(
      {json::array({"lat_deg", lat}), json::array({"procedure", p_.name}), json::array({"imu", o_.imu_serial})});
  t.header_json = header.dump();
  RB_TRY(id, store_.begin_trial(t));
  trial_id_ = id;
  progress_.trial = trial_seq_;
  RB_TRY(w, store_.open_stream(trial_id_, "log",
                               {Column::t, Column::gx, Column::gy, Column::gz, Column::ax, Column::ay, Column::az,
                                Column::temp_c, Column::table_deg, Column::pos},
                               0.0));
  stream_.emplace(std::move(w));
  if (in_.level) {  // the level's readings during records, as their own stream
    RB_TRY(lw, store_.open_stream(trial_id_, "level", {Column::t, Column::level_x_deg, Column::level_y_deg}, 1.0));
    level_stream_.emplace(std::move(lw));
  }
  window_.clear();
  window_label_.clear();
  table_readings_.clear();
  next_reading_ = 0;
  record_axes_.clear();
  window_open_ = false;
  last_sample_t_ = -1e300;  // a new turn-on's stamps start afresh
  // Behind a power relay the IMU was restarted before its power came on
  // (perform(PowerStep)), so its first bytes, the identification, are kept.
  if (in_.imu && !has_power_role_) in_.imu->restart();
  ++result_.trials;
  return Status::success();
}

Status Runner::end_trial(const std::string& state) {
  if (!trial_id_) return Status::success();
  RB_CHECK(pump());
  if (stream_) {
    RB_CHECK(stream_->append(pending_));
    pending_.clear();
    RB_CHECK(stream_->flush());
  }
  stream_.reset();
  if (level_stream_) RB_CHECK(level_stream_->flush());
  level_stream_.reset();
  RB_CHECK(store_.end_trial(trial_id_, state));
  trial_id_ = 0;
  // Keep the window's capacity for the next trial, and give freed heap back
  // to the system: a campaign's resident size stays flat.
  window_.clear();
  window_label_.clear();
  table_readings_.clear();
  next_reading_ = 0;
  record_axes_.clear();
  malloc_trim(0);
  return Status::success();
}

Status Runner::perform(const Step&, const PowerStep& pw) {
  drivers::PowerSwitch* p = in_.power;
  if (pw.action == PowerAction::kOff || pw.action == PowerAction::kCycle) {
    if (trial_id_) RB_CHECK(end_trial("complete"));
    RB_CHECK(p->set(false));
    powered_ = false;
    power_off_at_s_ = in_.clock->now_s();
    if (pw.action == PowerAction::kOff) return Status::success();
    RB_CHECK(wait(in_.clock->now_s() + pw.off_s));
  }
  const std::optional<double> off_before =
      power_off_at_s_ >= 0 ? std::optional<double>(in_.clock->now_s() - power_off_at_s_) : std::nullopt;
  // A new time base before the power comes on: nothing of the new turn-on
  // (its identification first) is flushed, and nothing of the last is left.
  if (in_.imu) in_.imu->restart();
  RB_CHECK(p->set(true));
  powered_ = true;
  return begin_trial(off_before);
}

Status Runner::perform(const Step& s, const SettleStep& st) {
  const double t0 = in_.clock->now_s();
  RB_CHECK(wait(t0 + st.time_s));
  if (st.until == SettleStep::Until::kInPosition) {
    RB_CHECK(wait(
        in_.clock->now_s() + st.timeout_s,
        [&] { return all_axes([](const TableAxisState& a) { return a.flags.in_position; }); }, "in-position"));
  }
  if (st.until == SettleStep::Until::kLevelStable) {
    // Stable: three readings a second apart within the tolerance.
    std::vector<LevelSample> last;
    const double until = in_.clock->now_s() + st.timeout_s;
    double spread = NAN;
    int readings = 0;
    for (;;) {
      RB_TRY(r, in_.level->read());
      ++readings;
      last.push_back(r);
      if (last.size() > 3) last.erase(last.begin());
      if (last.size() == 3) {
        spread = 0.0;
        for (const LevelSample& a : last) {
          spread = std::max(
              {spread, std::abs(a.tilt_x_deg - last[0].tilt_x_deg), std::abs(a.tilt_y_deg - last[0].tilt_y_deg)});
        }
        if (spread <= st.level_tolerance_deg) break;
      }
      if (in_.clock->now_s() > until)
        return Error::fault(s.where + ": the level did not settle within " + fmt(st.timeout_s) + " s (" +
                            std::to_string(readings) + " readings; the last three " + fmt(spread) +
                            " deg apart, tolerance " + fmt(st.level_tolerance_deg) + " deg)");
      RB_CHECK(wait(in_.clock->now_s() + 1.0));
    }
  }
  return Status::success();
}

// A labelled move is recorded from rest to rest: a fresh reading of the
// table before it starts and after it has stopped (the turn's angle is the
// moving axis's encoder change), the IMU's samples of the move labelled.
Status Runner::recorded_move(const Step& s, const MoveStep& m) {
  RB_CHECK(begin_record(m.label));
  RB_CHECK(watch_table());
  MoveStep plain = m;
  plain.label.clear();
  Status st = perform(s, plain);
  if (st) st = wait(in_.clock->now_s() + 0.5);  // at rest: the last samples and the encoder after the stop
  if (st) st = watch_table();
  st = end_record(s, st, 0.0);
  if (st) record_axes_.push_back({record_begin_, record_end_, m.axis});
  return st;
}

Status Runner::begin_record(const std::string& label) {
  RB_CHECK(pump());  // what came before belongs to the gap before the record
  if (!window_open_) {
    window_.clear();
    window_label_.clear();
    table_readings_.clear();
    next_reading_ = 0;
    record_axes_.clear();
    window_table_deg_.clear();
    window_open_ = true;
    const drivers::ImuHealth h = in_.imu->health();
    window_lost_frames_ = h.counter_gaps;
  }
  label_ = label;
  recording_ = true;
  record_t0_ = in_.clock->now_s();
  record_t1_ = std::numeric_limits<double>::infinity();
  record_has_samples_ = false;
  record_begin_ = record_end_ = window_.size();
  level_x_.clear();
  level_y_.clear();
  return Status::success();
}

Status Runner::end_record(const Step& s, Status st, double duration_s) {
  if (st) {
    // The record ends now; its last samples may still be on their way.
    record_t1_ = in_.clock->now_s();
    if (imu_live()) {
      // 10 s of bench time and 5 s of wall time: a fast simulated clock
      // runs through bench seconds while a slow build delivers.
      const auto wall0 = std::chrono::steady_clock::now();
      bool arrived = false;
      st = wait(record_t1_ + 3600.0, [&] {
        arrived = last_sample_t_ >= record_t1_;
        return arrived || (in_.clock->now_s() > record_t1_ + kSampleDelivery_s &&
                           std::chrono::steady_clock::now() - wall0 > std::chrono::seconds(5));
      });
      if (st && !arrived) {
        st = Error::fault(s.where + ": the IMU's samples up to the record's end did not arrive within " +
                          fmt(kSampleDelivery_s) + " s");
      }
    }
  }
  recording_ = false;
  label_.clear();
  if (!record_has_samples_) record_begin_ = record_end_ = window_.size();
  RB_CHECK(st);
  if (!record_has_samples_) {
    return Error::fault(s.where + ": no IMU samples in " +
                        (duration_s > 0 ? fmt(duration_s) + " s" : std::string("the recorded move")));
  }
  return Status::success();
}

Status Runner::perform(const Step& s, const RecordStep& r) {
  RB_CHECK(begin_record(r.label));
  return end_record(s, wait(in_.clock->now_s() + r.duration_s), r.duration_s);
}

Status Runner::perform(const Step& s, const PromptStep& pr) {
  line("PROMPT: " + pr.message + (pr.image.empty() ? "" : " (see " + pr.image + ")"));
  if (!pr.mount.empty() && o_.remount) {
    if (!o_.remount(pr.mount)) return Error::fault(s.where + ": could not remount the IMU with " + pr.mount + " up");
    event("prompt", "remounted with " + pr.mount + " up by the simulated lab");
    return Status::success();
  }
  if (o_.ask) {
    if (!o_.ask(pr.message, pr.image)) return Error::fault("the operator declined: " + pr.message);
    return Status::success();
  }
  if (o_.yes && !pr.needs_answer) {
    event("prompt", "answered by --yes: " + pr.message);
    return Status::success();
  }
  return Error::fault(s.where + ": the prompt \"" + pr.message + "\" needs an operator" +
                      (pr.needs_answer ? " (--yes cannot answer it)" : " (or --yes)"));
}

bool Runner::imu_live() const { return in_.imu && trial_id_ && !(has_power_role_ && !powered_); }

Status Runner::pump() {
  if (!imu_live()) return Status::success();
  batch_.clear();
  RB_TRY(n, in_.imu->poll(batch_, 1 << 16));
  (void)n;
  RB_CHECK(check_imu_identity());
  int label_index = -1;
  if (recording_ && !label_.empty()) {
    for (size_t i = 0; i < labels_.size(); ++i) {
      if (labels_[i] == label_) label_index = static_cast<int>(i);
    }
    if (label_index < 0) labels_.push_back(label_), label_index = static_cast<int>(labels_.size()) - 1;
  }
  const int32_t pos = recording_ && !label_.empty() ? pending_.intern_label(label_) : -1;
  for (const ImuSample& s : batch_) {
    // In the record by its own stamp, not by when it arrived.
    const bool in_record = recording_ && s.t_s >= record_t0_ && s.t_s <= record_t1_;
    log::append_imu_sample(pending_, s);
    pending_[Column::table_deg].push_back(table_deg_);
    pending_.pos.push_back(in_record ? pos : -1);
    if (window_open_) {
      for (; next_reading_ < table_readings_.size() && table_readings_[next_reading_].t_s <= s.t_s; ++next_reading_)
        table_readings_[next_reading_].at = window_.size();
      if (in_record) {
        if (!record_has_samples_) record_begin_ = window_.size(), record_has_samples_ = true;
        record_end_ = window_.size() + 1;
      }
      window_.push_back(s);
      window_label_.push_back(in_record ? label_index : -1);
      window_table_deg_.push_back(table_deg_);
    }
    last_sample_t_ = s.t_s;
  }
  if (pending_.rows() >= 2048) {
    RB_CHECK(stream_->append(pending_));
    pending_.clear();
  }
  return Status::success();
}

// A unit identifies itself at power-on, before its first frame: the first
// time it does, its row takes what it said; every power-on's serial must be
// the run's, or the trial would be another unit's history.
Status Runner::check_imu_identity() {
  if (imu_identity_checked_ == trial_seq_) return Status::success();
  const std::optional<drivers::Identity> id = in_.imu->identified_since_restart();
  if (!id) return Status::success();
  imu_identity_checked_ = trial_seq_;
  if (id->serial != o_.imu_serial) {
    return Error::fault("the IMU identified itself at power-on as " + id->model + " serial \"" + id->serial +
                        "\" (firmware " + id->firmware + "), but this run is for --imu \"" + o_.imu_serial +
                        "\": mount that unit or give its serial; nothing of this turn-on is recorded");
  }
  if (imu_recorded_ && imu_recorded_->model == id->model && imu_recorded_->firmware == id->firmware) {
    return Status::success();
  }
  const db::InstrumentRow row{"imu", id->model, id->serial, id->firmware, id->source};
  if (!imu_recorded_ && imu_instrument_id_ > 0) {
    RB_CHECK(store_.update_instrument(imu_instrument_id_, row));
  } else {
    RB_TRY(added, store_.add_instrument(bench_id_, row, run_id_));  // it changed between turn-ons
    imu_instrument_id_ = added;
  }
  RB_TRY(imu, store_.imu(o_.imu_serial, id->model));  // the unit's model, as it says it
  (void)imu;
  imu_recorded_ = *id;
  line("the IMU identified itself: " + id->model + " serial " + id->serial + " firmware " + id->firmware);
  return Status::success();
}

bool Runner::axis_is(int k, const std::function<bool(const TableAxisState&)>& ok) {
  Result<TableAxisState> a = in_.table->state(k);
  return a && ok(*a);
}

bool Runner::all_axes(const std::function<bool(const TableAxisState&)>& ok) {
  for (int k = 0; k < in_.table->axes(); ++k) {
    if (!axis_is(k, ok)) return false;
  }
  return true;
}

Status Runner::watch_table() {
  if (!in_.table) return Status::success();
  TableReading reading{in_.clock->now_s(), SIZE_MAX, {}, {}};
  for (int k = 0; k < in_.table->axes(); ++k) {
    RB_TRY(st, in_.table->state(k));
    if (k == 0) table_deg_ = st.position_deg;
    RB_CHECK(drivers::check_axis_flags(k, st));
    reading.rate_degps.push_back(st.rate_degps);
    reading.position_deg.push_back(st.position_deg);
  }
  if (recording_ && window_open_) table_readings_.push_back(std::move(reading));
  return in_.table->keep_alive();  // the supervisor's watchdog feed is healthy
}

Status Runner::wait(double t_end_s, const std::function<bool()>& done, const char* what) {
  for (;;) {
    const double now = in_.clock->now_s();
    if (o_.stop_requested && o_.stop_requested()) return stopped();
    RB_CHECK(pump());
    if (now - last_watch_s_ >= 0.25) {
      RB_CHECK(watch_table());
      last_watch_s_ = now;
    }
    if (recording_ && in_.level && now - last_level_s_ >= 1.0) {
      RB_TRY(l, in_.level->read());
      level_x_.push_back(l.tilt_x_deg);
      level_y_.push_back(l.tilt_y_deg);
      if (level_stream_) {
        log::LogData row;
        row[Column::t].push_back(l.t_s);
        row[Column::level_x_deg].push_back(l.tilt_x_deg);
        row[Column::level_y_deg].push_back(l.tilt_y_deg);
        RB_CHECK(level_stream_->append(row));
      }
      progress_.have_level = true;
      progress_.level_x_deg = l.tilt_x_deg;
      progress_.level_y_deg = l.tilt_y_deg;
      last_level_s_ = now;
    }
    if (o_.on_progress && std::chrono::steady_clock::now() - last_progress_ > std::chrono::milliseconds(500)) {
      last_progress_ = std::chrono::steady_clock::now();
      progress_.bench_s = now;
      progress_.left_s = std::max(0.0, t_end_s - now);
      progress_.table_deg = table_deg_;
      if (in_.imu) progress_.imu = in_.imu->health();
      o_.on_progress(progress_);
    }
    if (done && done()) return Status::success();
    if (now >= t_end_s) {
      if (!done) return Status::success();
      return Error::fault(std::string("timed out waiting for ") + (what ? what : "the step"));
    }
    in_.clock->sleep_for_s(std::min(0.02, std::max(0.0, t_end_s - now)));
  }
}

Status Runner::measurement(const std::string& name, const std::string& unit, double value, std::optional<double> sigma,
                           const Output* o, double upper_bound) {
  db::Measurement m;
  m.trial_id = trial_id_;
  m.name = name;
  m.value = value;
  m.unit = unit;
  // A sigma of 0 (constant, quantised readings) or not a number is undetermined: stored as none.
  m.sigma = sigma && std::isfinite(*sigma) && *sigma > 0.0 ? sigma : std::nullopt;
  m.estimator = "ratebench run";
  m.estimator_version = kEstimatorVersion;
  m.verdict = "INFO";
  if (o && o->pass) {
    m.lo = o->pass->lo;
    m.hi = o->pass->hi;
  }
  if (!std::isfinite(value) && std::isfinite(upper_bound)) {
    // Undetermined, but bounded: the quantity (a noise coefficient, never
    // negative) lies in [0, bound]. That proves a limit only when the whole
    // of it is inside the band; otherwise the record cannot tell: neither
    // PASS nor FAIL.
    m.value = std::numeric_limits<double>::quiet_NaN();
    m.sigma.reset();
    m.upper_bound = upper_bound;
    const bool limited = o && o->pass && !o->circular;
    const bool proven = limited && o->within(*o->pass, 0.0) && o->within(*o->pass, upper_bound);
    const bool below = limited && upper_bound < o->pass->lo && (!o->marginal || upper_bound < o->marginal->lo);
    m.verdict = proven ? "PASS" : below ? "FAIL" : "UNRESOLVED";
    m.reason = "not resolved by this record: at most " + fmt(upper_bound, 4) + " " + unit +
               (proven    ? ", within the limit"
                : below   ? ", below the limit"
                : limited ? ", which does not decide the limit"
                          : "");
    if (limited) (proven ? result_.passed : below ? result_.failed : result_.unresolved)++;
  } else if (!std::isfinite(value)) {
    // Stored as a FAIL with its reason; never a pass, and never lost.
    m.verdict = "FAIL";
    m.reason = "the estimator gave a non-finite value (" + fmt(value) + ")";
    ++result_.failed;
  } else if (o && o->pass) {
    const bool pass = o->within(*o->pass, value);
    const bool marginal = !pass && o->marginal && o->within(*o->marginal, value);
    m.verdict = pass ? "PASS" : marginal ? "MARGINAL" : "FAIL";
    (pass ? result_.passed : marginal ? result_.marginal : result_.failed)++;
  }
  RB_TRY(id, store_.add_measurement(m));
  (void)id;
  line("  " + name + " = " + (m.upper_bound ? "< " + fmt(*m.upper_bound, 6) : fmt(value, 6)) + " " + unit +
       (m.sigma ? " (1-sigma " + fmt(*m.sigma, 3) + ")" : "") + "  " + m.verdict +
       (m.lo ? " [" + fmt(*m.lo) + ", " + fmt(*m.hi) + "]" : "") + (m.reason.empty() ? "" : ": " + m.reason));
  return Status::success();
}

// The calibration file of a positions estimate (YAML; docs/procedures.md).
Status Runner::write_calibration(const Step& s, const EstimateStep& est, const estimation::PositionsResult& a) {
  // A relative calibration path is taken from the store's folder: a run's output lands beside its store.
  const std::string& db = store_.path();
  const size_t slash = db.rfind('/');
  const std::string cal_path = est.calibration_file.front() == '/' || slash == std::string::npos
                                   ? est.calibration_file
                                   : db.substr(0, slash + 1) + est.calibration_file;
  std::ofstream out(cal_path);
  // YAML's not-a-number for a sigma the data left undetermined (never written as 0).
  const auto num = [](double v) { return std::isfinite(v) ? format_g(v, 12) : std::string(".nan"); };
  const auto triad = [&out, &num](const char* name, const estimation::TriadCalibration& c, const char* unit) {
    out << name << ":\n  # corrected = matrix * (raw - bias); bias in " << unit << "\n  bias: [" << c.bias[0] << ", "
        << c.bias[1] << ", " << c.bias[2] << "]\n  bias_sigma: [" << num(c.sigma_bias[0]) << ", "
        << num(c.sigma_bias[1]) << ", " << num(c.sigma_bias[2]) << "]\n  matrix:\n";
    for (int i = 0; i < 3; ++i) {
      out << "    - [" << c.matrix(i, 0) << ", " << c.matrix(i, 1) << ", " << c.matrix(i, 2) << "]\n";
    }
    out << "  matrix_sigma:\n";
    for (int i = 0; i < 3; ++i) {
      out << "    - [" << num(c.sigma_matrix(i, 0)) << ", " << num(c.sigma_matrix(i, 1)) << ", "
          << num(c.sigma_matrix(i, 2)) << "]\n";
    }
    // The full covariance, so that a user can propagate the uncertainty
    // (the sigmas above are the roots of its diagonal).
    if (c.covariance) {
      out << "  # covariance of [bias_x, bias_y, bias_z, matrix_00, matrix_01, matrix_02, matrix_10, matrix_11,\n"
             "  #   matrix_12, matrix_20, matrix_21, matrix_22] (matrix row-major), units of bias and matrix\n"
             "  covariance:\n";
      for (int i = 0; i < 12; ++i) {
        out << "    - [";
        for (int k = 0; k < 12; ++k) out << (k ? ", " : "") << num((*c.covariance)(i, k));
        out << "]\n";
      }
      // How well the covariance is known: e / sigma is Student t with these
      // degrees of freedom, e' C^-1 e is 12 F(12, dof); at most 1e6, which
      // stands for infinite (the normal and chi-square), as in the JSON.
      out << "  # effective degrees of freedom of the covariance (Satterthwaite): of the twelve together\n"
             "  covariance_dof: "
          << format_g(c.dof_written(), 4)
          << "\n  # and of each parameter, in the covariance's order\n  covariance_dof_params: [";
      const std::array<double, 12> dof = c.dof_params_written();
      for (int k = 0; k < 12; ++k) out << (k ? ", " : "") << format_g(dof[k], 4);
      out << "]\n";
    }
  };
  out.precision(12);
  out << "# IMU calibration from ratebench run " << p_.name << " (run " << run_id_ << ", trial " << trial_id_
      << ")\nimu: " << o_.imu_serial << "\n";
  triad("accel", a.accel, "m/s^2");
  if (a.gyro.fitted) triad("gyro", a.gyro, "rad/s");
  if (!out) return Error::bad_input(s.where + ": cannot write " + cal_path);
  event("calibration", "written to " + cal_path);
  return Status::success();
}

Status Runner::perform(const Step& s, const EstimateStep& est) {
  RB_CHECK(pump());
  if (record_end_ <= record_begin_ || window_.empty())
    return Error::bad_input(s.where + ": nothing recorded to estimate from");
  // A frame lost inside the window biases whatever integrates over it: a
  // fault (a group with retry records the trial again), not an estimate.
  if (const uint64_t gaps = in_.imu ? in_.imu->health().counter_gaps : 0; gaps > window_lost_frames_) {
    window_open_ = false;
    return Error::fault(s.where + ": the IMU lost " + std::to_string(gaps - window_lost_frames_) +
                        " frame(s) inside the estimate's window (its counter shows the gap)");
  }
  const std::span<const ImuSample> last(window_.data() + record_begin_, record_end_ - record_begin_);
  const std::span<const ImuSample> all(window_.data(), record_end_);
  const std::span<const int32_t> all_labels(window_label_.data(), record_end_);
  // key -> value, sigma in the estimator's SI unit (method_outputs.h converts to the stored unit)
  std::map<std::string, std::pair<double, std::optional<double>>> r;
  std::map<std::string, double> bound;  // key -> upper bound (SI) of a value the record does not resolve (NaN in r)
  std::map<std::string, std::string> undetermined;  // key -> why the record cannot determine it (absent from r)
  const auto triad = [&r](const std::string& prefix, const Eigen::Vector3d& v, const Eigen::Vector3d& sigma) {
    for (int i = 0; i < 3; ++i) r[prefix + "xyz"[i]] = {v[i], sigma[i]};
  };
  if (est.method == "static" || est.method == "leveling") {
    const estimation::TriadMean w = estimation::triad_mean(last, true), f = estimation::triad_mean(last, false);
    triad("gyro_", w.mean, w.sigma_mean);
    triad("accel_", f.mean, f.sigma_mean);
    std::vector<double> temp(last.size());
    for (size_t k = 0; k < last.size(); ++k) temp[k] = last[k].temp_c;
    const estimation::SeriesMean t = estimation::series_mean(temp);
    r["temp"] = {t.mean, t.sigma_mean};
    const estimation::Leveling lv = estimation::level_from_accel(f.mean, f.sigma_mean);
    r["roll"] = {lv.roll_rad, lv.sigma_roll_rad};
    r["pitch"] = {lv.pitch_rad, lv.sigma_pitch_rad};
    if (!level_x_.empty()) {
      const estimation::SeriesMean x = estimation::series_mean(level_x_), y = estimation::series_mean(level_y_);
      r["level_x"] = {x.mean, x.sigma_mean};
      r["level_y"] = {y.mean, y.sigma_mean};
    }
  } else if (est.method == "align") {
    estimation::FineAlignmentOptions fo;
    fo.lat_rad = lat_rad_;
    fo.g_mps2 = g_mps2_;
    fo.base = est.base == "static"      ? estimation::AlignBase::kStatic
              : est.base == "disturbed" ? estimation::AlignBase::kDisturbed
                                        : estimation::AlignBase::kAuto;
    if (est.gyro_bias == "rotation") {
      if (rotation_bias_trial_ != trial_id_) {
        return Error::bad_input(s.where + ": gyro_bias: rotation needs a rotation estimate earlier in the same trial");
      }
      if (rotation_bias_) {
        fo.gyro_bias_given_radps = rotation_bias_->first;
        fo.gyro_bias_given_sigma_radps = rotation_bias_->second;
        event("estimate", s.where + ": gyro biases from the rotation estimate earlier in this trial");
      } else {
        // A rejected rotation's biases would pull the azimuth by their error
        // unseen: the filter keeps its prior (and its wide yaw sigma) instead.
        event("estimate", s.where + ": gyro biases not taken from the rotation estimate (" + rotation_bias_refused_ +
                              "); the filter uses its prior");
      }
    }
    // The bench file's drift figures for the filter's Gauss-Markov states
    // (the record cannot resolve them; white noise it measures itself),
    // else the filter's defaults; the event says which, per triad.
    const bool gyro_gm = std::isfinite(o_.gyro_noise.gm_sigma_degph);
    if (gyro_gm) {
      fo.gyro_gm_sigma_radps = units::degph_to_radps(o_.gyro_noise.gm_sigma_degph);
      fo.gyro_gm_tau_s = o_.gyro_noise.gm_tau_s;
    }
    if (o_.accel_noise.given()) {
      fo.accel_gm_sigma_mps2 = units::ug_to_mps2(o_.accel_noise.gm_sigma_ug);
      fo.accel_gm_tau_s = o_.accel_noise.gm_tau_s;
    }
    const auto source = [](bool given, const std::string& where) {
      return given ? "from the bench file (" + where + ")" : std::string("not given (the filter's defaults)");
    };
    char used[160];
    std::snprintf(used, sizeof used, "; used %.3g deg/h at %.4g s, %.3g ug at %.4g s",
                  units::radps_to_degph(fo.gyro_gm_sigma_radps), fo.gyro_gm_tau_s,
                  fo.accel_gm_sigma_mps2 / units::ug_to_mps2(1.0), fo.accel_gm_tau_s);
    event("estimate", s.where + ": align: gyro drift figures " + source(gyro_gm, o_.gyro_noise.where) +
                          ", accelerometer drift figures " + source(o_.accel_noise.given(), o_.accel_noise.where) +
                          used);
    RB_TRY(a, estimation::fine_align(last, fo));
    r["roll"] = {a.euler.roll_rad, a.sigma_rad[0]};
    r["pitch"] = {a.euler.pitch_rad, a.sigma_rad[1]};
    r["yaw"] = {a.euler.yaw_rad, a.sigma_rad[2]};
    r["sigma_yaw"] = {a.sigma_rad[2], {}};
    r["sigma_roll_bias_limited"] = {a.sigma_tilt_bias_limited_rad[0], {}};
    r["sigma_pitch_bias_limited"] = {a.sigma_tilt_bias_limited_rad[1], {}};
    r["sigma_yaw_data_limited"] = {a.sigma_yaw_data_limited_rad, {}};
    r["sigma_yaw_bias_limited"] = {a.sigma_yaw_bias_limited_rad, {}};
    r["yaw_floor"] = {a.yaw_floor_rad, {}};
    r["yaw_limited_by_data"] = {a.yaw_limited_by == "data" ? 1.0 : 0.0, {}};
    r["gyrocompass_feasible"] = {a.gyrocompass_feasible ? 1.0 : 0.0, {}};
    triad("gyro_bias_", a.gyro_bias_radps, a.sigma_gyro_bias_radps);
  } else if (est.method == "rotation") {
    estimation::RotationOptions ro;
    ro.lat_rad = lat_rad_;
    // The gyro noise figures put the drift between the periods into the
    // sigmas and the test: the step's, else the bench file's, else none
    // (the estimator then resolves what the periods can).
    ro.noise = gyro_noise_figures(s, est, "rotation");
    // The table's encoder gives each turn independently of the gyros.
    const std::span<const double> table =
        in_.table ? std::span<const double>(window_table_deg_.data(), record_end_) : std::span<const double>();
    RB_TRY(a, estimation::rotation_method(all, ro, table));
    const estimation::RotationEstimate& e = a.least_squares;
    rotation_bias_.reset();
    rotation_bias_trial_ = trial_id_;
    if (!a.test.usable) {
      rotation_bias_refused_ = "its test found the record not usable (chi^2 " + fmt(a.test.chi2, 4) + " on " +
                               std::to_string(a.test.dof) + " dof, p = " + fmt(a.test.p_value, 3) + ")";
    } else if (!(e.sigma_gyro_bias_radps.allFinite() && e.sigma_gyro_bias_radps.minCoeff() > 0.0)) {
      rotation_bias_refused_ = "its bias sigmas are undetermined";
    } else {
      rotation_bias_.emplace(e.gyro_bias_radps, e.sigma_gyro_bias_radps);
    }
    r["azimuth"] = {e.azimuth_rad, e.sigma_azimuth_rad};
    r["sigma_azimuth"] = {e.sigma_azimuth_rad, {}};
    r["rotation"] = {e.rotation_rad, e.sigma_rotation_rad};
    triad("gyro_bias_", e.gyro_bias_radps, e.sigma_gyro_bias_radps);
    // The paper's Eq. 22 gaps, for reference; the calibrated test decides.
    r["check_rotation"] = {a.checks.rotation_gap_rad(), {}};
    r["check_azimuth"] = {a.checks.azimuth_gap_rad(), {}};
    r["check_p_value"] = {a.test.p_value, {}};
    r["check_chi2"] = {a.test.chi2, {}};
    r["check_dof"] = {static_cast<double>(a.test.dof), {}};
    r["usable"] = {a.test.usable ? 1.0 : 0.0, {}};
  } else if (est.method == "positions") {
    const estimation::PositionSegments segs = estimation::position_segments(all_labels, labels_);
    if (segs.bad) {
      return Error::bad_input(s.where + ": record label \"" + labels_[static_cast<size_t>(segs.bad->id)] +
                              "\" is not a position label");
    }
    estimation::PositionsOptions po;
    po.g_mps2 = g_mps2_;
    po.lat_rad = lat_rad_;
    if (est.heading_deg) po.heading_rad = units::deg_to_rad(*est.heading_deg);
    // Each recorded move's own axis's encoder, read at rest before and
    // after it and every quarter second between (linear between readings),
    // NaN elsewhere: the turns' angles independent of the gyros.
    std::vector<double> table(record_end_, std::numeric_limits<double>::quiet_NaN());
    for (const RecordedMove& mv : record_axes_) {
      if (mv.end > record_end_ || mv.end <= mv.begin) continue;
      std::vector<std::pair<double, double>> at_deg;  // (window index, angle)
      for (const TableReading& tr : table_readings_) {
        if (tr.at < mv.begin || tr.at > mv.end || tr.position_deg.size() <= static_cast<size_t>(mv.axis)) continue;
        const double deg = tr.position_deg[static_cast<size_t>(mv.axis)];
        if (!at_deg.empty() && at_deg.back().first == static_cast<double>(tr.at))
          at_deg.back().second = deg;  // no sample between: the later reading
        else
          at_deg.emplace_back(static_cast<double>(tr.at), deg);
      }
      if (at_deg.empty()) continue;
      size_t j = 0;
      for (size_t k = mv.begin > 0 ? mv.begin - 1 : 0; k < mv.end; ++k) {
        const double x = static_cast<double>(k);
        while (j + 1 < at_deg.size() && at_deg[j + 1].first <= x) ++j;
        if (x <= at_deg.front().first) {
          table[k] = at_deg.front().second;
        } else if (j + 1 >= at_deg.size()) {
          table[k] = at_deg.back().second;
        } else {
          const auto& [x0, y0] = at_deg[j];
          const auto& [x1, y1] = at_deg[j + 1];
          table[k] = y0 + (y1 - y0) * (x - x0) / (x1 - x0);
        }
      }
    }
    RB_TRY(a, estimation::multipos_known_orientations(all, segs.segments, po, table));
    triad("accel_bias_", a.accel.bias, a.accel.sigma_bias);
    triad("accel_scale_", a.accel.error_matrix().diagonal(), a.accel.sigma_matrix.diagonal());
    if (a.gyro.fitted) {
      triad("gyro_bias_", a.gyro.bias, a.gyro.sigma_bias);
      const Eigen::Matrix3d K = a.gyro.error_matrix();
      triad("gyro_scale_", K.diagonal(), a.gyro.sigma_matrix.diagonal());
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          if (i != j) r[std::string("gyro_misalignment_") + "xyz"[i] + "xyz"[j]] = {K(i, j), a.gyro.sigma_matrix(i, j)};
    }
    for (const estimation::ChainHeading& h : a.headings) {
      if (h.source == estimation::ChainHeading::Source::kUndetermined)
        event("estimate", s.where + ": positions: heading of the chain from " + h.first_label + ": " + h.why);
    }
    if (!a.headings.empty() && a.headings[0].source != estimation::ChainHeading::Source::kUndetermined) {
      const estimation::ChainHeading& h = a.headings[0];
      r["heading"] = {h.heading_rad, h.sigma_heading_rad};
      if (std::isfinite(h.sigma_heading_rad)) r["sigma_heading"] = {h.sigma_heading_rad, {}};
    }
    if (!est.calibration_file.empty()) RB_CHECK(write_calibration(s, est, a));
  } else if (est.method == "rate") {
    // Per body axis (the label names it): the gyro of that axis against the
    // table's measured rate (the mean of its readings during the record, the
    // turning axis the fastest one) plus the earth's rate along that axis.
    std::vector<estimation::RateRecord> recs[3];
    struct Span {
      int axis;
      size_t begin, end;
      estimation::RateRecord rec;
    };
    std::vector<Span> spans;
    for (const estimation::LabelRun& run : estimation::label_runs(all_labels)) {
      if (run.id < 0) continue;
      const std::optional<estimation::RateLabel> l = estimation::parse_rate_label(labels_[static_cast<size_t>(run.id)]);
      if (!l) continue;
      estimation::RateRecord rec;
      rec.commanded_radps = units::deg_to_rad(l->rate_degps);
      // The record's span, one sample interval past its last sample (the
      // mean of n samples covers n intervals), for the drift between records.
      if (run.end > run.begin + 1) {
        const double t0 = window_[run.begin].t_s, t_last = window_[run.end - 1].t_s;
        rec.t_begin_s = t0;
        rec.t_end_s = t_last + (t_last - t0) / static_cast<double>(run.end - run.begin - 1);
      }
      std::vector<double> rate_sum, pos_sum;
      int readings = 0;
      for (const TableReading& tr : table_readings_) {
        if (tr.at < run.begin || tr.at > run.end) continue;
        if (rate_sum.empty()) rate_sum.assign(tr.rate_degps.size(), 0.0), pos_sum = rate_sum;
        for (size_t k = 0; k < tr.rate_degps.size() && k < rate_sum.size(); ++k) {
          rate_sum[k] += tr.rate_degps[k];
          pos_sum[k] += tr.position_deg[k];
        }
        ++readings;
      }
      if (readings > 0) {
        size_t turning = 0;
        for (size_t k = 1; k < rate_sum.size(); ++k)
          if (std::abs(rate_sum[k]) > std::abs(rate_sum[turning])) turning = k;
        std::vector<double> turning_degps;
        for (const TableReading& tr : table_readings_)
          if (tr.at >= run.begin && tr.at <= run.end && turning < tr.rate_degps.size())
            turning_degps.push_back(tr.rate_degps[turning]);
        const estimation::MeanStd m = estimation::mean_std(turning_degps);
        rec.table_radps = l->sign * units::deg_to_rad(m.mean);
        // The mean's sigma from the readings' scatter (none from one reading).
        if (m.n > 1) rec.sigma_table_radps = units::deg_to_rad(m.std / std::sqrt(static_cast<double>(m.n)));
        const double outer_rad = pos_sum.size() > 1 ? units::deg_to_rad(pos_sum[1] / readings) : 0.0;
        const std::optional<double> heading =
            est.heading_deg ? std::optional<double>(units::deg_to_rad(*est.heading_deg)) : std::nullopt;
        if (turning < 2) {
          if (const std::optional<double> e = estimation::earth_rate_along_table_axis_radps(
                  static_cast<int>(turning), turning == 0 ? outer_rad : 0.0, heading, lat_rad_))
            rec.earth_radps = l->sign * *e;
        }
      }
      spans.push_back({l->body_axis, run.begin, run.end, rec});
    }
    // The samples of each span, kept alive while the spans point at them.
    std::vector<std::vector<double>> samples(spans.size());
    for (size_t i = 0; i < spans.size(); ++i) {
      samples[i].resize(spans[i].end - spans[i].begin);
      for (size_t k = spans[i].begin; k < spans[i].end; ++k)
        samples[i][k - spans[i].begin] = window_[k].omega_b_radps[spans[i].axis];
      spans[i].rec.gyro_radps = samples[i];
      recs[spans[i].axis].push_back(spans[i].rec);
    }
    // The drift between the records from the unit's figures (the records
    // are too short to resolve it themselves).
    const estimation::RotationNoise drift = gyro_noise_figures(s, est, "rate");
    int fitted = 0;
    for (int a = 0; a < 3; ++a) {
      if (recs[a].empty()) continue;
      const std::string ax(1, "xyz"[a]);
      Result<estimation::RateScaleFit> fit = estimation::rate_test_axis(recs[a], drift, a);
      if (!fit) return Error::bad_input(s.where + ": axis " + ax + ": " + fit.error().message);
      if (fit->drift_source != "given")
        event("estimate", s.where + ": rate, axis " + ax + ": the drift between the records is not in the sigmas (" +
                              fit->drift_source + ")");
      ++fitted;
      r["scale_factor_" + ax] = {fit->scale_factor, fit->sigma_scale_factor};
      const std::string why = fit->undetermined.empty() ? "too few rates" : fit->undetermined;
      if (std::isfinite(fit->asymmetry))
        r["asymmetry_" + ax] = {fit->asymmetry, fit->sigma_asymmetry};
      else
        undetermined["asymmetry_" + ax] = why;
      if (std::isfinite(fit->nonlinearity)) {
        r["nonlinearity_" + ax] = {fit->nonlinearity, fit->sigma_nonlinearity};
        if (a == 2) r["linearity_z"] = {fit->nonlinearity, {}};  // the first version's key
      } else {
        undetermined["nonlinearity_" + ax] = why;
        if (a == 2) undetermined["linearity_z"] = why;
      }
      if (fit->earth_removed)
        r["bias_" + ax] = {fit->bias_radps, fit->sigma_bias_radps};
      else
        undetermined["bias_" + ax] = "the earth's rate along the axis is unknown (give the step a heading)";
      if (!fit->undetermined.empty()) event("estimate", s.where + ": rate, axis " + ax + ": " + fit->undetermined);
    }
    if (fitted == 0)
      return Error::bad_input(s.where +
                              ": the rate method needs records labelled rate:R or rate:AXIS:R at two rates "
                              "or more");
  } else if (est.method == "allan") {
    const double dt =
        last.size() > 1 ? (last.back().t_s - last.front().t_s) / static_cast<double>(last.size() - 1) : 0.0;
    for (int i = 0; i < 3; ++i) {
      std::vector<double> x(last.size());
      for (size_t k = 0; k < last.size(); ++k) x[k] = last[k].omega_b_radps[i];
      RB_TRY(curve, estimation::allan_deviation(x, dt));
      const estimation::NoiseTerms nt = estimation::fit_noise_terms(curve);
      // Each IEEE 952 term with its 1-sigma, or, where the fit cannot resolve
      // it, undetermined with its upper bound (never a 0).
      const auto term = [&](const std::string& key, const estimation::NoiseTermEstimate& t) {
        if (t.resolved) {
          r[key] = {t.value, t.sigma};
        } else {
          r[key] = {std::numeric_limits<double>::quiet_NaN(), {}};
          bound[key] = t.upper_bound;
        }
      };
      term(std::string("arw_") + "xyz"[i], nt.N_term);
      term(std::string("bias_instability_") + "xyz"[i], nt.B_term);
    }
  }
  for (const Output& o : est.outputs) {
    const auto v = r.find(o.key);
    const MethodOutput* mo = find_method_output(est.method, o.key);
    if (!mo) {
      event("estimate", s.where + ": " + o.key + " is not an output of " + est.method);
      continue;
    }
    if (v == r.end()) {
      // No value to store (the store keeps a NULL value only for a FAIL or
      // under a bound): the reason is the trial's event, and a band on it
      // is counted undecided (UNRESOLVED), never passed or forgotten.
      const auto u = undetermined.find(o.key);
      const bool limited = o.pass.has_value();
      if (limited) ++result_.unresolved;
      event("estimate", s.where + ": " + o.name + " not determined by this record (" +
                            (u != undetermined.end() ? u->second : "the estimate has no " + o.key) + ")" +
                            (limited ? ": its limit is UNRESOLVED" : ""));
      continue;
    }
    const double value = mo->circular ? wrap_two_pi(v->second.first) : v->second.first;
    const std::optional<double> sigma =
        v->second.second ? std::optional<double>(*v->second.second * mo->from_si) : std::nullopt;
    const auto b = bound.find(o.key);
    const double upper = b != bound.end() ? b->second * mo->from_si : std::numeric_limits<double>::quiet_NaN();
    RB_CHECK(measurement(o.name, o.unit, value * mo->from_si, sigma, &o, upper));
  }
  // The next estimate starts a new window.
  window_open_ = false;
  window_.clear();
  window_label_.clear();
  table_readings_.clear();
  next_reading_ = 0;
  record_axes_.clear();
  record_begin_ = record_end_ = 0;
  return Status::success();
}

Status Runner::perform(const Step& s, const ReportStep&) {
  if (trial_id_) RB_CHECK(end_trial("complete"));
  RepeatabilityOptions ro;
  ro.imu_serial = o_.imu_serial;
  ro.software_version = o_.software_version;
  ro.include_simulated = o_.simulated;  // a run on the simulated lab reports its own trials
  Result<RepeatabilityReport> rep = build_repeatability(store_, ro);
  if (!rep) return Error::bad_input(s.where + ": " + rep.error().message);
  const std::string path = o_.report_path.empty()
                               ? store_.path() + "." + p_.name + ".run" + std::to_string(run_id_) + ".html"
                               : o_.report_path;
  std::ofstream out(path);
  out << render_html(*rep);
  if (!out) return Error::bad_input(s.where + ": cannot write the report to " + path);
  result_.reports.push_back(path);
  event("report", "repeatability report written to " + path);
  return Status::success();
}

}  // namespace

RunResult run_procedure(const Procedure& p, const Instruments& in, db::Store& store, const RunOptions& options) {
  Runner r(p, in, store, options);
  return r.run();
}

}  // namespace ratebench::procedures
