#pragma once
// The IMU and the levels on a byte stream (serial port or TCP): the wire
// formats of imu_frames.h and level_protocols.h behind the Imu and Level
// interfaces. Sample times come from the bench clock: an IMU frame carries
// only a counter, so the driver stamps frames at the device's rate from an
// anchor on the bench clock, counting missing frames by the counter, and
// re-anchors after a power cycle (a silence, then a counter that does not
// continue).
//
// A silence is judged on two clocks: the bench clock, and a wall clock (the
// OS monotonic clock unless a caller gives another, as a test may). On a
// simulated bench running faster than the wall clock, a loaded machine that
// delays delivery for a few milliseconds spans seconds of bench time; only
// a silence long on both counts is the IMU's.

#include <memory>
#include <string>

#include "ratebench/core/clock.h"
#include "ratebench/drivers/imu_frames.h"
#include "ratebench/drivers/instruments.h"
#include "ratebench/drivers/level_protocols.h"
#include "ratebench/drivers/stream.h"

namespace ratebench::drivers {

enum class ImuFormat { kKvh, kStim };

struct StreamImuConfig {
  ImuFormat format = ImuFormat::kKvh;
  double rate_hz = 1000.0;
  Identity identity{"IMU", "", "", "bench file"};  // until the unit identifies itself
  KvhOptions kvh;
  StimOptions stim;
  double stale_s = 2.0;  // bench seconds without a frame that make a fault
};

class StreamImu final : public Imu {
 public:
  // `wall` (when given) outlives the driver; by default a MonotonicClock.
  StreamImu(std::unique_ptr<ByteStream> link, const StreamImuConfig& config, Clock& clock, Clock* wall = nullptr);
  Result<Identity> identify() override;
  std::optional<Identity> identified_since_restart() const override { return decoder_->identity(); }
  Result<size_t> poll(std::vector<ImuSample>& out, size_t max) override;
  // Over the driver's life: every record's decoder counts added up.
  ImuHealth health() const override;
  // A new record: what is in flight is flushed, and the frames it held are
  // not counted as gaps (the counter restarts its continuity here).
  void restart() override;

  // No frame for bench_s of bench time and for wall_s of wall time.
  static constexpr double kStaleWall_s = 1.0;  // before a silence is a fault
  // On a bench clock that runs faster than the wall (the simulated lab), a
  // loaded host can stall the lab's threads for a second of wall time: there
  // a silence must also last this long before it is a fault.
  static constexpr double kStaleWallFast_s = 4.0;
  static constexpr double kReanchorWall_s = 0.5;  // before a silence may be a power cycle

 private:
  bool silent_for(double now_s, double bench_s, double wall_s, double fast_wall_s = 0.0) const;
  std::unique_ptr<FrameDecoder> make_decoder() const;
  std::unique_ptr<ByteStream> link_;
  StreamImuConfig c_;
  Clock& clock_;
  std::unique_ptr<Clock> own_wall_;
  Clock& wall_;
  std::unique_ptr<FrameDecoder> decoder_;
  ImuHealth earlier_;                         // the counts of the records before this one
  std::optional<Identity> earlier_identity_;  // what the unit said in an earlier record
  std::vector<ImuSample> decoded_;
  std::vector<uint8_t> buf_;
  int modulus_;
  bool anchored_ = false;
  double anchor_t_s_ = 0.0;
  int64_t frames_since_anchor_ = 0;
  double last_stamp_s_ = 0.0;  // the record's last sample time (once seen_frame_)
  int last_counter_ = -1;
  double last_frame_clock_s_ = 0.0;
  bool seen_frame_ = false;
  double restarted_s_ = 0.0;
  double last_frame_wall_s_ = 0.0, restarted_wall_s_ = 0.0;
};

struct LevelConfig {
  Identity identity{"level", "", "", "bench file"};  // unless the level identifies itself
  int timeout_ms = 1000;
  int node = 0, channel = 0;  // Nivel addressing
};

// Leica Nivel210-style: one request, one answer line.
class NivelLevel final : public Level {
 public:
  NivelLevel(std::unique_ptr<ByteStream> link, const LevelConfig& config, Clock& clock)
      : link_(std::move(link)), c_(config), clock_(clock) {}
  // Asks the level (nivel_identity_request); a level that does not answer
  // it within the timeout keeps the bench file's identity.
  Result<Identity> identify() override;
  Result<LevelSample> read() override;

 private:
  std::unique_ptr<ByteStream> link_;
  LevelConfig c_;
  Clock& clock_;
  std::string pending_;
};

// BEI-style: the level streams X and Y lines; read() gives the newest pair,
// waiting for a fresh one when none has come since the last read.
class BeiLevel final : public Level {
 public:
  BeiLevel(std::unique_ptr<ByteStream> link, const LevelConfig& config, Clock& clock)
      : link_(std::move(link)), c_(config), clock_(clock) {}
  Result<Identity> identify() override { return c_.identity; }
  Result<LevelSample> read() override;
  const LineHealth& health() const { return parser_.health(); }

 private:
  std::unique_ptr<ByteStream> link_;
  LevelConfig c_;
  Clock& clock_;
  BeiStreamParser parser_;
  std::vector<LevelSample> got_;
};

}  // namespace ratebench::drivers
