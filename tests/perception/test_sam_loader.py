"""The SAM / SAM 2 loading code, run against fake ``torch`` / ``segment_anything`` / ``sam2``
modules (no weights exist on this machine; nothing is downloaded)."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from zestnav.perception import SamSegmenter, SamUnavailableError, SegmentationConfig, make_segmenter
from zestnav.perception.config import SamConfig


class _FakeModel:
    def __init__(self, checkpoint: str) -> None:
        with open(checkpoint, "rb") as f:
            if f.read(4) != b"SAM!":
                raise RuntimeError("invalid load key")
        self.device = None

    def to(self, device: str) -> "_FakeModel":
        self.device = device
        return self


class _FakeGenerator:
    last_kwargs: dict = {}

    def __init__(self, model: _FakeModel, **kwargs) -> None:
        assert isinstance(model, _FakeModel)
        type(self).last_kwargs = kwargs

    def generate(self, rgb: np.ndarray) -> list[dict]:
        h, w = rgb.shape[:2]
        left = np.zeros((h, w), bool)
        left[:, : w // 2] = True
        return [{"segmentation": left, "area": int(left.sum()), "predicted_iou": 0.9}]


@pytest.fixture()
def fake_sam(monkeypatch):
    monkeypatch.setitem(sys.modules, "torch", types.ModuleType("torch"))  # only imported, never used
    sa = types.ModuleType("segment_anything")
    sa.sam_model_registry = {"default": _FakeModel, "vit_b": _FakeModel}
    sa.SamAutomaticMaskGenerator = _FakeGenerator
    monkeypatch.setitem(sys.modules, "segment_anything", sa)
    sam2 = types.ModuleType("sam2")
    amg = types.ModuleType("sam2.automatic_mask_generator")
    amg.SAM2AutomaticMaskGenerator = _FakeGenerator
    bs = types.ModuleType("sam2.build_sam")
    bs.build_sam2 = lambda config_file, ckpt, device="cuda": _FakeModel(ckpt).to(device)
    for name, mod in (("sam2", sam2), ("sam2.automatic_mask_generator", amg), ("sam2.build_sam", bs)):
        monkeypatch.setitem(sys.modules, name, mod)
    return _FakeGenerator


def _cfg(path, **kw) -> SegmentationConfig:
    return SegmentationConfig(method="sam", sam=SamConfig(checkpoint_path=str(path), **kw))


@pytest.mark.parametrize("variant", ["sam", "sam2"])
def test_loads_from_local_checkpoint_and_segments(tmp_path, fake_sam, variant) -> None:
    ckpt = tmp_path / "model.pth"
    ckpt.write_bytes(b"SAM!weights")
    model_type = "vit_b" if variant == "sam" else "configs/sam2.1/sam2.1_hiera_t.yaml"
    seg = make_segmenter(_cfg(ckpt, variant=variant, model_type=model_type, points_per_side=8))
    assert isinstance(seg, SamSegmenter)
    labels = seg.segment(np.zeros((30, 40, 3), np.uint8))
    assert labels.shape == (30, 40) and labels.max() == 2
    assert (labels[:, :20] == 1).all() and (labels[:, 20:] == 2).all()
    assert fake_sam.last_kwargs["points_per_side"] == 8


@pytest.mark.parametrize("variant", ["sam", "sam2"])
def test_wrong_checkpoint_is_a_clear_error(tmp_path, fake_sam, variant) -> None:
    ckpt = tmp_path / "not_sam.pth"
    ckpt.write_bytes(b"garbage")
    with pytest.raises(SamUnavailableError, match="cannot load"):
        make_segmenter(_cfg(ckpt, variant=variant)).segment(np.zeros((8, 8, 3), np.uint8))


def test_unknown_model_type(tmp_path, fake_sam) -> None:
    ckpt = tmp_path / "model.pth"
    ckpt.write_bytes(b"SAM!")
    with pytest.raises(SamUnavailableError, match="model_type"):
        make_segmenter(_cfg(ckpt, model_type="vit_x")).segment(np.zeros((8, 8, 3), np.uint8))


def test_missing_package(tmp_path, monkeypatch) -> None:
    ckpt = tmp_path / "model.pth"
    ckpt.write_bytes(b"SAM!")
    monkeypatch.setitem(sys.modules, "torch", types.ModuleType("torch"))
    monkeypatch.setitem(sys.modules, "segment_anything", None)  # import fails
    with pytest.raises(SamUnavailableError, match=r"pip install zestnav\[sam\]"):
        make_segmenter(_cfg(ckpt)).segment(np.zeros((8, 8, 3), np.uint8))
    monkeypatch.setitem(sys.modules, "torch", None)
    with pytest.raises(SamUnavailableError, match="torch"):
        make_segmenter(_cfg(ckpt)).segment(np.zeros((8, 8, 3), np.uint8))
