# Parameters of the planner node, in ROS parameter file layout.
# Device limits (opening range, start pose, palm length) come from config/device.yaml.
palm_planner:
  ros__parameters:
    mu_min: 0.0                 # lowest friction coefficient the plan must work for
    mu_max: 0.2                 # highest friction coefficient the plan must work for
    phi_resolution_deg: 0.05    # how finely critical openings are located, deg
    search_time_budget_s: 60.0  # the node: one request (motion library + search) gets this long; palm-plan: one search, s
    fall_time_s: 0.4            # a falling part lands within this long while the palms turn on (12 deg at device.yaml's 30 deg/s), s
    min_phi_margin_deg: 0.25    # full tilts closer than this to a change of their map are not used (the simulator disagreed there), deg
    pivot_tie_deg: 3.0          # frictionless plans: a state left where its two pivots fail within this tilt of each other may fall either way (README "Pivot ties"), deg
