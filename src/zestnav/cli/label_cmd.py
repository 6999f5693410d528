"""``zest label IMAGE``: segment a photo, number its regions, ask the oracle, write the results.

Outputs in ``--out`` (default ``out/label``):

``marked.png``
    The numbered image exactly as sent to the model (before JPEG/PNG encoding).
``overlay.png``
    The photo tinted by each region's traversability (red 0 -> green 1, grey: no answer) with
    a colour bar.
``labels.png``
    The label image (16-bit PNG, pixel value = region id).
``result.json``
    ``n_regions``, ``values`` (per-region mean over samples, ``null`` where missing),
    ``model``, ``backend``, ``latency_s`` (max over samples), ``raw_answer`` (first sample),
    ``error``, ``prompt_tokens``/``completion_tokens`` (summed; also ``tokens``:
    ``{prompt, completion, total}``), ``samples`` (every answer),
    ``regions`` (id, anchor, pixel count, value), ``prompt``, ``endpoint``, timings.

Backends (default ``openai``; with ``--config``, that file's ``oracle.backend``): ``openai`` (any \
OpenAI-compatible endpoint: ``$OPENAI_API_KEY``, ``$OPENAI_BASE_URL``
or ``--base-url``; the model from ``--model`` or ``$ZEST_ORACLE_MODEL``, else ``oracle.model``), ``sim`` \
(needs ``--class-image``: a PNG of integer class ids with the same
size as the photo; the simulated oracle answers from those ground-truth classes and cannot rate a
real photo), ``replay`` (answers recorded earlier in ``--cache-dir``; never uses the network).

Exit codes: 0 success, 1 the backend failed (HTTP errors after retries, replay miss), 2 bad
input or configuration (including a missing API key / base URL, with what to set).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import typer

__all__ = ["register", "read_image", "load_class_table"]


def read_image(path: Path) -> Any:
    """Read an image file as RGB/RGBA/gray uint8 (16-bit images are scaled to 8 bits).

    Raises
    ------
    InputError
        Missing or unreadable file.
    """
    import cv2
    import numpy as np

    from zestnav.errors import InputError

    if not path.is_file():
        raise InputError(f"IMAGE: file not found: {path}")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError(f"IMAGE: cannot be decoded as an image: {path}")
    if img.dtype == np.uint16:
        img = (img / 257.0).round().astype(np.uint8)
    elif img.dtype != np.uint8:
        raise InputError(f"IMAGE: unsupported pixel type {img.dtype}: {path}")
    if img.ndim == 3 and img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    elif img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGBA)
    return img


def _read_class_image(path: Path, shape: tuple[int, int]) -> Any:
    import cv2
    import numpy as np

    from zestnav.errors import InputError

    if not path.is_file():
        raise InputError(f"--class-image: file not found: {path}")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None or img.ndim != 2 or img.dtype not in (np.uint8, np.uint16):
        raise InputError(f"--class-image: expected a single-channel 8/16-bit PNG of class ids: {path}")
    if img.shape != shape:
        raise InputError(f"--class-image: size {img.shape} differs from the image {shape}")
    return img.astype(np.int32)


def load_class_table(path: Path | None) -> dict[int, tuple[float, float]]:
    """Class id -> (mean, std) for the simulated oracle.

    ``path`` is either a YAML mapping ``{id: [mean, std]}`` or a simulator terrain file
    (``zestnav.sim`` format); None uses the simulator's default terrains.

    Raises
    ------
    ConfigError
        Unreadable or invalid file.
    """
    import yaml

    from zestnav.errors import ConfigError

    if path is not None:
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError) as exc:
            raise ConfigError(f"--class-table {path}: cannot be read ({exc})") from None
        if isinstance(data, dict) and data and all(isinstance(k, int) for k in data):
            table = {}
            for k, v in data.items():
                if not (isinstance(v, list | tuple) and len(v) == 2):
                    raise ConfigError(f"--class-table {path}: class {k}: expected [mean, std], got {v!r}")
                table[int(k)] = (float(v[0]), float(v[1]))
            return table
    from zestnav.sim.terrain import default_terrains, load_terrains

    terrains = load_terrains(path) if path is not None else default_terrains()
    return {int(cid): (float(t.trav_mean), float(t.trav_std)) for cid, t in terrains.items()}


def _json_float(x: float) -> float | None:
    import math

    return float(x) if math.isfinite(x) else None


def _run(
    image_path: Path,
    *,
    segmenter: str | None,
    backend: str | None,
    out: Path,
    config_path: Path | None,
    profile_path: Path | None,
    model: str | None,
    base_url: str | None,
    samples: int | None,
    max_regions: int | None,
    cache_dir: Path | None,
    class_image_path: Path | None,
    class_table_path: Path | None,
    seed: int,
    strict: bool,
    sam_checkpoint: Path | None,
) -> dict[str, Any]:
    import cv2
    import numpy as np

    from zestnav.config import load_config
    from zestnav.errors import InputError
    from zestnav.io import atomic_write_bytes, atomic_write_text
    from zestnav.oracle.labeling import label_image, traversability_overlay
    from zestnav.oracle.profile import load_profile
    from zestnav.perception.segmentation import make_segmenter

    cfg = load_config(config_path)
    ocfg = cfg.oracle
    changes: dict[str, Any] = {}
    if backend is not None:
        changes["backend"] = backend
    elif config_path is None:
        changes["backend"] = "openai"  # without a config file, label with a real VLM
    if model is not None:
        changes["model"] = model
    if base_url is not None:
        from zestnav.oracle.config import check_http_url

        changes["base_url"] = check_http_url(base_url, "--base-url")
    if samples is not None:
        changes["samples_per_query"] = samples
    if cache_dir is not None:
        changes["cache_dir"] = str(cache_dir)
    if profile_path is not None:
        changes["profile"] = str(profile_path)
    if strict:
        changes["parse_policy"] = "strict"
    if changes:
        ocfg = ocfg.replace(**changes)
    scfg = cfg.segmentation
    seg_changes: dict[str, Any] = {}
    if segmenter is not None:
        seg_changes["method"] = segmenter
    if max_regions is not None:
        seg_changes["max_regions"] = max_regions
    if sam_checkpoint is not None:
        seg_changes["sam"] = {**scfg.sam.model_dump(), "checkpoint_path": str(sam_checkpoint)}
    if seg_changes:
        scfg = scfg.replace(**seg_changes)

    image = read_image(image_path)
    profile = load_profile(ocfg.profile)
    oracle, class_image, endpoint = _make_oracle(ocfg, profile, image, class_image_path, class_table_path, seed)
    seg = make_segmenter(scfg)
    result = label_image(image, seg, oracle, class_image=class_image, request_id=image_path.name,
                         marks_config=scfg.marks)
    n = result.n_regions
    answers = result.answers
    first = answers[0] if answers else None
    if first is None:
        raise InputError("the oracle returned no answer")
    overlay = traversability_overlay(image, result.labels, result.values)
    out.mkdir(parents=True, exist_ok=True)

    def png(arr: Any) -> bytes:
        a = arr if arr.ndim == 2 else cv2.cvtColor(arr, cv2.COLOR_RGB2BGR)
        ok, buf = cv2.imencode(".png", a)
        if not ok:  # pragma: no cover
            raise InputError("could not encode a PNG")
        return buf.tobytes()

    atomic_write_bytes(out / "marked.png", png(result.marked))
    atomic_write_bytes(out / "overlay.png", png(overlay))
    atomic_write_bytes(out / "labels.png", png(result.labels.astype(np.uint16)))
    pixels = np.bincount(result.labels.ravel(), minlength=n + 1)[1:]
    tokens_p = [a.prompt_tokens for a in answers if a.prompt_tokens is not None]
    tokens_c = [a.completion_tokens for a in answers if a.completion_tokens is not None]
    payload = {
        "image": str(image_path),
        "image_size": [int(image.shape[1]), int(image.shape[0])],
        "n_regions": n,
        "values": [_json_float(v) for v in result.values],
        "model": first.model,
        "backend": oracle.name,
        "endpoint": endpoint,
        "latency_s": max(float(a.latency_s) for a in answers),
        "raw_answer": first.raw_text,
        "error": first.error,
        "prompt_tokens": sum(tokens_p) if tokens_p else None,
        "completion_tokens": sum(tokens_c) if tokens_c else None,
        "tokens": {
            "prompt": sum(tokens_p) if tokens_p else None,
            "completion": sum(tokens_c) if tokens_c else None,
            "total": sum(tokens_p) + sum(tokens_c) if tokens_p or tokens_c else None,
        },
        "cached": all(a.cached for a in answers),
        "samples": [a.to_dict() for a in answers],
        "regions": [
            {"id": i + 1, "anchor_row": int(result.anchors[i, 0]), "anchor_col": int(result.anchors[i, 1]),
             "pixels": int(pixels[i]), "value": _json_float(result.values[i])}
            for i in range(n)
        ],
        "segmenter": scfg.method,
        "prompt": getattr(oracle, "prompt", None)(n) if callable(getattr(oracle, "prompt", None)) else None,
        "timings_ms": {k: 1000.0 * v for k, v in result.timings_s.items()},
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "outputs": ["marked.png", "overlay.png", "labels.png", "result.json"],
    }
    atomic_write_text(out / "result.json", json.dumps(payload, indent=2) + "\n")
    return payload


def _make_oracle(ocfg: Any, profile: Any, image: Any, class_image_path: Path | None,
                 class_table_path: Path | None, seed: int) -> tuple[Any, Any, str | None]:
    from zestnav.errors import InputError
    from zestnav.oracle.cache import CachedOracle, ReplayOracle
    from zestnav.oracle.openai_backend import OpenAIOracle
    from zestnav.oracle.simulated import SimulatedOracle

    if ocfg.backend == "sim":
        if class_image_path is None:
            raise InputError(
                "--backend sim needs --class-image CLASSES.png (integer ground-truth class id per pixel, "
                "same size as the image): the simulated oracle answers from known classes and cannot "
                "rate a real photo. Use --backend openai (a real VLM) or --backend replay instead."
            )
        class_image = _read_class_image(class_image_path, image.shape[:2])
        oracle: Any = SimulatedOracle(load_class_table(class_table_path), ocfg, seed=seed)
        if ocfg.cache_dir:
            oracle = CachedOracle(oracle, ocfg.cache_dir)
        return oracle, class_image, None
    live = OpenAIOracle(ocfg, profile)
    if ocfg.backend == "replay":
        if not ocfg.cache_dir:
            raise InputError("--backend replay needs --cache-dir DIR (or oracle.cache_dir) holding recorded answers")
        return _PromptingReplay(ReplayOracle(ocfg.cache_dir, keyer=live, config=ocfg), live), None, live.base_url
    live.check_configured()
    oracle = CachedOracle(live, ocfg.cache_dir) if ocfg.cache_dir else live
    return _PromptingReplay(oracle, live), None, live.base_url


class _PromptingReplay:
    """Forward ``query`` and ``name`` to ``inner``; ``prompt(n)`` from the OpenAI oracle."""

    def __init__(self, inner: Any, live: Any) -> None:
        self._inner = inner
        self._live = live

    @property
    def name(self) -> str:
        return self._inner.name

    def query(self, request: Any) -> Any:
        return self._inner.query(request)

    def prompt(self, n: int) -> str:
        return self._live.prompt(n)


def register(app: typer.Typer) -> None:
    """Attach ``zest label`` to ``app``."""

    @app.command("label")
    def label(
        image: Path = typer.Argument(..., help="Photo to label (PNG/JPEG; RGB, RGBA or gray; 8 or 16 bit)."),
        segmenter: str = typer.Option(None, "--segmenter", help="slic | felzenszwalb | sam (default: config)."),
        backend: str = typer.Option(
            None, "--backend", help="openai | sim | replay (default: openai; with --config, its oracle.backend)."
        ),
        out: Path = typer.Option(Path("out/label"), "--out", help="Output directory."),
        config: Path = typer.Option(None, "--config", help="ZeST-Nav YAML config file."),
        profile: Path = typer.Option(None, "--profile", help="Robot profile YAML for the prompt."),
        model: str = typer.Option(
            None, "--model", envvar="ZEST_ORACLE_MODEL",
            help="Model name (default: $ZEST_ORACLE_MODEL, else the config's oracle.model, gpt-4o).",
        ),
        base_url: str = typer.Option(
            None, "--base-url", help="OpenAI-compatible endpoint, e.g. http://localhost:11434/v1."
        ),
        samples: int = typer.Option(None, "--samples", min=1, help="Answers per image (samples_per_query)."),
        max_regions: int = typer.Option(None, "--max-regions", min=1, help="Upper bound on the number of regions."),
        cache_dir: Path = typer.Option(None, "--cache-dir", help="Answer cache directory (records; replay reads it)."),
        class_image: Path = typer.Option(None, "--class-image", help="sim backend: PNG of ground-truth class ids."),
        class_table: Path = typer.Option(
            None, "--class-table", help="sim backend: YAML mapping id -> (mean, std), or a simulator terrain file."
        ),
        seed: int = typer.Option(0, "--seed", help="Seed of the simulated oracle."),
        strict: bool = typer.Option(False, "--strict", help="Strict parse policy (a flawed answer counts as failed)."),
        sam_checkpoint: Path = typer.Option(
            None, "--sam-checkpoint", help="SAM checkpoint file (with --segmenter sam)."
        ),
    ) -> None:
        """Segment IMAGE, number its regions, ask the oracle for their traversability, write the results."""
        from zestnav.errors import ConfigError, ZestError
        from zestnav.oracle.errors import OracleBackendError, OracleNotConfiguredError, ReplayMissError

        if segmenter is not None and segmenter not in ("slic", "felzenszwalb", "sam"):
            typer.echo(f"error: --segmenter must be slic, felzenszwalb or sam, got {segmenter!r}", err=True)
            raise typer.Exit(2)
        if backend is not None and backend not in ("openai", "sim", "replay"):
            typer.echo(f"error: --backend must be openai, sim or replay, got {backend!r}", err=True)
            raise typer.Exit(2)
        try:
            payload = _run(
                image, segmenter=segmenter, backend=backend, out=out, config_path=config, profile_path=profile,
                model=model, base_url=base_url, samples=samples, max_regions=max_regions, cache_dir=cache_dir,
                class_image_path=class_image, class_table_path=class_table, seed=seed, strict=strict,
                sam_checkpoint=sam_checkpoint,
            )
        except OracleNotConfiguredError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        except (OracleBackendError, ReplayMissError) as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(1) from None
        except (ConfigError, ZestError, ValueError) as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        except OSError as exc:  # e.g. an unwritable --out
            typer.echo(f"error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), err=True)
            raise typer.Exit(2) from None
        n_valid = sum(v is not None for v in payload["values"])
        typer.echo(
            f"{payload['n_regions']} regions, {n_valid} rated by {payload['backend']} "
            f"(model {payload['model']}, {payload['latency_s']:.2f} s)"
            + (f"; note: {payload['error']}" if payload["error"] else "")
        )
        typer.echo(f"wrote {os.fspath(out)}/: marked.png overlay.png labels.png result.json")
