"""Simulator for the two-palm parts orienter: pymunk physics of a part in the V, for executing and checking plans."""
