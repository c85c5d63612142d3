procedure: 24-position
version: 1
description: >
  Multi-position calibration on a one-axis table with a six-faced fixture:
  the operator remounts the IMU on each face (a prompt; the simulated lab
  remounts its own IMU), and on each face the table takes four headings; 24
  known orientations in all. The fitted
  calibration is also written as a calibration file.
roles: [table, imu, power]
parameters:
  warmup: {type: time, default: 60 s, min: 0 s, max: 24 h}
  static: {type: time, default: 30 s, min: 10 s, max: 24 h}
  calibration: {type: text, default: 24-position-calibration.yaml}
steps:
  - home: {axis: 1}
  - power: {action: on}
  - settle: {time: $warmup}
  - for-each:
      as: face
      values: ["-z", "+z", "-x", "+x", "-y", "+y"]
      steps:
        - prompt: {message: "Mount the fixture with the IMU's $face axis up, then confirm", image: fixture-faces.png,
                   mount: $face}
        - for-each:
            as: heading
            values: [0, 90, 180, 270]
            steps:
              - move: {axis: 1, to: "$heading deg", rate: 20 deg/s, accel: 20 deg/s^2}
              - settle: {time: 2 s, until: in-position}
              - record: {duration: $static, label: "$face@$heading"}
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
  - move: {axis: 1, to: 0 deg, rate: 20 deg/s, accel: 20 deg/s^2}
  - power: {action: off}
