# Table 1 of the paper: the quadrotor (SI units). ROS 2 parameters file: usable with any
# quad_psmc node (`--ros-args --params-file config/quadrotor.yaml`). The plant uses these as
# the truth; the controllers use them as their (nominal) model.
/**:
  ros__parameters:
    quad:
      m: 0.486          # mass (kg)
      g: 9.806          # gravity (m/s^2)
      l: 0.25           # arm length (m)
      b: 2.9842e-5      # thrust coefficient (N s^2)
      d: 3.232e-7       # drag (yaw moment) coefficient (N m s^2)
      Ix: 3.8278e-3     # inertia (kg m^2)
      Iy: 3.8288e-3
      Iz: 7.6566e-3
      kx: 5.567e-4      # translational drag K_ft (N s/m)
      ky: 5.567e-4
      kz: 6.354e-4
      w_min: 0.0        # rotor speed range (rad/s)
      w_max: 280.0
