"""ZeST-Nav: zero-shot LLM traversability navigation.

Pipeline stages, one subpackage each (see ``DESIGN`` notes in the README):

- :mod:`zestnav.perception` — camera model, segmentation and numbered marks.
- :mod:`zestnav.oracle` — prompt, VLM backends, parsing, asynchronous queries.
- :mod:`zestnav.mapping` — NIG math, sparse voxel map, pillar compression, :class:`GridMap`.
- :mod:`zestnav.risk` — VaR / CVaR of the Student-t posterior (exact and fast).
- :mod:`zestnav.planning` — footprint cost, RRT*, optimal grid search.
- :mod:`zestnav.control` — MPPI with speed conditioning.
- :mod:`zestnav.sim` — worlds, rendered camera, LiDAR, robot.
- :mod:`zestnav.navigation` — the closed ZeST loop and baselines.
- :mod:`zestnav.cli` — the ``zest`` command.

Importing :mod:`zestnav` is cheap: subpackages are imported on demand.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("zestnav")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0"

__all__ = ["__version__"]
