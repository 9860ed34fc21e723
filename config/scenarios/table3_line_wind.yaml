# Table 3, with disturbances: the same line with Dryden gusts (moderate) in [5, 15] s.
description: "table 3: straight line, Dryden gusts (moderate) in [5, 15] s"
duration: 20.0
seed: 4
trajectory:
  kind: line
  direction: [1.0, 1.0, 0.5]
  speed: 0.5
  t_ramp: 2.0
wind:
  w20: moderate
  altitude_m: 1.0
  airspeed: 2.0
  t_on: 5.0
  t_off: 15.0
  ramp_time: 1.0
