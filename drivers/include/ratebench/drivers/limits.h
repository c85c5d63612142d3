#pragma once
// The bench's motion limits, checked the same way by every table driver
// before anything goes on the wire: a command outside them is refused with
// an error (exit status 2), never clipped.

#include "ratebench/core/result.h"
#include "ratebench/drivers/instruments.h"

namespace ratebench::drivers {

Status check_rate_and_accel(const AxisLimits& l, int axis, double rate_degps, double accel_degps2);
Status check_travel(const AxisLimits& l, int axis, double position_deg);
bool travel_limited(const AxisLimits& l);
// A value for the wire: finite, and within what the protocol carries
// (a float register, a fixed-point field). Refused, never narrowed.
Status check_wire_value(int axis, const char* what, double v, double max_abs);

}  // namespace ratebench::drivers
