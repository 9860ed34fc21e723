# Hover at the origin, nominal model, no disturbance: the simplest end-to-end check.
description: hover at the origin, nominal, no disturbance
duration: 10.0
seed: 0
trajectory:
  kind: hover
