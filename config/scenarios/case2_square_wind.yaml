# Paper case 2 (Figs. 4-5): square with smooth (minimum-jerk) corner-to-corner segments,
# Dryden gusts switched on in [10, 30] s with 1 s ramps.
description: "case 2: square, Dryden gusts (moderate) in [10, 30] s"
duration: 50.0
seed: 1
trajectory:
  kind: square
  side: 2.0           # m
  altitude: 1.0       # m (reached by the first, climbing segment)
  segment_time: 5.0   # s per side
wind:
  w20: moderate       # 30 kt at 20 ft
  altitude_m: 1.0     # clipped to 10 ft by the model
  airspeed: 2.0       # m/s, nominal V of the frozen-turbulence model
  t_on: 10.0
  t_off: 30.0
  ramp_time: 1.0
