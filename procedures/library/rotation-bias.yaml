procedure: rotation-bias
version: 1
description: >
  The paper's Section 4 method on one turn-on: record, turn at least 90 deg
  about the vertical, record; gyro biases and azimuth by least squares beside
  the corrected closed form, with the Eq. 22 checks.
roles: [table, imu, power]
parameters:
  warmup: {type: time, default: 60 s, min: 0 s, max: 24 h}
  static: {type: time, default: 300 s, min: 20 s, max: 24 h}
  turn: {type: angle, default: 90 deg, min: 90 deg, max: 180 deg}
steps:
  - home: {axis: 1}
  - power: {action: on}
  - settle: {time: $warmup}
  - record: {duration: $static, label: before}
  - move: {axis: 1, by: $turn, rate: 10 deg/s, accel: 10 deg/s^2}
  - settle: {time: 2 s, until: in-position}
  - record: {duration: $static, label: after}
  - estimate:
      method: rotation
      outputs:
        - {key: gyro_bias_x, pass: [-5 deg/h, 5 deg/h]}
        - {key: gyro_bias_y, pass: [-5 deg/h, 5 deg/h]}
        - {key: gyro_bias_z, pass: [-5 deg/h, 5 deg/h]}
        - {key: azimuth}
        - {key: sigma_azimuth}
        - {key: rotation}
        - {key: check_rotation, pass: [0 deg, 5 deg], marginal: [0 deg, 10 deg]}
        - {key: check_azimuth, pass: [0 deg, 5 deg], marginal: [0 deg, 20 deg]}
  - power: {action: off}
