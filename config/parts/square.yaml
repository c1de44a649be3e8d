# Square 50 mm: rotational symmetry of order 4, every edge looks the same (one symmetry class).
name: square
units: mm
vertices: [[0, 0], [50, 0], [50, 50], [0, 50]]
