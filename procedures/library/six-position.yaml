procedure: six-position
version: 2
description: >
  Multi-position calibration with known orientations on a two-axis table
  (axis 2 tilts the plate about its x axis): each body axis up in turn, a
  full turn each way about z (vertical, at the start), x and y (horizontal,
  on the tilt axis), and every move between the positions recorded as a turn
  too, so that one orientation chain runs through the whole test. Biases,
  scale factors and misalignments of the accelerometers and the gyros with
  their uncertainties, also written as a calibration file with the full
  covariance. The table's heading is not needed: the gyros estimate it (a
  multi-position gyrocompass) and its uncertainty enters the gyro sigmas;
  give it with `heading:` on the estimate where it is surveyed.
roles: [table, imu, power]
parameters:
  warmup: {type: time, default: 60 s, min: 0 s, max: 24 h}
  static: {type: time, default: 60 s, min: 10 s, max: 24 h}
  calibration: {type: text, default: six-position-calibration.yaml}
# Labels: a static record names the body axis that points up; a recorded
# move names the body axis it turns about and the angle, right-handed
# (axis 1 turns about the plate's z, here body z; axis 2 about the base's x,
# body x at axis 1 = 0 and body y at axis 1 = 270 deg).
steps:
  - home: {axis: 1}
  - home: {axis: 2}
  - power: {action: on}
  - settle: {time: $warmup}
  - record: {duration: $static, label: "-z"}
  - move: {axis: 1, by: 360 deg, rate: 90 deg/s, accel: 90 deg/s^2, label: "rot:z:360"}
  - settle: {time: 2 s, until: in-position}
  - move: {axis: 1, by: -360 deg, rate: 90 deg/s, accel: 90 deg/s^2, label: "rot:z:-360"}
  - settle: {time: 2 s, until: in-position}
  - move: {axis: 2, by: 360 deg, rate: 60 deg/s, accel: 30 deg/s^2, label: "rot:x:360"}
  - settle: {time: 2 s, until: in-position}
  - move: {axis: 2, by: -360 deg, rate: 60 deg/s, accel: 30 deg/s^2, label: "rot:x:-360"}
  - settle: {time: 2 s, until: in-position}
  - record: {duration: $static, label: "-z"}
  - move: {axis: 2, by: 180 deg, rate: 30 deg/s, accel: 30 deg/s^2, label: "rot:x:180"}
  - settle: {time: 2 s, until: in-position}
  - record: {duration: $static, label: "+z"}
  - move: {axis: 2, by: -90 deg, rate: 30 deg/s, accel: 30 deg/s^2, label: "rot:x:-90"}
  - settle: {time: 2 s, until: in-position}
  - record: {duration: $static, label: "-y"}
  - move: {axis: 1, by: 90 deg, rate: 30 deg/s, accel: 30 deg/s^2, label: "rot:z:90"}
  - settle: {time: 2 s, until: in-position}
  - record: {duration: $static, label: "-x"}
  - move: {axis: 1, by: 90 deg, rate: 30 deg/s, accel: 30 deg/s^2, label: "rot:z:90"}
  - settle: {time: 2 s, until: in-position}
  - record: {duration: $static, label: "+y"}
  - move: {axis: 1, by: 90 deg, rate: 30 deg/s, accel: 30 deg/s^2, label: "rot:z:90"}
  - settle: {time: 2 s, until: in-position}
  - record: {duration: $static, label: "+x"}
  - move: {axis: 2, by: 360 deg, rate: 60 deg/s, accel: 30 deg/s^2, label: "rot:y:360"}
  - settle: {time: 2 s, until: in-position}
  - move: {axis: 2, by: -360 deg, rate: 60 deg/s, accel: 30 deg/s^2, label: "rot:y:-360"}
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
        # A tactical-grade unit; the misalignments are the gyros' against the
        # labelled (fixture) axes, so they include the mounting on the plate.
        - {key: gyro_bias_x, pass: [-10 deg/h, 10 deg/h]}
        - {key: gyro_bias_y, pass: [-10 deg/h, 10 deg/h]}
        - {key: gyro_bias_z, pass: [-10 deg/h, 10 deg/h]}
        - {key: gyro_scale_x, pass: [-1000 ppm, 1000 ppm]}
        - {key: gyro_scale_y, pass: [-1000 ppm, 1000 ppm]}
        - {key: gyro_scale_z, pass: [-1000 ppm, 1000 ppm]}
        - {key: gyro_misalignment_xy, pass: [-3000 ppm, 3000 ppm]}
        - {key: gyro_misalignment_xz, pass: [-3000 ppm, 3000 ppm]}
        - {key: gyro_misalignment_yx, pass: [-3000 ppm, 3000 ppm]}
        - {key: gyro_misalignment_yz, pass: [-3000 ppm, 3000 ppm]}
        - {key: gyro_misalignment_zx, pass: [-3000 ppm, 3000 ppm]}
        - {key: gyro_misalignment_zy, pass: [-3000 ppm, 3000 ppm]}
        - {key: heading}
        - {key: sigma_heading}
  - move: {axis: 1, to: 0 deg, rate: 30 deg/s, accel: 30 deg/s^2}
  - move: {axis: 2, to: 0 deg, rate: 30 deg/s, accel: 30 deg/s^2}
  - power: {action: off}
