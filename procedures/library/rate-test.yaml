procedure: rate-test
version: 1
description: >
  Clockwise and counter-clockwise constant rates about the vertical; the z
  gyro's scale factor (deviation from nominal) and its linearity.
roles: [table, imu, power]
parameters:
  warmup: {type: time, default: 60 s, min: 0 s, max: 24 h}
  dwell: {type: time, default: 20 s, min: 2 s, max: 1 h, description: record at each rate}
steps:
  - home: {axis: 1}
  - power: {action: on}
  - settle: {time: $warmup}
  - for-each:
      as: r
      values: [10, -10, 50, -50, 100, -100]
      steps:
        - rate: {axis: 1, rate: "$r deg/s", accel: 50 deg/s^2}
        - settle: {time: 2 s}
        - record: {duration: $dwell, label: "rate:$r"}
  - stop: {axis: 1}
  - estimate:
      method: rate
      outputs:
        - {key: scale_factor_z, pass: [-1000 ppm, 1000 ppm], marginal: [-2000 ppm, 2000 ppm]}
        - {key: linearity_z, pass: [0 ppm, 300 ppm]}
        - {key: bias_z}
  - power: {action: off}
