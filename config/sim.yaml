# Parameters of the simulator node (ROS parameter file layout).
# Device geometry and joint limits come from config/device.yaml.
palm_sim:
  ros__parameters:
    time_step_s: 0.0016667      # physics step, s (600 Hz)
    linear_damping_per_s: 2.0   # linear velocity damping of the part, 1/s
    angular_damping_per_s: 2.0  # angular velocity damping of the part, 1/s
    settle_time_s: 0.2          # the part counts as settled after resting this long, s
    settle_timeout_s: 10.0      # give up waiting for the part to settle after this long, s
    time_scale: 1.0             # simulated seconds per wall-clock second
    mu: 0.1                     # friction coefficient between part and palms
