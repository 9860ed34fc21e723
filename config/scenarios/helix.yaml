# Helix from hover (radius 1 m, 15 s per turn, climbing 5 cm/s), nominal, no disturbance.
description: helix from hover, nominal, no disturbance
duration: 30.0
seed: 0
trajectory:
  kind: helix
  radius: 1.0
  period: 15.0
  climb_rate: 0.05
  t_ramp: 3.0
