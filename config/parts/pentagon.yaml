# Irregular convex pentagon, no symmetry: all 5 edges statically stable (10 states), one vertex with mu_crit ~0.15 so friction up to 0.2 can roll that edge.
name: pentagon
units: mm
vertices: [[0, 30], [27, 0], [69, 16], [56, 61], [29, 77]]
