# The paper's loop (the default of every scenario): the rotors produce the commanded wrench at
# once, the controller reads the true state. Flying it gives today's results bit for bit.
description: "ideal: instant rotors, no delay, the controller reads the true state"
actuators:
  motor_tau_s: 0.0          # s
  motor_slew_rps2: null     # rad/s^2; null: no limit
  cmd_delay_steps: 0        # control periods
sensors: null
estimator: null
state_source: truth
