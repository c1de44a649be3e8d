# Right triangle with legs 70 and 40 mm: three distinct edges, a simple asymmetric test part.
name: right_triangle
units: mm
vertices: [[0, 0], [70, 0], [0, 40]]
