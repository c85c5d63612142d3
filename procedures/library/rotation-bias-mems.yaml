procedure: rotation-bias-mems
version: 1
description: >
  rotation-bias for a MEMS unit (the simulated lab's `--grade mems`: 0.3
  deg/sqrt(h), Gauss-Markov drift 3 deg/h at 300 s, 30 deg/h turn-on
  biases). Its drift between the static periods is far above the white
  noise over them, so the step gives its gyro noise figures: the sigmas and
  the chi-square test then include it. The paper's Section 4 method on one turn-on: record, turn at least 90 deg
  about the vertical, record; gyro biases and azimuth by least squares beside
  the corrected closed form. The trial is usable when the chi-square test of
  the least-squares residuals passes at 1 % false alarm (check_p_value); the
  paper's Eq. 22 gaps are kept for reference.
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
      # The unit's figures (a long static record's `analyze allan` or `gm`,
      # or the data sheet): the drift between the periods enters the sigmas.
      gyro_noise: {arw: 0.3 deg/sqrt(h), gm_sigma: 3 deg/h, gm_tau: 300 s}
      outputs:
        - {key: gyro_bias_x, pass: [-100 deg/h, 100 deg/h]}
        - {key: gyro_bias_y, pass: [-100 deg/h, 100 deg/h]}
        - {key: gyro_bias_z, pass: [-100 deg/h, 100 deg/h]}
        - {key: azimuth}
        - {key: sigma_azimuth}
        - {key: rotation}
        # Good trials fail this 1 % of the time, whatever the grade, heading or turn.
        - {key: check_p_value, pass: [1 %, 100 %]}
        - {key: check_chi2}
        - {key: check_dof}
        - {key: check_rotation}
        - {key: check_azimuth}
  - power: {action: off}
