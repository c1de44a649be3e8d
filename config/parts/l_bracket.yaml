# Non-convex L bracket from the CONTRACT section 2 example (with its given, off-centroid centre of mass).
name: l_bracket
units: mm
vertices: [[0, 0], [60, 0], [60, 12], [12, 12], [12, 40], [0, 40]]
center_of_mass: [18.2, 14.1]
