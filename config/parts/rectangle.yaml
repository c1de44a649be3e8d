# Rectangle 80 x 30 mm: rotational symmetry of order 2, so goals are symmetry classes of two edges.
name: rectangle
units: mm
vertices: [[0, 0], [80, 0], [80, 30], [0, 30]]
