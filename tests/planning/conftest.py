"""Hand-built grids for the planning tests."""

from __future__ import annotations

import numpy as np
import pytest

from zestnav.mapping.grid import GridMap


def make_grid(h, w, res=0.1, cvar=0.8, count=5.0, occupancy=None):
    """Uniform grid with optional occupancy (H, W) array."""
    layers = dict(cvar=np.full((h, w), cvar, dtype=float), count=np.full((h, w), count, dtype=float))
    layers["occupancy"] = np.zeros((h, w)) if occupancy is None else np.asarray(occupancy, dtype=float)
    return GridMap.from_arrays(res, (0.0, 0.0), **layers)


def clutter_grid(seed, h=60, w=60, res=0.1, n_blocks=10):
    """Random rectangles as obstacles, CVaR that varies smoothly, counts that vary; the corners
    (start at bottom-left, goal at top-right) kept free."""
    rng = np.random.default_rng(seed)
    occ = np.zeros((h, w))
    for _ in range(n_blocks):
        cy, cx = rng.integers(0, h), rng.integers(0, w)
        ry, rx = rng.integers(2, 6, size=2)
        occ[max(0, cy - ry):cy + ry, max(0, cx - rx):cx + rx] = 1.0
    occ[:12, :12] = 0.0
    occ[-12:, -12:] = 0.0
    yy, xx = np.mgrid[0:h, 0:w]
    phase = rng.uniform(0, 2 * np.pi, size=2)
    cvar = 0.55 + 0.35 * np.sin(xx / 7.0 + phase[0]) * np.cos(yy / 9.0 + phase[1])
    count = rng.uniform(0.0, 6.0, size=(h, w))
    return GridMap.from_arrays(res, (0.0, 0.0), cvar=cvar, count=count, occupancy=occ)


def maze_grid():
    """A 6 m x 6 m maze (0.1 m cells): two walls with one gap each, at opposite ends, so the only
    route from the bottom-left to the top-right snakes through both gaps."""
    h = w = 60
    occ = np.zeros((h, w))
    occ[18:21, :] = 1.0          # wall 1 at y in [1.8, 2.1) m
    occ[18:21, 48:56] = 0.0      # gap 1 near the right end, x in [4.8, 5.6)
    occ[39:42, :] = 1.0          # wall 2 at y in [3.9, 4.2) m
    occ[39:42, 4:12] = 0.0       # gap 2 near the left end, x in [0.4, 1.2)
    return make_grid(h, w, occupancy=occ)


class _Maps:
    make_grid = staticmethod(make_grid)
    clutter_grid = staticmethod(clutter_grid)
    maze_grid = staticmethod(maze_grid)


@pytest.fixture
def maps():
    """Grid builders (test modules cannot import conftest under --import-mode=importlib)."""
    return _Maps
