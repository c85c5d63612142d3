procedure: allan-static
version: 1
description: >
  A long static record after warm-up and its overlapping Allan deviation:
  angle random walk and bias instability per gyro axis.
roles: [table, imu, power]
parameters:
  warmup: {type: time, default: 10 min, min: 0 s, max: 24 h}
  duration: {type: time, default: 2 h, min: 100 s, max: 72 h}
steps:
  - home: {axis: 1}
  - power: {action: on}
  - settle: {time: $warmup}
  - record: {duration: $duration, label: static}
  - estimate:
      method: allan
      outputs:
        - {key: arw_x, pass: [0 deg/sqrt(h), 0.5 deg/sqrt(h)]}
        - {key: arw_y, pass: [0 deg/sqrt(h), 0.5 deg/sqrt(h)]}
        - {key: arw_z, pass: [0 deg/sqrt(h), 0.5 deg/sqrt(h)]}
        - {key: bias_instability_x}
        - {key: bias_instability_y}
        - {key: bias_instability_z}
  - power: {action: off}
