"""Oracle overhead without the network, and the simulated latency model vs the paper.

Part 1 — on the real field images of ``../shared/data/real-images`` (override with
``$ZEST_REAL_IMAGES``; a synthetic 640x480 image when they are missing) resized to 640x480, after
SLIC + marks (not timed here; see bench_segment.py): milliseconds to encode the marked image
(JPEG and PNG, ours = OpenCV, side by side with Pillow's JPEG encoder), build the prompt and the
chat messages, parse a real-looking answer (ours, side by side with ``json.loads`` of a bare list,
which is the floor of any parser but accepts nothing else), a simulated-oracle query and a cache
hit. Everything the client does per query except waiting for the model.

Part 2 — 20 000 draws of the simulated oracle's latency model against the paper's description
of its GPT-4o latency histogram ("majority of the queries take about 1-2.5 seconds with
occasional outliers taking up to 5 seconds"); writes ``benchmarks/results/oracle_latency_hist.png``.

Run: ``.venv/bin/python benchmarks/bench_oracle.py`` (prints Markdown tables, writes
``benchmarks/results/oracle.json``).
"""

from __future__ import annotations

import io
import json
import statistics
import tempfile
import warnings

import cv2
import numpy as np

from bench_segment import load_real_images, real_images_dir
from common import RESULTS_DIR, best_of, print_table, write_json

from zestnav.oracle import (
    CachedOracle,
    OpenAIOracle,
    OracleConfig,
    OracleRequest,
    SimulatedOracle,
    build_prompt,
    default_profile,
    encode_image,
    image_data_url,
    latency_stats,
    parse_traversability,
    plot_latency_histogram,
    sample_latencies,
)
from zestnav.oracle.config import ImageEncodingConfig
from zestnav.perception.config import SegmentationConfig
from zestnav.perception.marks import draw_marks
from zestnav.perception.segmentation import make_segmenter

REPEATS = 15


def _load_images() -> list[tuple[str, np.ndarray]]:
    """The real images at 640x480 (same loader as bench_segment.py), else one synthetic image."""
    images = [(f"{name}.png", rgb) for name, rgb in load_real_images((640, 480)).items()]
    if images:
        return images
    print(f"no real images in {real_images_dir()}; timing a synthetic 640x480 image instead")
    rng = np.random.default_rng(0)
    coarse = rng.integers(0, 256, size=(12, 16, 3), dtype=np.uint8)
    rgb = cv2.resize(coarse, (640, 480), interpolation=cv2.INTER_CUBIC)
    noise = rng.normal(0.0, 8.0, size=rgb.shape)
    return [("synthetic", np.clip(rgb + noise, 0, 255).astype(np.uint8))]


def _ms(stats: dict[str, float]) -> float:
    return 1000.0 * stats["min_s"]  # best of REPEATS: the machine is shared and noisy


def _pil_jpeg(rgb: np.ndarray, quality: int) -> bytes | None:
    try:
        from PIL import Image
    except ImportError:
        return None
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def part_overhead() -> dict:
    images = _load_images()
    seg = make_segmenter(SegmentationConfig(method="slic"))  # as measured before session 23 (not timed itself)
    profile = default_profile()
    cfg = OracleConfig()
    oracle = OpenAIOracle(cfg, profile)  # only used to build requests; no network
    rows, per_image = [], []
    rng = np.random.default_rng(0)
    have_pil = _pil_jpeg(images[0][1], 90) is not None
    for name, rgb in images:
        labels = seg.segment(rgb)
        n = int(labels.max())
        marked = draw_marks(rgb, labels)
        req = OracleRequest(image=marked, labels=labels, n_regions=n, class_image=labels % 7, request_id=name)
        vals = np.round(rng.random(n), 2)
        fenced = "Here are the values:\n```python\n[" + ", ".join(f"{v:.2f}" for v in vals) + "]\n```"
        lines = "\n".join(f"- **Region {i + 1}**: {v:.2f}" for i, v in enumerate(vals))
        bare = "[" + ", ".join(f"{v:.2f}" for v in vals) + "]"
        jpeg_cfg = ImageEncodingConfig(format="jpeg", jpeg_quality=90)
        png_cfg = ImageEncodingConfig(format="png")
        jpeg = encode_image(marked, jpeg_cfg)
        sim = SimulatedOracle({k: (0.5, 0.1) for k in range(7)}, cfg, seed=0)
        with tempfile.TemporaryDirectory() as tmp:
            cached = CachedOracle(sim, tmp)
            cached.query(req)  # fill
            t_cache = best_of(lambda: cached.query(req), REPEATS)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t = {
                "encode_jpeg": best_of(lambda: encode_image(marked, jpeg_cfg), REPEATS),
                "encode_png": best_of(lambda: encode_image(marked, png_cfg), REPEATS),
                "pil_jpeg_ref": best_of(lambda: _pil_jpeg(marked, 90), REPEATS) if have_pil else None,
                "data_url": best_of(lambda: image_data_url(jpeg, "jpeg"), REPEATS),
                "prompt": best_of(lambda: build_prompt(profile, n), REPEATS),
                "messages_total": best_of(lambda: oracle.build_messages(req), REPEATS),
                "parse_fenced": best_of(lambda: parse_traversability(fenced, n), REPEATS),
                "parse_lines": best_of(lambda: parse_traversability(lines, n), REPEATS),
                "json_loads_ref": best_of(lambda: json.loads(bare), REPEATS),
                "sim_query": best_of(lambda: sim.query(req), REPEATS),
                "cache_hit": t_cache,
            }
        rec = {k: (_ms(v) if v is not None else None) for k, v in t.items()}
        rec.update(image=name, n_regions=n, jpeg_bytes=len(jpeg))
        per_image.append(rec)
        total = rec["messages_total"] + rec["parse_fenced"]
        rows.append([
            name, n, len(jpeg) // 1024, rec["encode_jpeg"], rec["pil_jpeg_ref"] if have_pil else "n/a",
            rec["encode_png"], rec["prompt"], rec["parse_fenced"], rec["parse_lines"], rec["json_loads_ref"],
            rec["sim_query"], rec["cache_hit"], total,
        ])
    print_table(
        f"Oracle client overhead per query, 640x480 marked image, best of {REPEATS} in ms (no network)",
        ["image", "N", "JPEG KiB", "JPEG (cv2)", "JPEG (PIL ref)", "PNG", "prompt", "parse fenced",
         "parse lines", "json.loads ref", "sim query", "cache hit", "messages+parse"],
        rows,
    )
    summary = {
        k: statistics.median([r[k] for r in per_image if r[k] is not None])
        for k in ("encode_jpeg", "encode_png", "pil_jpeg_ref", "data_url", "prompt", "messages_total",
                  "parse_fenced", "parse_lines", "json_loads_ref", "sim_query", "cache_hit")
        if any(r[k] is not None for r in per_image)
    }
    summary["messages_plus_parse"] = statistics.median([r["messages_total"] + r["parse_fenced"] for r in per_image])
    if "pil_jpeg_ref" in summary:
        summary["jpeg_ratio_pil_over_cv2"] = summary["pil_jpeg_ref"] / summary["encode_jpeg"]
    summary["parse_ratio_ours_over_json_loads"] = summary["parse_fenced"] / summary["json_loads_ref"]
    print_table("Median over the images of the best-of times (ms)", ["step", "ms"],
                [[k, v] for k, v in summary.items()])
    return {"per_image_ms": per_image, "median_ms": summary, "repeats": REPEATS, "pil_available": have_pil}


def part_latency() -> dict:
    lat = sample_latencies(20000, np.random.default_rng(0))
    stats = latency_stats(lat)
    share_gt_2p5 = float((lat > 2.5).mean())
    share_gt_4 = float((lat > 4.0).mean())
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    fig_path = RESULTS_DIR / "oracle_latency_hist.png"
    plot_latency_histogram(lat, fig_path, title="Simulated oracle latency")
    rows = [
        ["share in [1, 2.5] s", f"{stats['share_1_to_2p5_s']:.3f}", "majority ('about 1-2.5 s')"],
        ["share > 2.5 s", f"{share_gt_2p5:.3f}", "occasional outliers"],
        ["share > 4 s", f"{share_gt_4:.4f}", "-"],
        ["max", f"{stats['max_s']:.2f} s", "up to 5 s"],
        ["median", f"{stats['p50_s']:.2f} s", "-"],
        ["mean", f"{stats['mean_s']:.2f} s", "-"],
        ["p95", f"{stats['p95_s']:.2f} s", "-"],
    ]
    print_table("Simulated latency model (20 000 draws) vs the paper's GPT-4o histogram",
                ["statistic", "simulated", "paper"], rows)
    print(f"\nwrote {fig_path}")
    return {"latency_stats": stats, "share_gt_2p5_s": share_gt_2p5, "share_gt_4_s": share_gt_4,
            "histogram_png": str(fig_path.relative_to(RESULTS_DIR.parent.parent))}


def main() -> None:
    payload = {"overhead": part_overhead(), "simulated_latency": part_latency()}
    write_json("oracle", payload)


if __name__ == "__main__":
    main()
