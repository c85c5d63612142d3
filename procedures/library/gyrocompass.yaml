procedure: gyrocompass
version: 1
description: >
  Stationary alignment with the 15-state Kalman filter (adaptive R, RTS
  smoother) at every turn-on; azimuth repeatability over the turn-ons.
roles: [table, imu, power]
parameters:
  trials: {type: count, default: 5, min: 1, max: 1000}
  off_time: {type: time, default: 30 s, min: 0 s, max: 24 h}
  warmup: {type: time, default: 60 s, min: 0 s, max: 24 h}
  align: {type: time, default: 300 s, min: 60 s, max: 24 h, description: the alignment record}
steps:
  - home: {axis: 1}
  - repeat:
      count: $trials
      retry: 1
      steps:
        - power: {action: cycle, off: $off_time}
        - settle: {time: $warmup}
        - record: {duration: $align, label: align}
        - estimate:
            method: align
            outputs:
              - {key: roll}
              - {key: pitch}
              - {key: yaw}
              # A static gyrocompass cannot see the east gyro's turn-on bias:
              # 1 deg/h of it is 5.7 deg of azimuth at 48 deg latitude.
              - {key: sigma_yaw, pass: [0 deg, 8 deg], marginal: [0 deg, 12 deg]}
              - {key: gyro_bias_x}
              - {key: gyro_bias_y}
              - {key: gyro_bias_z}
              # What limits the azimuth: the data's white-noise floor or the
              # gyro-bias prior (0), the floor itself, and whether this
              # record can gyrocompass at all (a MEMS unit cannot: 0).
              - {key: yaw_floor}
              - {key: yaw_limited_by_data}
              - {key: gyrocompass_feasible, pass: [1, 1]}
  - power: {action: off}
  - report: {kind: repeatability}
