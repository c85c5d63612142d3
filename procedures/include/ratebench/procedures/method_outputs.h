#pragma once
// The estimate step's methods and the results each one gives: one table,
// read by validation (which keys exist, what unit a band is in), by the
// runner (an estimator's SI value to the stored unit) and by the report
// (which stored values are angles on the circle).

#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "ratebench/config/quantity.h"

namespace ratebench::procedures {

struct MethodOutput {
  std::string_view method;  // static, leveling, align, rotation, positions, rate, allan
  std::string_view key;     // the result's key in a procedure's outputs
  config::Dimension dimension;
  std::string_view si_unit;  // what the estimator gives
  std::string_view unit;     // what is stored, shown and compared with a band
  double from_si = 1.0;      // unit value = SI value * from_si
  bool circular = false;     // an angle on [0, 360) deg: averaged on the circle
};

std::span<const MethodOutput> method_outputs();

// nullptr when the method has no such key.
const MethodOutput* find_method_output(std::string_view method, std::string_view key);

// The methods, in the table's order, and the keys of one ("a, b, c").
std::vector<std::string_view> method_names();
std::string method_keys(std::string_view method);

// Whether a stored measurement is an angle on the circle: a "deg" value
// whose key (the name without a "method." prefix and without an "@..."
// suffix, e.g. "rotation.azimuth@30") is a circular key of the table, or one
// of analyze --save's names for them ("azimuth_deg", "yaw_deg", the checks'
// "C_azimuth_x_deg" and "D_azimuth_y_deg"). An output renamed in a procedure
// ("name: heading@$h") keeps its key's nature only through the method key
// in its default name: keep "azimuth" or "yaw" in such names.
bool is_circular_measurement(std::string_view name, std::string_view unit);

}  // namespace ratebench::procedures
