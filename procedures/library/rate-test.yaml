procedure: rate-test
version: 2
description: >
  Per-axis rate test (IEEE Std 1293 / 528 terms): clockwise and
  counter-clockwise constant rates about each body axis in turn, z on the
  inner axis (vertical), x and y on the tilt axis (horizontal, the inner axis
  at 0 and -90 deg; the tilt axis needs a slip ring). Per axis: the scale
  factor (deviation from nominal), its asymmetry, the nonlinearity (worst
  residual of the fit, of full scale) and the bias with the earth's rate
  removed, each with its 1-sigma, against the table's measured rate.
roles: [table, imu, power]
parameters:
  warmup: {type: time, default: 60 s, min: 0 s, max: 24 h}
  dwell: {type: time, default: 20 s, min: 2 s, max: 1 h, description: record at each rate}
  heading:
    type: text
    default: unknown
    description: >
      heading of the tilt axis (the plate's x at table zero), e.g. 30 deg, for
      the earth's rate along x and y; unknown stores bias_x and bias_y as
      undetermined, with the reason
steps:
  - home: {axis: 1}
  - home: {axis: 2}
  - power: {action: on}
  - settle: {time: $warmup}
  # z: the inner axis, vertical (the earth's rate along it is -Omega sin L)
  - for-each:
      as: r
      values: [10, -10, 30, -30, 50, -50]
      steps:
        - rate: {axis: 1, rate: "$r deg/s", accel: 50 deg/s^2}
        - settle: {time: 2 s}
        - record: {duration: $dwell, label: "rate:z:$r"}
  - stop: {axis: 1}
  - move: {axis: 1, to: 0 deg, rate: 30 deg/s, accel: 30 deg/s^2}
  - settle: {time: 2 s, until: in-position}
  # x: the tilt axis turns about the base's x, which is the body's x at inner 0
  - for-each:
      as: r
      values: [10, -10, 30, -30, 50, -50]
      steps:
        - rate: {axis: 2, rate: "$r deg/s", accel: 30 deg/s^2}
        - settle: {time: 2 s}
        - record: {duration: $dwell, label: "rate:x:$r"}
  - stop: {axis: 2}
  - move: {axis: 2, to: 0 deg, rate: 30 deg/s, accel: 30 deg/s^2}
  - move: {axis: 1, to: -90 deg, rate: 30 deg/s, accel: 30 deg/s^2}
  - settle: {time: 2 s, until: in-position}
  # y: the inner axis at -90 deg puts the body's +y along the base's x
  - for-each:
      as: r
      values: [10, -10, 30, -30, 50, -50]
      steps:
        - rate: {axis: 2, rate: "$r deg/s", accel: 30 deg/s^2}
        - settle: {time: 2 s}
        - record: {duration: $dwell, label: "rate:y:$r"}
  - stop: {axis: 2}
  - move: {axis: 2, to: 0 deg, rate: 30 deg/s, accel: 30 deg/s^2}
  - move: {axis: 1, to: 0 deg, rate: 30 deg/s, accel: 30 deg/s^2}
  - estimate:
      method: rate
      heading: $heading
      outputs:
        - {key: scale_factor_x, pass: [-1000 ppm, 1000 ppm], marginal: [-2000 ppm, 2000 ppm]}
        - {key: scale_factor_y, pass: [-1000 ppm, 1000 ppm], marginal: [-2000 ppm, 2000 ppm]}
        - {key: scale_factor_z, pass: [-1000 ppm, 1000 ppm], marginal: [-2000 ppm, 2000 ppm]}
        - {key: asymmetry_x, pass: [-500 ppm, 500 ppm]}
        - {key: asymmetry_y, pass: [-500 ppm, 500 ppm]}
        - {key: asymmetry_z, pass: [-500 ppm, 500 ppm]}
        - {key: nonlinearity_x, pass: [0 ppm, 300 ppm]}
        - {key: nonlinearity_y, pass: [0 ppm, 300 ppm]}
        - {key: nonlinearity_z, pass: [0 ppm, 300 ppm]}
        - {key: bias_x}
        - {key: bias_y}
        - {key: bias_z}
  - power: {action: off}
