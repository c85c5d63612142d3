procedure: 24-position
version: 2
description: >
  Multi-position calibration on a one-axis table with a six-faced fixture:
  the operator remounts the IMU on each face (a prompt; the simulated lab
  remounts its own IMU), and on each face the table takes four headings; 24
  known orientations in all. The three 90 deg turns between a face's
  headings are recorded, so every gyro axis is turned both ways (a face's
  axis turns one way up, the other way down): biases, scale factors and
  misalignments of the accelerometers and the gyros, each face's heading
  estimated from the gyros (a remount starts a new orientation chain). The
  fitted calibration is also written as a calibration file.
roles: [table, imu, power]
parameters:
  warmup: {type: time, default: 60 s, min: 0 s, max: 24 h}
  static: {type: time, default: 30 s, min: 10 s, max: 24 h}
  calibration: {type: text, default: 24-position-calibration.yaml}
# The table turns negative (about the plate's down axis, -90 deg a step):
# with body axis A up (face +A) that is +90 deg about A, with -A up -90 deg.
steps:
  - home: {axis: 1}
  - power: {action: on}
  - settle: {time: $warmup}
  - for-each:
      as: axis
      values: [z, x, y]
      steps:
        - for-each:
            as: sign
            values: ["-", "+"]
            steps:
              - prompt: {message: "Mount the fixture with the IMU's $sign$axis axis up, then confirm",
                         image: fixture-faces.png, mount: "$sign$axis"}
              - move: {axis: 1, to: 0 deg, rate: 20 deg/s, accel: 20 deg/s^2}
              - settle: {time: 2 s, until: in-position}
              - record: {duration: $static, label: "$sign$axis@0"}
              - for-each:
                  as: heading
                  values: [-90, -180, -270]
                  steps:
                    - move: {axis: 1, to: "$heading deg", rate: 20 deg/s, accel: 20 deg/s^2,
                             label: "rot:$axis:${sign}90"}
                    - settle: {time: 2 s, until: in-position}
                    - record: {duration: $static, label: "$sign$axis@$heading"}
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
        # fixture's axes (each face's mounting counts as scatter).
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
  - move: {axis: 1, to: 0 deg, rate: 20 deg/s, accel: 20 deg/s^2}
  - power: {action: off}
