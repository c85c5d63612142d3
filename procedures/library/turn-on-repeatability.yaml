procedure: turn-on-repeatability
version: 1
description: >
  N power cycles with a fixed off time and warm-up; each turn-on records a
  static period, turns the table about the vertical and records again, and
  estimates the gyro biases and the azimuth with the rotation method (the
  paper's Section 4; usable by a chi-square test at 1 % false alarm, the
  paper's Eq. 22 checks kept for reference). Ends with the repeatability
  report over the IMU's trials.
roles: [table, imu, power]
parameters:
  trials: {type: count, default: 10, min: 2, max: 1000, description: turn-ons}
  off_time: {type: time, default: 10 s, min: 0 s, max: 24 h, description: power off before each turn-on}
  warmup: {type: time, default: 60 s, min: 0 s, max: 24 h}
  static: {type: time, default: 180 s, min: 20 s, max: 24 h, description: each static record}
  turn: {type: angle, default: 90 deg, min: 30 deg, max: 180 deg}
steps:
  - home: {axis: 1}
  - repeat:
      count: $trials
      retry: 1
      steps:
        - power: {action: cycle, off: $off_time}
        - settle: {time: $warmup}
        - record: {duration: $static, label: before}
        - move: {axis: 1, by: $turn, rate: 20 deg/s, accel: 20 deg/s^2}
        - settle: {time: 2 s, until: in-position}
        - record: {duration: $static, label: after}
        - estimate:
            method: rotation
            outputs:
              - {key: gyro_bias_x, pass: [-5 deg/h, 5 deg/h], marginal: [-8 deg/h, 8 deg/h]}
              - {key: gyro_bias_y, pass: [-5 deg/h, 5 deg/h], marginal: [-8 deg/h, 8 deg/h]}
              - {key: gyro_bias_z, pass: [-5 deg/h, 5 deg/h], marginal: [-8 deg/h, 8 deg/h]}
              - {key: azimuth}
              - {key: sigma_azimuth}
              - {key: rotation}
              # The calibrated test of the least-squares residuals: a good
              # trial fails it 1 % of the time; the paper's Eq. 22 gaps are
              # kept for reference (their false-alarm rate depends on the
              # noise, the heading and the turn).
              - {key: check_p_value, pass: [1 %, 100 %]}
              - {key: check_chi2}
              - {key: check_dof}
              - {key: check_rotation}
              - {key: check_azimuth}
        - move: {axis: 1, to: 0 deg, rate: 20 deg/s, accel: 20 deg/s^2}
  - power: {action: off}
  - report: {kind: repeatability}
