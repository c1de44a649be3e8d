"""Planner for the two-palm parts orienter: homing plans (tilt sequences) that bring a part to a goal state."""
