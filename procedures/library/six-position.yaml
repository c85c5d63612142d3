procedure: six-position
version: 1
description: >
  Multi-position calibration with known orientations on a two-axis table
  (axis 2 tilts the plate): each body axis up in turn, plus a full turn each
  way about z; biases, scale factors and misalignments with their
  uncertainties, also written as a calibration file.
roles: [table, imu, power]
parameters:
  warmup: {type: time, default: 60 s, min: 0 s, max: 24 h}
  static: {type: time, default: 60 s, min: 10 s, max: 24 h}
  calibration: {type: text, default: six-position-calibration.yaml}
steps:
  - home: {axis: 1}
  - home: {axis: 2}
  - power: {action: on}
  - settle: {time: $warmup}
  - record: {duration: $static, label: "-z"}
  - move: {axis: 2, to: 180 deg, rate: 30 deg/s, accel: 30 deg/s^2}
  - settle: {time: 2 s, until: in-position}
  - record: {duration: $static, label: "+z"}
  - move: {axis: 2, to: 90 deg, rate: 30 deg/s, accel: 30 deg/s^2}
  - settle: {time: 2 s, until: in-position}
  - record: {duration: $static, label: "-y"}
  - move: {axis: 1, to: 90 deg, rate: 30 deg/s, accel: 30 deg/s^2}
  - settle: {time: 2 s, until: in-position}
  - record: {duration: $static, label: "-x"}
  - move: {axis: 1, to: 180 deg, rate: 30 deg/s, accel: 30 deg/s^2}
  - settle: {time: 2 s, until: in-position}
  - record: {duration: $static, label: "+y"}
  - move: {axis: 1, to: 270 deg, rate: 30 deg/s, accel: 30 deg/s^2}
  - settle: {time: 2 s, until: in-position}
  - record: {duration: $static, label: "+x"}
  - estimate:
      method: positions
      calibration_file: $calibration
      outputs:
        - {key: accel_bias_x, pass: [-2000 ug, 2000 ug]}
        - {key: accel_bias_y, pass: [-2000 ug, 2000 ug]}
        - {key: accel_bias_z, pass: [-2000 ug, 2000 ug]}
        - {key: accel_scale_x, pass: [-2000 ppm, 2000 ppm]}
        - {key: accel_scale_y, pass: [-2000 ppm, 2000 ppm]}
        - {key: accel_scale_z, pass: [-2000 ppm, 2000 ppm]}
  - move: {axis: 1, to: 0 deg, rate: 30 deg/s, accel: 30 deg/s^2}
  - move: {axis: 2, to: 0 deg, rate: 30 deg/s, accel: 30 deg/s^2}
  - power: {action: off}
