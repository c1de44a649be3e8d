# Parameters of the driver node (ROS parameter file layout). Joint limits, the valid-pose margin
# and the settle dwell come from config/device.yaml; these are the driver's own settings.
palm_driver:
  ros__parameters:
    rate_hz: 100.0                # setpoints streamed per second on /palm_controller/commands
    tolerance_deg: 0.5            # joints this close to a step's end pose have arrived, deg
    arrive_timeout_s: 5.0         # abort when a step's end pose is not reached this long after its last setpoint, s
    joint_state_timeout_s: 1.0    # abort when /joint_states is older than this (wall clock), s
    start_tolerance_deg: 1.0      # the device must be this close to the plan's first pose, deg
    speed_scale: 0.8              # trajectories use this fraction of the joint speed and acceleration limits
    tracking_tolerance_deg: 5.0   # abort when the joints are farther than this from every setpoint
    tracking_window_s: 0.5        #   sent in the last tracking_window_s of wall time (delay allowed), deg and s
    monitor_observed: false       # abort when /palm/observed_state is not in a step's predicted belief
