import numpy as np

from palm_planner.geometry import signed_area
from palm_sim.decompose import convex_pieces


def _convex(piece):
    n = len(piece)
    for k in range(n):
        o, a, b = piece[k - 1], piece[k], piece[(k + 1) % n]
        if (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]) < -1e-12:
            return False
    return True


def test_convex_outline_is_one_piece():
    pieces = convex_pieces(np.array([[0, 0], [2, 0], [2, 1], [1, 1], [0, 1]], float))
    assert len(pieces) == 1
    assert abs(signed_area(pieces[0]) - 2.0) < 1e-12


def test_non_convex_outlines_are_covered_by_convex_pieces():
    outlines = [
        [[0, 0], [60, 0], [60, 12], [12, 12], [12, 40], [0, 40]],        # L, ccw
        [[0, 40], [12, 40], [12, 12], [60, 12], [60, 0], [0, 0]],        # L, cw
        [[0, 0], [10, 0], [10, 10], [5, 2], [0, 10]],                    # notch
        [[0, 0], [30, 0], [30, 10], [20, 10], [20, 30], [10, 30], [10, 10], [0, 10]],  # T
    ]
    for outline in outlines:
        poly = np.array(outline, float)
        pieces = convex_pieces(poly)
        assert len(pieces) >= 2
        assert all(_convex(p) for p in pieces)
        assert abs(sum(signed_area(p) for p in pieces) - abs(signed_area(poly))) < 1e-9
