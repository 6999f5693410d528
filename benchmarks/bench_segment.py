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

from common import print_table, write_json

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


def synthetic_image(
    seed: int, h: int = 480, w: int = 640, n_cells: int = 14, noise: float = 10.0
) -> tuple[np.ndarray, np.ndarray]:
    """Voronoi cells of random colours with smooth shading and pixel noise of std ``noise``:
    (rgb uint8, ground-truth ids)."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform([0, 0], [h, w], size=(n_cells, 2))
    yy, xx = np.mgrid[:h, :w]
    d = (yy[..., None] - pts[:, 0]) ** 2 + (xx[..., None] - pts[:, 1]) ** 2
    gt = np.argmin(d, axis=2).astype(np.int32)
    base = rng.uniform(30, 225, size=(n_cells, 3))
    img = base[gt]
    shade = cv2.resize(rng.normal(0, 12, size=(h // 40, w // 40)), (w, h), interpolation=cv2.INTER_CUBIC)
    img = img + shade[..., None] + rng.normal(0, noise, size=img.shape)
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


def _res_name(max_pixels: int | None) -> str:
    """Working resolution of a 640x480 input for a ``max_working_pixels`` budget."""
    if max_pixels is None or max_pixels >= 640 * 480:
        return "640x480"
    s = np.sqrt(max_pixels / (640 * 480))
    return f"{int(640 * s)}x{int(480 * s)}"


def make_methods(n_seg: int) -> dict[str, tuple[str, object]]:
    """name -> (kind, callable image -> labels). kind 'ours' goes through our pipeline."""
    from skimage.segmentation import felzenszwalb, slic

    def cfg(**kw) -> SegmentationConfig:
        slic_kw = {k: kw.pop(k) for k in list(kw) if k in ("backend", "iterations")}
        return SegmentationConfig(method="slic", max_regions=n_seg, slic=SlicConfig(n_segments=n_seg, **slic_kw),
                                  **kw)

    m: dict[str, tuple[str, object]] = {}
    default = SegmentationConfig()  # its working resolution and SLIC iterations (the loop's segmenter is Felzenszwalb)
    m[f"zest slic numba (slic defaults: {_res_name(default.max_working_pixels)}, {default.slic.iterations} it)"] = (
        "ours", make_segmenter(cfg()).segment
    )
    for px in (160 * 120, 240 * 180, 320 * 240, None):
        for it in (5, 10):
            if px == default.max_working_pixels and it == default.slic.iterations:
                continue
            m[f"zest slic numba {_res_name(px)}, {it} it"] = (
                "ours", make_segmenter(cfg(max_working_pixels=px, iterations=it)).segment
            )
    m[f"zest slic opencv {_res_name(default.max_working_pixels)}"] = (
        "ours", make_segmenter(cfg(backend="opencv")).segment
    )
    m[f"zest felzenszwalb {_res_name(default.max_working_pixels)}"] = (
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
    synth = [synthetic_image(s, noise=3.0 if s < 2 else 10.0) for s in range(4)]
    methods = make_methods(n_seg)
    marks_cfg = MarksConfig()

    # warm up numba (compilation is cached on disk, but loading still costs once)
    warm = synth[0][0]
    draw_marks(warm, make_segmenter(SegmentationConfig(method="slic")).segment(warm), config=marks_cfg)

    speed_imgs = list(images.values()) or [s[0] for s in synth]
    rows = []
    results: dict[str, dict] = {}
    ref_key = "ref skimage slic 640x480"
    ref_labels_real = {name: methods[ref_key][1](img) for name, img in images.items()}
    # timing: methods interleaved in a shuffled order within each repeat, so that load changes
    # on the shared machine hit every method alike; best (min) of the repeats per image
    rng = np.random.default_rng(0)
    n_img = len(speed_imgs)
    t_seg = {k: [np.inf] * n_img for k in methods}
    t_marks = {k: [np.inf] * n_img for k in methods}
    t_both = {k: [np.inf] * n_img for k in methods}
    n_regions = {k: [0] * n_img for k in methods}

    def clock(f) -> float:
        t0 = time.perf_counter()
        f()
        return (time.perf_counter() - t0) * 1e3

    for i, img in enumerate(speed_imgs):
        lab1 = {}
        for name, (_, fn) in methods.items():
            lab1[name] = _ensure1(fn(img))
            n_regions[name][i] = int(lab1[name].max())
            draw_marks(img, lab1[name], config=marks_cfg)
        order = list(methods)
        for _ in range(args.repeats):
            rng.shuffle(order)
            for name in order:
                fn = methods[name][1]
                t_seg[name][i] = min(t_seg[name][i], clock(lambda: fn(img)))
                t_marks[name][i] = min(t_marks[name][i], clock(lambda: draw_marks(img, lab1[name], config=marks_cfg)))
                t_both[name][i] = min(
                    t_both[name][i], clock(lambda: draw_marks(img, _ensure1(fn(img)), config=marks_cfg))
                )
        print(f"  timed image {i + 1}/{n_img}", file=sys.stderr, flush=True)

    for name, (kind, fn) in methods.items():
        seg_ms, marks_ms, both_ms, ns = t_seg[name], t_marks[name], t_both[name], n_regions[name]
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
        f"{n_seg} SLIC seeds (ms: best of {args.repeats} interleaved runs in shuffled order, median over images)",
        ["method", "segment ms", "marks ms", "seg+marks ms", "speed vs skimage", "N", "BR@2px (synth)",
         "UE (synth)", "ASA (synth)", "EV (real)", "BR of skimage (real)"],
        rows,
    )

    # README figure
    fig_src = images.get("mountain_bike_trail_raw") if images else None
    if fig_src is None:
        fig_src = speed_imgs[0]
    seg = make_segmenter(SegmentationConfig(method="slic"))  # the figure shows SLIC's 40 regions
    marked = draw_marks(fig_src, seg.segment(fig_src), config=marks_cfg)
    FIG.parent.mkdir(parents=True, exist_ok=True)
    save_png_small(marked, FIG)
    panels = []
    for title, fn in (
        ("zest SLIC (numba)", seg.segment),
        ("skimage slic", lambda im: _ensure1(methods["ref skimage slic 640x480"][1](im))),
        ("zest Felzenszwalb", make_segmenter(SegmentationConfig(method="felzenszwalb")).segment),
    ):
        small = cv2.resize(fig_src, (320, 240), interpolation=cv2.INTER_AREA)
        p = draw_marks(small, fn(small), config=marks_cfg)
        head = np.full((22, p.shape[1], 3), 255, np.uint8)
        cv2.putText(head, title, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
        panels.append(np.concatenate([head, p], axis=0))
    save_png_small(np.concatenate(panels, axis=1), FIG.with_name("segmenters_compare.png"))

    write_json("segment", {
        "segments": n_seg,
        "images": sorted(images) or "synthetic",
        "image_size": [640, 480],
        "repeats": args.repeats,
        "methods": results,
        "when": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    })
    return 0


def save_png_small(rgb: np.ndarray, path: Path) -> None:
    """PNG with a 256-colour palette (keeps README figures well under 300 kB)."""
    from PIL import Image

    Image.fromarray(rgb).quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(
        path, optimize=True
    )
    print(f"wrote {path} ({path.stat().st_size // 1024} kB)")


def _ensure1(labels: np.ndarray) -> np.ndarray:
    """Renumber reference-tool labels (which may start at 0 or skip ids) to 1..N for the marks."""
    present = np.bincount(labels.ravel() - labels.min()) > 0
    lut = np.cumsum(present).astype(np.int32)
    return lut[labels - labels.min()]


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
