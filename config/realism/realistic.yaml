# A small quadrotor as it flies in a motion-capture lab. Every number and its source:
# docs/realism.md.
description: "realistic: 25 ms rotor lag, one step of delay, motion-capture and gyro noise, EKF state"
actuators:
  motor_tau_s: 0.025        # s: PX4 x500 simulation model, timeConstantDown (the slower of its two)
  motor_slew_rps2: null     # rad/s^2: no limit (neither PX4's nor RotorPy's motor model has one)
  cmd_delay_steps: 1        # periods: the command computed from the sample at t_k acts from t_k+1
sensors:
  position: {std: 0.0035355}          # m: RotorPy mocap, 0.0005 m/sqrt(Hz) at 100 Hz
  attitude: {std: 0.0035355}          # rad: RotorPy mocap, 0.0005 rad/sqrt(Hz) at 100 Hz
  velocity: {std: 0.035355}           # m/s: RotorPy mocap, 0.005 m/s/sqrt(Hz) at 100 Hz
  rate:                               # rad/s: the ADIS16448 gyro of PX4's Gazebo IMU model
    std: 0.0033937                    # 3.3937e-4 rad/s/sqrt(Hz) at 100 Hz
    bias_std: 0.0087266               # turn-on bias, 0.5 deg/s
    bias_walk: 3.8785e-5              # rad/s per sqrt(s)
  latency_steps: 0                    # periods
estimator:
  accel_std: 3.0            # m/s^2 held over a period: consistent through the gusts (tools/realism_consistency.py)
  ang_accel_std: 9.0        # rad/s^2 held over a period: 3 x accel_std, the same script
state_source: estimate
