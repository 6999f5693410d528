"""Boundary validation helpers and atomic writes."""

import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.io import atomic_write, atomic_write_text
from zestnav.validation import as_points, as_transform, check_unit_interval


def test_points_shape_and_finiteness():
    assert as_points(np.zeros((0, 3))).shape == (0, 3)
    assert as_points([]).shape == (0, 3)
    with pytest.raises(InputError, match="points: expected shape"):
        as_points(np.zeros((4, 2)))
    with pytest.raises(InputError, match="non-finite"):
        as_points([[0.0, np.nan, 1.0]])
    with pytest.raises(InputError, match="numeric"):
        as_points(np.array([["a", "b", "c"]]))


def test_rigid_transform_checks():
    T = np.eye(4)
    assert as_transform(T).shape == (4, 4)
    S = np.eye(4)
    S[0, 0] = 2.0
    with pytest.raises(InputError, match="orthonormal"):
        as_transform(S)
    R = np.eye(4)
    R[2, 2] = -1.0
    with pytest.raises(InputError, match="reflection"):
        as_transform(R)
    B = np.eye(4)
    B[3, 0] = 1.0
    with pytest.raises(InputError, match="bottom row"):
        as_transform(B)


def test_unit_interval():
    check_unit_interval(np.array([0.0, 0.5, np.nan, 1.0]), "v")
    with pytest.raises(InputError, match=r"v: values must lie in \[0, 1\]"):
        check_unit_interval(np.array([0.2, 1.5]), "v")


def test_atomic_write_leaves_old_file_on_error(tmp_path):
    target = tmp_path / "f.txt"
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_write(target, "w") as fh:
            fh.write("new partial")
            raise RuntimeError("crash")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]


def test_atomic_write_uses_normal_file_permissions(tmp_path):
    import os
    import stat

    target = tmp_path / "g.txt"
    atomic_write_text(target, "x")
    umask = os.umask(0o022)
    os.umask(umask)
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o666 & ~umask, "not mkstemp's 0600"
    os.chmod(target, 0o600)
    atomic_write_text(target, "y")
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o600, "replacing keeps the old file's mode"


def test_config_dump_keeps_long_strings_valid_yaml():
    import yaml

    from zestnav.config import _yaml_scalar

    long = "word " * 60
    assert yaml.safe_load(f"key: {_yaml_scalar(long)}")["key"] == long
