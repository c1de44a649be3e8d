"""Driver for the two-palm parts orienter: executes plans as streamed hinge and tilt setpoints."""
