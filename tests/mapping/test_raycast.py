"""3-D DDA against a brute-force reference (DESIGN §3, Amanatides & Woo)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from zestnav.mapping import _kernels as K

from .raycast_reference import ref_ray_voxels, segment_box_overlap


def dda_cells(o, p):
    return [tuple(int(v) for v in row) for row in K.ray_voxels(np.asarray(o, float), np.asarray(p, float))]


def test_axis_aligned_positive_x():
    cells = dda_cells([0.5, 0.5, 0.5], [9.5, 0.5, 0.5])
    assert cells == [(i, 0, 0) for i in range(9)]


def test_axis_aligned_negative_y_and_z():
    assert dda_cells([0.5, 0.5, 0.5], [0.5, -3.2, 0.5]) == [(0, 0, 0), (0, -1, 0), (0, -2, 0), (0, -3, 0)]
    assert dda_cells([1.5, 2.5, 4.9], [1.5, 2.5, 1.1]) == [(1, 2, 4), (1, 2, 3), (1, 2, 2)]


def test_start_on_voxel_boundary():
    # origin exactly on the face x = 2 (floor -> voxel 2) going -x: voxel 2 is the start voxel
    cells = dda_cells([2.0, 0.5, 0.5], [-1.3, 0.5, 0.5])
    assert cells == [(2, 0, 0), (1, 0, 0), (0, 0, 0), (-1, 0, 0)]
    assert set(cells) == ref_ray_voxels([2.0, 0.5, 0.5], [-1.3, 0.5, 0.5])
    # going +x from a face
    cells = dda_cells([2.0, 0.5, 0.5], [4.5, 0.5, 0.5])
    assert cells == [(2, 0, 0), (3, 0, 0)]


def test_end_on_voxel_boundary():
    # the end point on the face x = 3 belongs to voxel 3 (floor); voxels 0..2 are passed
    assert dda_cells([0.5, 0.5, 0.5], [3.0, 0.5, 0.5]) == [(0, 0, 0), (1, 0, 0), (2, 0, 0)]


def test_zero_length_and_same_voxel():
    assert dda_cells([0.3, 0.3, 0.3], [0.3, 0.3, 0.3]) == []
    assert dda_cells([0.1, 0.2, 0.3], [0.9, 0.8, 0.7]) == []


def test_diagonal_known_case():
    cells = dda_cells([0.5, 0.25, 0.5], [2.5, 1.75, 0.5])
    assert set(cells) == ref_ray_voxels([0.5, 0.25, 0.5], [2.5, 1.75, 0.5])
    assert cells[0] == (0, 0, 0) and (2, 1, 0) not in cells


def test_diagonal_3d_generic_and_through_voxel_corners():
    # generic 3-D diagonal: exactly the voxels the segment meets, in order
    o, p = [0.2, 0.7, 0.4], [3.9, -2.3, 2.6]
    cells = dda_cells(o, p)
    assert set(cells) == ref_ray_voxels(o, p)
    assert _is_connected_walk(cells, (0, 0, 0), (3, -3, 2)) and len(cells) == 3 + 3 + 2
    # the main diagonal crosses every voxel exactly at a corner (a three-way tie): the walk
    # steps x, then y, then z at each corner (lower axis first) and contains every voxel the
    # segment runs through for a positive length
    cells = dda_cells([0.5, 0.5, 0.5], [3.5, 3.5, 3.5])
    assert cells[:4] == [(0, 0, 0), (1, 0, 0), (1, 1, 0), (1, 1, 1)]
    assert len(cells) == 9 and _is_connected_walk(cells, (0, 0, 0), (3, 3, 3))
    assert {(0, 0, 0), (1, 1, 1), (2, 2, 2)} <= set(cells)
    # negative directions through corners of voxels with negative indices
    cells = dda_cells([-0.5, -0.5, 0.5], [-3.5, -3.5, 0.5])
    assert _is_connected_walk(cells, (-1, -1, 0), (-4, -4, 0)) and len(cells) == 6
    assert {(-1, -1, 0), (-2, -2, 0), (-3, -3, 0)} <= set(cells)


def _is_connected_walk(cells, start, end):
    seq = [*cells, end]
    if not cells:
        return start == end
    if cells[0] != start:
        return False
    return all(sum(abs(a - b) for a, b in zip(u, v)) == 1 for u, v in zip(seq[:-1], seq[1:]))


coord = st.floats(-6.0, 6.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=150, deadline=None)
@given(st.tuples(coord, coord, coord), st.tuples(coord, coord, coord))
def test_dda_walk_properties(o, p):
    """Robust to exact ties: a connected walk of N voxels, each touching the segment, that
    contains every voxel the segment runs through for a positive length."""
    cells = dda_cells(o, p)
    start = tuple(int(np.floor(v)) for v in o)
    end = tuple(int(np.floor(v)) for v in p)
    assert _is_connected_walk(cells, start, end)
    assert len(set(cells)) == len(cells)
    assert len(cells) == sum(abs(a - b) for a, b in zip(start, end))
    for c in cells[1:]:
        assert segment_box_overlap(o, p, c, shrink=-1e-9) >= 0.0
    length = float(np.linalg.norm(np.subtract(p, o)))
    if length > 1e-6:
        for c in ref_ray_voxels(o, p):
            if segment_box_overlap(o, p, c, shrink=1e-7) > 1e-7:
                assert c in set(cells)


def test_dda_equals_reference_on_seeded_generic_rays():
    rng = np.random.default_rng(7)
    for _ in range(300):
        o = rng.uniform(-20, 20, 3)
        p = o + rng.normal(size=3) * rng.uniform(0, 15)
        assert set(dda_cells(o, p)) == ref_ray_voxels(o, p)


def test_long_ray_reaches_end_exactly():
    o = np.array([0.123456789, 0.2, 0.3])
    p = np.array([987.654321, -123.456, 45.6789])
    cells = dda_cells(o, p)
    n = sum(abs(int(np.floor(a)) - int(np.floor(b))) for a, b in zip(o, p))
    assert len(cells) == n
    assert _is_connected_walk(cells, cells[0], tuple(int(np.floor(v)) for v in p))
