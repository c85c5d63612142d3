procedure: leveling
version: 1
description: >
  The paper's true-horizon test: at every turn-on the table visits four
  headings; at each the IMU's tilt (from its accelerometers) and the level's
  are recorded. Over the turn-ons, the X and Y tilt repeatability; between
  opposite headings, the table's tilt separates from the sensor's.
roles: [table, level, imu, power]
parameters:
  trials: {type: count, default: 3, min: 1, max: 100}
  off_time: {type: time, default: 30 s, min: 0 s, max: 24 h}
  warmup: {type: time, default: 60 s, min: 0 s, max: 24 h}
  static: {type: time, default: 60 s, min: 5 s, max: 24 h}
steps:
  - home: {axis: 1}
  - repeat:
      count: $trials
      steps:
        - power: {action: cycle, off: $off_time}
        - settle: {time: $warmup}
        - for-each:
            as: heading
            values: [0 deg, 90 deg, 180 deg, 270 deg]
            steps:
              - move: {axis: 1, to: $heading, rate: 20 deg/s, accel: 20 deg/s^2}
              - settle: {time: 2 s, until: in-position}
              - settle: {until: level-stable, tolerance: 0.003 deg, timeout: 60 s}
              - record: {duration: $static, label: "-z@$heading"}
              - estimate:
                  method: leveling
                  outputs:
                    - {name: "roll@$heading", key: roll, pass: [-1 deg, 1 deg]}
                    - {name: "pitch@$heading", key: pitch, pass: [-1 deg, 1 deg]}
                    - {name: "level_x@$heading", key: level_x, pass: [-0.5 deg, 0.5 deg]}
                    - {name: "level_y@$heading", key: level_y, pass: [-0.5 deg, 0.5 deg]}
  - move: {axis: 1, to: 0 deg, rate: 20 deg/s, accel: 20 deg/s^2}
  - power: {action: off}
