# Non-isosceles trapezoid (parallel sides 90 and 45 mm, 40 mm apart, one slanted side steeper): four distinct edges, no symmetry.
name: trapezoid
units: mm
vertices: [[0, 0], [90, 0], [65, 40], [20, 40]]
