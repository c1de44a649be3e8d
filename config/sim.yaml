# Parameters of the simulator node (ROS parameter file layout).
# Device geometry and joint limits come from config/device.yaml.
palm_sim:
  ros__parameters:
    time_step_s: 0.0016667      # physics step, s (600 Hz)
    linear_damping_per_s: 2.0   # linear damping, 1/s, for a part of radius of gyration 1 m (scaled by sqrt(1 m / r_g))
    angular_damping_per_s: 2.0  # angular damping, 1/s, same scaling as the linear one
    settle_time_s: 0.2          # the part counts as settled after resting this long, s
    settle_timeout_s: 10.0      # give up waiting for the part to settle after this long, s
    time_scale: 1.0             # simulated seconds per wall-clock second
    mu: 0.1                     # friction coefficient between part and palms
