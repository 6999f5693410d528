"""Segmentation + numbered marks: speed and quality of our SLIC next to scikit-image's ``slic``.

Run: ``.venv/bin/python benchmarks/bench_segment.py [--repeats 5] [--segments 50]``

Speed: the real field images of ``../shared/data/real-images`` (override with
``$ZEST_REAL_IMAGES``) resized to 640x480, milliseconds per image (best of the repeats, then
the median over the images) for segmentation, marks, and both, with the same number of SLIC
seeds for every SLIC variant. References in the same run: ``skimage.segmentation.slic`` and
``cv2.ximgproc`` SLICO at full resolution.

Quality:
- synthetic 640x480 images with known regions (textured Voronoi cells): boundary recall
  (ground-truth boundary pixels within 2 px of a predicted boundary), undersegmentation error
  (Neubert & Protzel 2012) and achievable segmentation accuracy;
- real images (no ground truth): explained variation of the colours (Moore et al. 2008) and the
  boundary recall of scikit-image's boundaries by ours (agreement with the reference).

Writes ``benchmarks/results/segment.json`` and the README figure ``docs/figures/marks_example.png``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from common import best_of, print_table, write_json

from zestnav.perception import (
    MarksConfig,
    SegmentationConfig,
    SlicConfig,
    draw_marks,
    make_segmenter,
)

ROOT = Path(__file__).resolve().parent.parent
FIG = ROOT / "docs" / "figures" / "marks_example.png"


def real_images_dir() -> Path:
    env = os.environ.get("ZEST_REAL_IMAGES")
    return Path(env) if env else ROOT.parent / "shared" / "data" / "real-images"


def load_real_images(size: tuple[int, int] = (640, 480)) -> dict[str, np.ndarray]:
    d = real_images_dir()
    out: dict[str, np.ndarray] = {}
    if not d.is_dir():
        print(f"real images not found at {d} (set ZEST_REAL_IMAGES); reporting synthetic images only")
        return out
    for p in sorted(d.glob("*.png")):
        bgr = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        if bgr is None:
            continue
        if bgr.ndim == 3 and bgr.shape[2] == 4:
            rgb = cv2.cvtColor(bgr, cv2.COLOR_BGRA2RGB)
        elif bgr.ndim == 2:
            rgb = cv2.cvtColor(bgr, cv2.COLOR_GRAY2RGB)
        else:
            rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        interp = cv2.INTER_AREA if rgb.shape[1] > size[0] else cv2.INTER_LINEAR
        out[p.stem] = cv2.resize(rgb, size, interpolation=interp)
    return out


def synthetic_image(seed: int, h: int = 480, w: int = 640, n_cells: int = 14) -> tuple[np.ndarray, np.ndarray]:
    """Textured Voronoi cells: (rgb uint8, ground-truth ids)."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform([0, 0], [h, w], size=(n_cells, 2))
    yy, xx = np.mgrid[:h, :w]
    d = (yy[..., None] - pts[:, 0]) ** 2 + (xx[..., None] - pts[:, 1]) ** 2
    gt = np.argmin(d, axis=2).astype(np.int32)
    base = rng.uniform(30, 225, size=(n_cells, 3))
    img = base[gt]
    shade = cv2.resize(rng.normal(0, 12, size=(h // 40, w // 40)), (w, h), interpolation=cv2.INTER_CUBIC)
    img = img + shade[..., None] + rng.normal(0, 10, size=img.shape)
    return np.clip(img, 0, 255).astype(np.uint8), gt


def boundaries(labels: np.ndarray) -> np.ndarray:
    b = np.zeros(labels.shape, bool)
    b[:, :-1] |= labels[:, 1:] != labels[:, :-1]
    b[:-1, :] |= labels[1:, :] != labels[:-1, :]
    return b


def boundary_recall(pred: np.ndarray, ref: np.ndarray, tol_px: int = 2) -> float:
    ref_b = boundaries(ref)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * tol_px + 1, 2 * tol_px + 1))
    near = cv2.dilate(boundaries(pred).astype(np.uint8), k) > 0
    return float(near[ref_b].mean()) if ref_b.any() else 1.0


def contingency(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    p = np.unique(pred, return_inverse=True)[1].ravel()
    g = np.unique(gt, return_inverse=True)[1].ravel()
    ng = g.max() + 1
    return np.bincount(p * ng + g, minlength=(p.max() + 1) * ng).reshape(p.max() + 1, ng)


def undersegmentation_error(pred: np.ndarray, gt: np.ndarray) -> float:
    c = contingency(pred, gt)
    size = c.sum(axis=1, keepdims=True)
    m = np.minimum(c, size - c)
    return float(m[c > 0].sum() / pred.size)


def asa(pred: np.ndarray, gt: np.ndarray) -> float:
    return float(contingency(pred, gt).max(axis=1).sum() / pred.size)


def explained_variation(pred: np.ndarray, rgb: np.ndarray) -> float:
    x = rgb.reshape(-1, 3).astype(np.float64)
    lab = np.unique(pred, return_inverse=True)[1].ravel()
    cnt = np.bincount(lab)
    mu = x.mean(axis=0)
    num = 0.0
    for c in range(3):
        m = np.bincount(lab, weights=x[:, c]) / cnt
        num += float((cnt * (m - mu[c]) ** 2).sum())
    den = float(((x - mu) ** 2).sum())
    return num / den if den > 0 else 1.0


def make_methods(n_seg: int) -> dict[str, tuple[str, object]]:
    """name -> (kind, callable image -> labels). kind 'ours' goes through our pipeline."""
    from skimage.segmentation import felzenszwalb, slic

    def cfg(**kw) -> SegmentationConfig:
        slic_kw = {k: kw.pop(k) for k in list(kw) if k in ("backend", "iterations")}
        return SegmentationConfig(max_regions=n_seg, slic=SlicConfig(n_segments=n_seg, **slic_kw), **kw)

    m: dict[str, tuple[str, object]] = {}
    m["zest slic numba 320x240 (default)"] = ("ours", make_segmenter(cfg()).segment)
    m["zest slic numba 160x120"] = ("ours", make_segmenter(cfg(max_working_pixels=160 * 120)).segment)
    m["zest slic numba 640x480"] = ("ours", make_segmenter(cfg(max_working_pixels=None)).segment)
    m["zest slic numba 320x240, 5 it"] = ("ours", make_segmenter(cfg(iterations=5)).segment)
    m["zest slic opencv 320x240"] = ("ours", make_segmenter(cfg(backend="opencv")).segment)
    m["zest felzenszwalb 320x240"] = (
        "ours", make_segmenter(SegmentationConfig(method="felzenszwalb", max_regions=n_seg)).segment
    )

    def ref_skimage(img: np.ndarray) -> np.ndarray:
        return slic(img, n_segments=n_seg, compactness=10.0, max_num_iter=10, start_label=1, channel_axis=-1)

    def ref_opencv(img: np.ndarray) -> np.ndarray:
        region = int(round(np.sqrt(img.shape[0] * img.shape[1] / n_seg)))
        sp = cv2.ximgproc.createSuperpixelSLIC(
            cv2.cvtColor(img, cv2.COLOR_RGB2Lab), algorithm=cv2.ximgproc.SLICO, region_size=region, ruler=10.0
        )
        sp.iterate(10)
        sp.enforceLabelConnectivity(25)
        return sp.getLabels()

    def ref_felz(img: np.ndarray) -> np.ndarray:
        return felzenszwalb(img, scale=300.0, sigma=0.8, min_size=int(0.003 * img.shape[0] * img.shape[1]))

    m["ref skimage slic 640x480"] = ("ref", ref_skimage)
    m["ref opencv slico 640x480"] = ("ref", ref_opencv)
    m["ref skimage felzenszwalb 640x480"] = ("ref", ref_felz)
    return m


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--segments", type=int, default=50, help="SLIC seeds = max_regions for every method")
    args = ap.parse_args(argv)
    n_seg = args.segments

    images = load_real_images()
    synth = [synthetic_image(s) for s in range(4)]
    methods = make_methods(n_seg)
    marks_cfg = MarksConfig()

    # warm up numba (compilation is cached on disk, but loading still costs once)
    warm = synth[0][0]
    draw_marks(warm, make_segmenter(SegmentationConfig()).segment(warm), config=marks_cfg)

    speed_imgs = list(images.values()) or [s[0] for s in synth]
    rows = []
    results: dict[str, dict] = {}
    ref_key = "ref skimage slic 640x480"
    ref_labels_real = {name: methods[ref_key][1](img) for name, img in images.items()}
    for name, (kind, fn) in methods.items():
        seg_ms, marks_ms, both_ms, ns = [], [], [], []
        for img in speed_imgs:
            labels = fn(img)
            lab1 = _ensure1(labels)
            seg_ms.append(best_of(lambda: fn(img), repeats=args.repeats)["min_s"] * 1e3)
            marks_ms.append(best_of(lambda: draw_marks(img, lab1, config=marks_cfg), repeats=args.repeats)["min_s"] * 1e3)
            both_ms.append(
                best_of(lambda: draw_marks(img, _ensure1(fn(img)), config=marks_cfg), repeats=args.repeats)["min_s"] * 1e3
            )
            ns.append(int(len(np.unique(labels))))
        br, ue, aa = [], [], []
        for img, gt in synth:
            lab = fn(img)
            br.append(boundary_recall(lab, gt))
            ue.append(undersegmentation_error(lab, gt))
            aa.append(asa(lab, gt))
        ev, agree = [], []
        for iname, img in images.items():
            lab = fn(img)
            ev.append(explained_variation(lab, img))
            agree.append(boundary_recall(lab, ref_labels_real[iname]))
        r = {
            "kind": kind,
            "segment_ms": statistics.median(seg_ms),
            "marks_ms": statistics.median(marks_ms),
            "segment_plus_marks_ms": statistics.median(both_ms),
            "segment_ms_per_image": seg_ms,
            "n_regions_median": statistics.median(ns),
            "synthetic_boundary_recall_2px": statistics.fmean(br),
            "synthetic_undersegmentation_error": statistics.fmean(ue),
            "synthetic_asa": statistics.fmean(aa),
            "real_explained_variation": statistics.fmean(ev) if ev else None,
            "real_boundary_recall_of_skimage_2px": statistics.fmean(agree) if agree else None,
        }
        results[name] = r
        rows.append([
            name, r["segment_ms"], r["marks_ms"], r["segment_plus_marks_ms"], r["n_regions_median"],
            r["synthetic_boundary_recall_2px"], r["synthetic_undersegmentation_error"], r["synthetic_asa"],
            r["real_explained_variation"] if ev else "-", r["real_boundary_recall_of_skimage_2px"] if agree else "-",
        ])
        print(f"  measured {name}", file=sys.stderr, flush=True)

    ref_ms = results[ref_key]["segment_ms"]
    for row, name in zip(rows, results):
        results[name]["speedup_vs_skimage_slic"] = ref_ms / results[name]["segment_ms"]
        row.insert(4, f"{ref_ms / results[name]['segment_ms']:.1f}x")
    print_table(
        f"Segmentation on {len(speed_imgs)} {'real' if images else 'synthetic'} images at 640x480, "
        f"{n_seg} SLIC seeds (ms: best of {args.repeats}, median over images)",
        ["method", "segment ms", "marks ms", "seg+marks ms", "speed vs skimage", "N", "BR@2px (synth)",
         "UE (synth)", "ASA (synth)", "EV (real)", "BR of skimage (real)"],
        rows,
    )

    # README figure
    fig_src = images.get("mountain_bike_trail_raw") if images else None
    if fig_src is None:
        fig_src = speed_imgs[0]
    seg = make_segmenter(SegmentationConfig())
    marked = draw_marks(fig_src, seg.segment(fig_src), config=marks_cfg)
    FIG.parent.mkdir(parents=True, exist_ok=True)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(marked, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if ok:
        FIG.write_bytes(buf.tobytes())
        print(f"wrote {FIG} ({len(buf) // 1024} kB)")

    write_json("segment", {
        "segments": n_seg,
        "images": sorted(images) or "synthetic",
        "image_size": [640, 480],
        "repeats": args.repeats,
        "methods": results,
        "when": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    })
    return 0


def _ensure1(labels: np.ndarray) -> np.ndarray:
    """Renumber reference-tool labels (which may start at 0 or skip ids) to 1..N for the marks."""
    present = np.bincount(labels.ravel() - labels.min()) > 0
    lut = np.cumsum(present).astype(np.int32)
    return lut[labels - labels.min()]


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
