#include "ratebench/drivers/limits.h"

#include <cmath>
#include <string>

namespace ratebench::drivers {

Status check_rate_and_accel(const AxisLimits& l, int axis, double rate, double accel) {
  // Comparisons below are written so that NaN fails them.
  if (!(std::abs(rate) <= l.max_rate_degps)) {
    return Error::bad_input("refused: rate " + std::to_string(rate) + " deg/s on axis " + std::to_string(axis + 1) +
                            " exceeds the bench limit of " + std::to_string(l.max_rate_degps) + " deg/s");
  }
  if (!(accel > 0.0 && accel <= l.max_accel_degps2)) {
    return Error::bad_input("refused: acceleration " + std::to_string(accel) + " deg/s^2 on axis " +
                            std::to_string(axis + 1) + " is outside (0, " + std::to_string(l.max_accel_degps2) +
                            "] deg/s^2");
  }
  return Status::success();
}

Status check_travel(const AxisLimits& l, int axis, double position) {
  if (!(position >= l.min_position_deg && position <= l.max_position_deg)) {
    return Error::bad_input("refused: position " + std::to_string(position) + " deg on axis " +
                            std::to_string(axis + 1) + " is outside the travel limits [" +
                            std::to_string(l.min_position_deg) + ", " + std::to_string(l.max_position_deg) + "] deg");
  }
  return Status::success();
}

Status check_wire_value(int axis, const char* what, double v, double max_abs) {
  if (!(std::isfinite(v) && std::abs(v) <= max_abs)) {
    return Error::bad_input("refused: " + std::string(what) + " " + std::to_string(v) + " on axis " +
                            std::to_string(axis + 1) + " is not a finite value the table's wire format carries");
  }
  return Status::success();
}

bool travel_limited(const AxisLimits& l) { return l.max_position_deg < 1e299 || l.min_position_deg > -1e299; }

}  // namespace ratebench::drivers
