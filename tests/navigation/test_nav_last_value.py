"""The last-value layer of the ``zest_last_value`` ablation."""

import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.mapping.grid import GridMap
from zestnav.navigation.last_value import LastValueLayer


def test_last_value_overwrites_and_averages_within_one_call():
    layer = LastValueLayer(0.1, tile=4)
    pts = np.array([[0.05, 0.05, 0.0], [0.06, 0.04, 0.0], [1.05, -0.55, 0.0]])
    assert layer.insert(pts, np.array([0.2, 0.4, 0.9])) == 2
    g = GridMap.from_arrays(0.1, (-1.0, -1.0), count=np.zeros((25, 25)))
    s = layer.sample(g)
    iy, ix = g.world_to_cell(np.array([[0.05, 0.05], [1.05, -0.55], [0.5, 0.5]]))
    assert s[iy[0], ix[0]] == pytest.approx(0.3)       # mean of the call's two values
    assert s[iy[1], ix[1]] == pytest.approx(0.9)       # other tile, negative coordinates
    assert np.isnan(s[iy[2], ix[2]])
    layer.insert(pts[:1], np.array([0.7]))              # a later answer replaces, no averaging
    assert layer.sample(g)[iy[0], ix[0]] == pytest.approx(0.7)
    assert layer.n_cells == 2


def test_last_value_ignores_nan_and_rejects_bad_shapes():
    layer = LastValueLayer(0.1)
    assert layer.insert(np.zeros((2, 3)), np.array([np.nan, np.nan])) == 0
    with pytest.raises(InputError, match="values"):
        layer.insert(np.zeros((2, 3)), np.zeros(3))
    with pytest.raises(InputError, match="resolution_m"):
        LastValueLayer(0.0)
