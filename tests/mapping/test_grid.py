"""GridMap geometry and validation (DESIGN §2)."""

import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.mapping import GridMap


def test_cell_centre_convention():
    g = GridMap.from_arrays(0.5, origin_xy=(-1.0, 2.0), cvar=np.zeros((4, 6)))
    assert g.shape == (4, 6)
    np.testing.assert_allclose(g.cell_center(0, 0), [-0.75, 2.25])
    np.testing.assert_allclose(g.cell_center(3, 5), [-1.0 + 5.5 * 0.5, 2.0 + 3.5 * 0.5])
    iy, ix = g.world_to_cell([[-0.75, 2.25], [1.74, 3.9], [-1.01, 2.0]])
    assert iy.tolist() == [0, 3, 0] and ix.tolist() == [0, 5, -1]
    assert g.contains_xy([[-0.75, 2.25], [-1.01, 2.0]]).tolist() == [True, False]
    assert g.extent_xy == (-1.0, 2.0, 2.0, 4.0)


def test_layers_are_copied_and_read_only():
    a = np.ones((3, 3))
    g = GridMap.from_arrays(0.1, cvar=a)
    a[0, 0] = 5.0
    assert g["cvar"][0, 0] == 1.0
    with pytest.raises(ValueError):
        g["cvar"][0, 0] = 2.0


def test_with_defaults_and_with_layers():
    g = GridMap.from_arrays(0.1, cvar=np.ones((2, 3))).with_defaults(count=4.0)
    assert set(g.layers) >= {"cvar", "count", "occupancy", "known"}
    assert g["count"].max() == 4.0
    g2 = g.with_layers(cvar=np.zeros((2, 3)))
    assert g2["cvar"].max() == 0.0 and g["cvar"].max() == 1.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(resolution_m=0.0, layers={"cvar": np.zeros((2, 2))}), "resolution_m"),
        (dict(resolution_m=0.1, layers={}), "layers"),
        (dict(resolution_m=0.1, layers={"cvar": np.zeros((2, 2)), "count": np.zeros((3, 2))}), "count"),
        (dict(resolution_m=0.1, layers={"cvar": np.zeros(4)}), "cvar"),
        (dict(resolution_m=0.1, layers={"cvar": np.zeros((2, 2))}, origin_xy=(np.nan, 0.0)), "origin_xy"),
        (dict(resolution_m=0.1, layers={"cvar": np.zeros((2, 2))}, origin_xy=(0.0, 0.0, 0.0)), "origin_xy"),
        (dict(resolution_m="fine", layers={"cvar": np.zeros((2, 2))}), "resolution_m"),
        (dict(resolution_m=0.1, layers={"cvar": np.zeros((2, 2))}, origin_xy=("a", "b")), "origin_xy"),
        (dict(resolution_m=0.1, layers={"cvar": [["x", "y"]]}), "cvar"),
    ],
)
def test_invalid_grids_raise(kwargs, match):
    with pytest.raises(InputError, match=match):
        GridMap(**kwargs)


def test_missing_layer_message():
    g = GridMap.from_arrays(0.1, cvar=np.zeros((2, 2)))
    with pytest.raises(KeyError, match="no layer 'count'"):
        g["count"]
