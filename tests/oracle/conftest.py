"""Shared fixtures of the oracle tests: a small synthetic scene with known classes."""

from __future__ import annotations

import numpy as np
import pytest

from zestnav.oracle import OracleRequest

CLASS_TABLE = {0: (1.0, 0.0), 1: (0.5, 0.05), 2: (0.0, 0.0), 3: (0.8, 0.1)}


def make_scene(h: int = 30, w: int = 40):
    """3 vertical stripes of regions; classes: pavement | grass | obstacle; plus a mixed strip."""
    labels = np.zeros((h, w), np.int32)
    labels[:, : w // 4] = 1
    labels[:, w // 4 : w // 2] = 2
    labels[:, w // 2 : 3 * w // 4] = 3
    labels[:, 3 * w // 4 :] = 4
    classes = np.zeros((h, w), np.int32)
    classes[:, w // 4 : w // 2] = 1
    classes[:, w // 2 : 3 * w // 4] = 2
    classes[:, 3 * w // 4 :] = 1
    classes[: h // 2, 3 * w // 4 :] = 2  # region 4: half grass, half obstacle
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, size=(h, w, 3), dtype=np.uint8)
    return image, labels, classes


@pytest.fixture
def scene():
    return make_scene()


@pytest.fixture
def request_factory(scene):
    image, labels, classes = scene

    def make(request_id: str = "r0") -> OracleRequest:
        return OracleRequest(image=image, labels=labels, n_regions=4, class_image=classes, request_id=request_id)

    return make
