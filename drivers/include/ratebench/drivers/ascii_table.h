#pragma once
// A rate table over the Ideal Aerosmith-style ASCII command set, on a serial
// port or a TCP socket (labs often put serial controllers behind serial
// device servers): any ByteStream.
// The vendor's document is not public; this is the dialect ratebench speaks
// and its simulated table serves (docs/ascii-table-protocol.md):
//   commands end in CR LF; axis numbers count from 1
//   IDN                 -> "MODEL,SERIAL,FIRMWARE"
//   VEL a v / ACL a v   move rate (deg/s) / acceleration (deg/s^2) -> "OK"
//   MOV a p / RMO a d   absolute / relative move                    -> "OK"
//   JOG a v             constant rate: answers nothing at all
//   HOM a / STO a       home / stop                                 -> "OK"
//   STA a               status word (bits as the Modbus map's status register)
//   MCO a tol           1 when the motion is complete within tol deg, else 0
//   WDT ms              host-loss watchdog: stop every axis when no KAL came
//                       for ms milliseconds (0 = off)                -> "OK"
//   KAL                 keep-alive (feeds the watchdog)               -> "OK"
//   PPO a / PVE a       position (deg) / velocity (deg/s)
//   errors              -> "ERR <code> <text>"
// Every command but JOG answers one response line and then the prompt line
// ">". After JOG the driver sends STA and reads up to its prompt, which
// resynchronises the conversation (as public drivers do). After a timeout or
// a garbled answer the driver drains the line before the next command.

#include <memory>
#include <string>
#include <vector>

#include "ratebench/drivers/instruments.h"
#include "ratebench/drivers/stream.h"

namespace ratebench::drivers {

struct AsciiTableConfig {
  int axes = 1;
  int timeout_ms = 500;
};

class AsciiRateTable final : public RateTable {
 public:
  // Takes the link and identifies the table over it.
  static Result<std::unique_ptr<AsciiRateTable>> connect(std::unique_ptr<ByteStream> link,
                                                         const AsciiTableConfig& config);
  ~AsciiRateTable() override = default;

  Result<Identity> identify() override;
  int axes() const override { return c_.axes; }
  Result<TableAxisState> state(int axis) override;
  Status home(int axis) override;
  Status move_absolute(int axis, double position_deg, double rate_degps, double accel_degps2) override;
  Status move_relative(int axis, double delta_deg, double rate_degps, double accel_degps2) override;
  Status constant_rate(int axis, double rate_degps, double accel_degps2) override;
  Status stop(int axis) override;
  Status keep_alive() override;
  Status arm_watchdog(double timeout_s) override;
  std::string endpoint() const override { return link_->name(); }

  // One command and its response line (the prompt consumed), for tools.
  Result<std::string> transact(const std::string& command);

 private:
  AsciiRateTable(std::unique_ptr<ByteStream> link, const AsciiTableConfig& c) : link_(std::move(link)), c_(c) {}
  Status send(const std::string& command);
  void resync();
  Result<std::string> expect_ok(const std::string& command);
  Status check_axis(int axis) const;

  std::unique_ptr<ByteStream> link_;
  AsciiTableConfig c_;
  std::string pending_;
};

}  // namespace ratebench::drivers
