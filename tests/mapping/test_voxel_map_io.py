"""VoxelMap save/load: round trip and damaged files (DESIGN §3)."""

import os

import numpy as np
import pytest

from zestnav.errors import MapFileError
from zestnav.mapping import VoxelMap
from zestnav.mapping.config import MapConfig


def _map():
    vm = VoxelMap(MapConfig(resolution_m=0.2, max_range_m=6.0, kappa0=0.7))
    rng = np.random.default_rng(2)
    pts = rng.uniform(-5, 5, size=(300, 3))
    vals = np.where(rng.random(300) < 0.5, rng.random(300), np.nan)
    vm.insert_scan(pts, [0.1, 0.2, 0.3], values=vals)
    vm.insert_scan(pts * 0.7, [1.0, 0.0, 0.5], values=vals[::-1])
    return vm


def _same(a, b):
    assert a.config == b.config and a.n_voxels == b.n_voxels
    ka, kb = a.voxel_keys(), b.voxel_keys()
    oa, ob = np.lexsort(ka.T), np.lexsort(kb.T)
    np.testing.assert_array_equal(ka[oa], kb[ob])
    for x, y in zip(a.counts(), b.counts()):
        np.testing.assert_array_equal(x[oa], y[ob])
    for x, y in zip(a.nig_params(), b.nig_params()):
        np.testing.assert_array_equal(x[oa], y[ob])


@pytest.mark.parametrize("compress", [True, False])
def test_round_trip(tmp_path, compress):
    vm = _map()
    path = tmp_path / "m.npz"
    vm.save(path, compress=compress)
    back = VoxelMap.load(path)
    _same(vm, back)
    assert back.n_observed_voxels == vm.n_observed_voxels > 0
    # the loaded map keeps working (hash rebuilt): inserting into both stays identical
    pts = np.array([[1.0, 1.0, 0.0], [-2.0, 0.5, 0.3]])
    vm.insert_scan(pts, [0, 0, 0], values=[0.4, 0.6])
    back.insert_scan(pts, [0, 0, 0], values=[0.4, 0.6])
    _same(vm, back)
    q1, q2 = vm.query(pts), back.query(pts)
    for k in q1:
        np.testing.assert_array_equal(q1[k], q2[k])


def test_save_is_atomic_and_leaves_no_temp(tmp_path):
    vm = _map()
    path = tmp_path / "sub" / "m.npz"
    vm.save(path)
    vm.save(path)
    assert sorted(os.listdir(path.parent)) == ["m.npz"]


def test_failed_save_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "m.npz"
    old = _map()
    old.save(path)
    new = VoxelMap(MapConfig(resolution_m=0.2, max_range_m=6.0, kappa0=0.7))
    new.insert_scan([[1.0, 0.0, 0.0]], [0.0, 0.0, 0.0])

    def crash(fh, **arrays):  # writes part of an archive, then the "disk fills up"
        fh.write(b"PK\x03\x04 partial")
        raise OSError("No space left on device")

    monkeypatch.setattr(np, "savez_compressed", crash)
    with pytest.raises(OSError, match="No space"):
        new.save(path)
    assert sorted(os.listdir(tmp_path)) == ["m.npz"]  # no temporary file left behind
    _same(old, VoxelMap.load(path))                    # readers still see the old, whole map


def test_empty_map_round_trip(tmp_path):
    vm = VoxelMap()
    vm.save(tmp_path / "e.npz")
    back = VoxelMap.load(tmp_path / "e.npz")
    assert back.n_voxels == 0


def test_truncated_file(tmp_path):
    path = tmp_path / "m.npz"
    _map().save(path)
    data = path.read_bytes()
    for cut in (10, len(data) // 2, len(data) - 30):
        bad = tmp_path / f"t{cut}.npz"
        bad.write_bytes(data[:cut])
        with pytest.raises(MapFileError):
            VoxelMap.load(bad)


def test_corrupted_bytes(tmp_path):
    path = tmp_path / "m.npz"
    _map().save(path, compress=False)
    data = bytearray(path.read_bytes())
    rng = np.random.default_rng(0)
    for trial in range(5):
        bad = bytearray(data)
        pos = rng.integers(200, len(bad) - 200, size=8)
        for p in pos:
            bad[p] ^= 0xFF
        f = tmp_path / f"c{trial}.npz"
        f.write_bytes(bytes(bad))
        with pytest.raises(MapFileError):
            VoxelMap.load(f)


def test_garbage_missing_and_foreign_files(tmp_path):
    g = tmp_path / "g.npz"
    g.write_bytes(b"not a zip file at all" * 10)
    with pytest.raises(MapFileError):
        VoxelMap.load(g)
    with pytest.raises(MapFileError, match="no such"):
        VoxelMap.load(tmp_path / "missing.npz")
    npy = tmp_path / "array.npz"
    with open(npy, "wb") as fh:
        np.save(fh, np.arange(3))  # a plain .npy under an .npz name
    with pytest.raises(MapFileError):
        VoxelMap.load(npy)
    f = tmp_path / "foreign.npz"
    np.savez(f, a=np.arange(3))
    with pytest.raises(MapFileError, match="missing"):
        VoxelMap.load(f)


def _rewrite(src, dst, **changes):
    with np.load(src) as z:
        d = {k: z[k] for k in z.files}
    d.update(changes)
    np.savez(dst, **d)


def test_incompatible_or_inconsistent_contents(tmp_path):
    path = tmp_path / "m.npz"
    vm = _map()
    vm.save(path)
    n = vm.n_voxels
    cases = {
        "version": dict(version=np.array(99)),
        "header": dict(n_voxels=np.arange(3)),
        "format": dict(format=np.array("octomap")),
        "configuration": dict(config_json=np.array('{"resolution_m": -1}')),
        "shapes": dict(alpha=np.ones(n - 1, np.float32)),
        "counts": dict(beta=np.full(n, np.nan, np.float32)),
        "duplicate": dict(keys=np.zeros(n, np.int64)),
        "NIG": dict(nig=np.zeros((4, vm.n_observed_voxels))),
        "view ranges": dict(nig_range_m=np.full(vm.n_observed_voxels, -1.0, np.float32)),
    }
    for name, change in cases.items():
        bad = tmp_path / f"{name}.npz"
        _rewrite(path, bad, **change)
        with pytest.raises(MapFileError, match=name):
            VoxelMap.load(bad)
    bad = tmp_path / "n_text.npz"
    _rewrite(path, bad, n_voxels=np.array("many"))
    with pytest.raises(MapFileError, match="bad header"):
        VoxelMap.load(bad)


def test_view_ranges_round_trip_and_older_files_load_without_them(tmp_path):
    vm = VoxelMap(MapConfig(value_near_range_m=1.5))
    pts = np.array([[1.05, 0.05, 0.05], [2.05, 0.05, 0.05], [3.05, 0.05, 0.05]])
    vm.insert_values(pts, [0.8, 0.7, 0.6], ranges_m=[1.0, 2.0, 3.0])
    vm.insert_values(pts[:1], [0.6])  # no range: fused, range untouched
    path = tmp_path / "m.npz"
    vm.save(path)
    back = VoxelMap.load(path)
    np.testing.assert_allclose(back.query(pts)["view_range_m"], [1.0, 2.0, 3.0])
    _same(vm, back)
    # the rule acts on the loaded ranges: voxel 0 was seen near (1.0 m), so a 2 m view is skipped
    assert back.insert_values(pts[:1], [0.0], ranges_m=[2.0]).n_value_voxels == 0
    assert back.insert_values(pts[1:2], [0.0], ranges_m=[2.5]).n_value_voxels == 1
    old = tmp_path / "old.npz"
    with np.load(path) as z:
        np.savez(old, **{k: z[k] for k in z.files if k != "nig_range_m"})
    np.testing.assert_array_equal(VoxelMap.load(old).query(pts)["view_range_m"], np.inf)
