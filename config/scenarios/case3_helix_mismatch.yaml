# Paper case 3 (Fig. 6): helix; mass and inertia vary in [10, 30] s,
# m~ = m (1 + 0.4 sin(0.5 t) + gamma), I~ = (1 + 0.4 sin(0.5 t)) I, gamma ~ U(-0.125, 0.125) (seeded);
# input disturbance u~ = u + [2, 0.5, 0.5, 0.05] in [40, 50] s. All unknown to the controllers.
description: "case 3: helix, mass/inertia variation [10, 30] s, input disturbance [40, 50] s"
duration: 60.0
seed: 2
trajectory:
  kind: helix
  radius: 1.0
  period: 15.0
  climb_rate: 0.05
  t_ramp: 3.0
uncertainty:
  mass_window: [10.0, 30.0]
  amplitude: 0.4
  frequency: 0.5
  du_window: [40.0, 50.0]
  du: [2.0, 0.5, 0.5, 0.05]
