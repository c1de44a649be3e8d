# The two-palm device, in human units: angles in degrees (keys ending in _deg),
# lengths in metres, times in seconds. ROS interfaces use radians (see README).
palm_length: 0.3             # length of each palm from the hinge, m
phi_min_deg: 20.0            # smallest opening angle phi between the palms
phi_max_deg: 160.0           # largest opening angle phi between the palms
start_pose: {phi_deg: 90.0, beta_deg: 0.0}   # pose every plan starts from (opening phi, tilt beta)
hinge_speed_deg_s: 30.0      # hinge (phi) joint speed limit, deg/s
tilt_speed_deg_s: 30.0       # tilt (beta) joint speed limit, deg/s
hinge_accel_deg_s2: 120.0    # hinge (phi) joint acceleration limit, deg/s^2
tilt_accel_deg_s2: 120.0     # tilt (beta) joint acceleration limit, deg/s^2
horizontal_margin_deg: 0.0   # palms may not go below horizontal by more than this
settle_dwell_s: 1.5          # dwell at the end of each step so the part can settle, s (falls of the example
                             # parts took up to 1.0 s after the motion in the simulator; 0.5 was too short)
