# One step of a homing plan (CONTRACT.md section 3, in radians).
uint8 CW=0
uint8 CCW=1

uint8 direction             # CW or CCW tilt
float64 phi                 # opening at which the tilt is made, rad
float64[] waypoints_hinge   # device path: hinge (= phi) of each waypoint, rad
float64[] waypoints_tilt    # device path: tilt (= beta) of each waypoint, rad; same length
PalmState[] belief          # every state the part can be in after this step
float64 phi_margin          # how far phi may be off before the step's outcome can change, rad
