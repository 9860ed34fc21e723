# Table 3, without disturbances: straight line from hover (0.5 m/s after a 2 s smooth ramp).
description: "table 3: straight line, no disturbance"
duration: 20.0
seed: 0
trajectory:
  kind: line
  direction: [1.0, 1.0, 0.5]
  speed: 0.5
  t_ramp: 2.0
