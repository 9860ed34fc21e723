# Paper case 1 (Fig. 3): nominal model, inclined figure-8, initial state off equilibrium.
# The paper's x0 = [-15 deg, 0, 35 deg, 0, 40 deg, 0, 1, 0, -0.5, 0, 0.5, 0] mixes angles and
# positions; read as phi = -15, theta = 35, psi = 40 deg at position (1, -0.5, 0.5) m (model.md §6).
description: "case 1: inclined figure-8, nominal, off-equilibrium start"
duration: 40.0
seed: 0
trajectory:
  kind: figure8
  size_x: 2.0       # x amplitude (m)
  size_y: 1.0       # y amplitude (m)
  incline: 0.5      # z amplitude (m): the figure's plane is inclined
  period: 20.0      # s per figure
  t_ramp: 3.0
initial_state:
  position: [1.0, -0.5, 0.5]
  euler_deg: [-15.0, 35.0, 40.0]
