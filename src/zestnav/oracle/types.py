"""Request and answer records shared by every oracle backend, and the ``Oracle`` protocol."""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from zestnav.errors import InputError

__all__ = ["OracleRequest", "OracleAnswer", "Oracle", "as_rgb_u8", "failed_answer", "answer_from_text"]


def as_rgb_u8(image: Any, name: str = "image") -> NDArray[np.uint8]:
    """Return ``image`` as an (H, W, 3) uint8 RGB array (RGBA drops alpha, gray is repeated).

    Raises
    ------
    InputError
        If ``image`` is not a uint8 array of shape (H, W), (H, W, 3) or (H, W, 4).
    """
    arr = np.asarray(image)
    if arr.dtype != np.uint8:
        raise InputError(f"{name}: expected dtype uint8, got {arr.dtype}")
    if arr.ndim == 2:
        arr = np.repeat(arr[:, :, None], 3, axis=2)
    elif arr.ndim == 3 and arr.shape[2] == 4:
        arr = arr[:, :, :3]
    elif not (arr.ndim == 3 and arr.shape[2] == 3):
        raise InputError(f"{name}: expected shape (H, W), (H, W, 3) or (H, W, 4), got {arr.shape}")
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise InputError(f"{name}: empty image {arr.shape}")
    return np.ascontiguousarray(arr)


@dataclasses.dataclass(frozen=True, eq=False)
class OracleRequest:
    """One question to the oracle: the marked image and its regions.

    Attributes
    ----------
    image : ndarray, (H, W, 3) uint8
        The marked image the model sees (RGBA or gray are converted to RGB on construction).
    labels : ndarray, (H, W) int32
        Region ids 1..N (0 = no region) of the marked image.
    n_regions : int
        N, the number of values asked for.
    class_image : ndarray, (H, W) int32 or None
        Ground-truth class ids (only :class:`~zestnav.oracle.SimulatedOracle` uses it).
    request_id : str
        Caller's identifier; the simulated oracle derives its random stream from it, so equal
        ids give equal answers.

    Raises
    ------
    InputError
        On construction, if shapes, dtypes or ``n_regions`` are inconsistent.
    """

    image: NDArray[np.uint8]
    labels: NDArray[np.int32]
    n_regions: int
    class_image: NDArray[np.int32] | None = None
    request_id: str = "request"

    def __post_init__(self) -> None:
        image = as_rgb_u8(self.image, "OracleRequest.image")
        labels = np.asarray(self.labels)
        if labels.ndim != 2 or not np.issubdtype(labels.dtype, np.integer):
            raise InputError(
                f"OracleRequest.labels: expected an (H, W) integer array, got {labels.dtype} {labels.shape}"
            )
        if labels.shape != image.shape[:2]:
            raise InputError(
                f"OracleRequest.labels: shape {labels.shape} does not match the image {image.shape[:2]}"
            )
        if isinstance(self.n_regions, bool) or not isinstance(self.n_regions, int | np.integer):
            raise InputError(f"OracleRequest.n_regions: expected an int, got {self.n_regions!r}")
        n = int(self.n_regions)
        if n < 1:
            raise InputError(f"OracleRequest.n_regions: must be >= 1, got {n}")
        lab_min, lab_max = int(labels.min()), int(labels.max())
        if lab_min < 0 or lab_max > n:
            raise InputError(
                f"OracleRequest.labels: ids must lie in 0..n_regions={n}, got {lab_min}..{lab_max}"
            )
        class_image = self.class_image
        if class_image is not None:
            class_image = np.asarray(class_image)
            if class_image.shape != labels.shape or not np.issubdtype(class_image.dtype, np.integer):
                raise InputError(
                    "OracleRequest.class_image: expected an integer array of shape "
                    f"{labels.shape}, got {class_image.dtype} {class_image.shape}"
                )
            class_image = class_image.astype(np.int32, copy=False)
        if not isinstance(self.request_id, str):
            raise InputError(f"OracleRequest.request_id: expected a str, got {type(self.request_id).__name__}")
        object.__setattr__(self, "image", image)
        object.__setattr__(self, "labels", labels.astype(np.int32, copy=False))
        object.__setattr__(self, "n_regions", n)
        object.__setattr__(self, "class_image", class_image)


@dataclasses.dataclass(frozen=True, eq=False)
class OracleAnswer:
    """One oracle sample for one request.

    Attributes
    ----------
    values : ndarray, (n_regions,) float
        Traversability of region i+1 at position i, in [0, 1]; NaN where the answer gave none.
    raw_text : str
        The model's text exactly as received (or as the simulated oracle wrote it).
    model : str
        Model that answered (as reported by the endpoint when it says).
    latency_s : float
        Seconds from sending the request to the complete answer (including retries); for the
        simulated oracle a draw from its latency model (it does not sleep).
    prompt_tokens, completion_tokens : int or None
        Usage of the HTTP request this answer came from, attributed to its first answer (the
        others of a native ``n > 1`` request carry None, so sums over answers are totals).
    sample_index : int
        0-based index of this sample among the request's samples.
    error : str or None
        Why the answer is unusable or partial (parse problems, refusals); None when clean.
    cached : bool
        True when the answer came from the on-disk cache.
    attempts : int
        HTTP attempts spent (1 = no retry); 0 for non-network backends.
    """

    values: NDArray[np.float64]
    raw_text: str
    model: str
    latency_s: float
    prompt_tokens: int | None = None
    completion_tokens: int | None = None
    sample_index: int = 0
    error: str | None = None
    cached: bool = False
    attempts: int = 0

    @property
    def n_valid(self) -> int:
        """Number of regions with a finite value."""
        return int(np.isfinite(self.values).sum())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN as None)."""
        return {
            "values": [None if not np.isfinite(v) else float(v) for v in self.values],
            "raw_text": self.raw_text,
            "model": self.model,
            "latency_s": float(self.latency_s),
            "prompt_tokens": self.prompt_tokens,
            "completion_tokens": self.completion_tokens,
            "sample_index": int(self.sample_index),
            "error": self.error,
            "cached": bool(self.cached),
            "attempts": int(self.attempts),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> OracleAnswer:
        """Inverse of :meth:`to_dict`."""
        values = np.array([np.nan if v is None else float(v) for v in data["values"]], dtype=np.float64)
        return cls(
            values=values,
            raw_text=str(data["raw_text"]),
            model=str(data["model"]),
            latency_s=float(data["latency_s"]),
            prompt_tokens=data.get("prompt_tokens"),
            completion_tokens=data.get("completion_tokens"),
            sample_index=int(data.get("sample_index", 0)),
            error=data.get("error"),
            cached=bool(data.get("cached", False)),
            attempts=int(data.get("attempts", 0)),
        )


def failed_answer(n_regions: int, model: str, error: str, *, latency_s: float = 0.0,
                  sample_index: int = 0, raw_text: str = "") -> OracleAnswer:
    """An answer with every value NaN and ``error`` set (a failed query)."""
    return OracleAnswer(
        values=np.full(n_regions, np.nan), raw_text=raw_text, model=model, latency_s=float(latency_s),
        sample_index=sample_index, error=error,
    )


@runtime_checkable
class Oracle(Protocol):
    """What every backend provides."""

    @property
    def name(self) -> str:
        """Short backend name, e.g. ``"openai:gpt-4o"`` or ``"sim"``."""
        ...

    def query(self, request: OracleRequest) -> list[OracleAnswer]:
        """Answer ``request``: one :class:`OracleAnswer` per sample (``samples_per_query``)."""
        ...


def answer_from_text(text: str, n: int, strict: bool, model: str, latency_s: float, k: int,
                     **extra: Any) -> OracleAnswer:
    """Build an answer by parsing ``text`` under the parse policy.

    Lenient: the parsed values, with ``error`` describing any repair ("partial answer: ...")
    or, when nothing was found, why (refusal, no list). Strict: a flawed answer gives all NaN
    and ``error = "strict parse failed: ..."``. Never raises on any text.
    """
    from zestnav.oracle.errors import OracleParseError
    from zestnav.oracle.parse import parse_traversability_detailed

    try:
        res = parse_traversability_detailed(text, n, strict=strict)
        values = res.values
        if res.source == "none":
            error: str | None = "; ".join(res.issues)
        else:
            error = ("partial answer: " + "; ".join(res.issues)) if res.issues else None
    except OracleParseError as exc:
        values = np.full(n, np.nan)
        error = f"strict parse failed: {exc}"
    return OracleAnswer(
        values=values, raw_text=text, model=model, latency_s=latency_s, sample_index=k, error=error, **extra
    )
