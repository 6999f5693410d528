"""The CoNVOI-style baseline: candidate paths drawn on the image, the oracle picks one.

CoNVOI (Sathyamoorthy et al., 2024) asks a VLM to choose among path proposals drawn on the
camera image; a classical LiDAR obstacle avoider then follows the chosen path. As in the ZeST
paper's comparison, the behaviour prompt asks for the path that is traversable and obstacle
free and leads towards the goal. There is no map memory: each decision sees one image.

The oracle package answers *region* prompts; a path-choice prompt needs its own answer type,
so it lives here: :class:`PathChoiceRequest` / :class:`PathChoiceAnswer`, the
:class:`PathChoiceOracle` protocol, the seeded :class:`SimulatedPathChoiceOracle` (scores each
drawn path by the true traversability of the pixels it covers, plus goal alignment and
Gaussian noise), and :class:`OpenAIPathChoiceOracle` for any OpenAI-compatible VLM.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import cv2
import numpy as np
from numpy.typing import NDArray

from zestnav.errors import InputError
from zestnav.navigation.config import ConvoiConfig

__all__ = [
    "PathChoiceRequest", "PathChoiceAnswer", "PathChoiceOracle", "SimulatedPathChoiceOracle",
    "OpenAIPathChoiceOracle", "make_path_choice_oracle", "check_path_choice_backend", "candidate_arcs",
    "project_paths", "draw_candidates",
    "parse_path_choice", "PATH_CHOICE_PROMPT",
]

_PALETTE = [(255, 64, 64), (64, 160, 255), (255, 200, 0), (160, 64, 255), (0, 220, 120),
            (255, 120, 200), (0, 200, 220), (255, 140, 0), (120, 255, 0), (200, 200, 200),
            (255, 255, 255), (120, 120, 255)]

PATH_CHOICE_PROMPT = (
    "You are guiding a small skid-steer ground robot ({robot}). The image is its front camera. "
    "{n} numbered candidate paths are drawn on the ground. The goal is {goal}. Choose the path that is "
    "traversable and obstacle free for this robot (avoid walls, trees, rocks, water and mud; short or tall "
    "grass is passable) and leads towards the goal. Answer with the number of one path only."
)


@dataclass(frozen=True)
class PathChoiceRequest:
    """One path-choice query.

    Attributes
    ----------
    image : (H, W, 3) uint8
        The camera image with the candidates drawn and numbered (what a VLM sees).
    path_masks : (K, H, W) bool
        Pixels each drawn candidate covers (the simulated oracle reads them).
    end_bearing_error_rad : (K,) float
        Angle between each candidate's end point and the goal, seen from the robot.
    class_image : (H, W) int32 or None
        Ground-truth class per pixel (simulated oracle only).
    path_uv : tuple of (m_k, 2) float arrays
        Pixel (u, v) of each candidate's poses that are in view, equally spaced along the path
        on the ground (the simulated oracle scores per metre of path, not per pixel, so the far
        part of a path counts as much as the near part).
    goal_text : str
        Goal description for the prompt (e.g. "8.0 m ahead, 20 degrees to the left").
    request_id : str
    """

    image: NDArray[np.uint8]
    path_masks: NDArray[np.bool_]
    end_bearing_error_rad: NDArray[np.float64]
    class_image: NDArray[np.int32] | None = None
    path_uv: tuple[NDArray[np.float64], ...] = ()
    goal_text: str = "ahead"
    request_id: str = ""

    @property
    def n_paths(self) -> int:
        """Number of candidates K."""
        return int(self.path_masks.shape[0])


@dataclass(frozen=True)
class PathChoiceAnswer:
    """The oracle's choice: ``choice`` in 0..K-1 (None when the answer gave none) and bookkeeping."""

    choice: int | None
    latency_s: float
    raw_text: str = ""
    model: str = ""
    prompt_tokens: int | None = None
    completion_tokens: int | None = None
    error: str | None = None
    scores: tuple[float, ...] = field(default_factory=tuple)


class PathChoiceOracle(Protocol):
    """Answers a :class:`PathChoiceRequest`."""

    name: str

    def choose(self, request: PathChoiceRequest) -> PathChoiceAnswer:
        """Pick one candidate."""
        ...


def parse_path_choice(text: str, n_paths: int) -> int | None:
    """The first integer in ``1..n_paths`` in ``text`` as a 0-based index, or None."""
    for m in re.finditer(r"\d+", text or ""):
        k = int(m.group(0))
        if 1 <= k <= n_paths:
            return k - 1
    return None


def candidate_arcs(state: NDArray[np.float64], goal_xy: NDArray[np.float64],
                   config: ConvoiConfig, step_m: float = 0.1) -> NDArray[np.float64]:
    """Constant-curvature arcs from ``state`` whose end points fan around the goal bearing.

    Parameters
    ----------
    state : (3,) float
        Robot pose (x, y, psi) in the map frame.
    goal_xy : (2,) float
    config : ConvoiConfig
    step_m : float
        Spacing of the returned poses.

    Returns
    -------
    (K, M, 3) float
        K candidate paths of M poses each (x, y, psi), map frame. End bearings relative to the
        robot are clipped to +/- 1.4 rad so every arc starts forward (the camera sees ahead).
    """
    x, y, psi = (float(v) for v in state)
    goal_bearing = np.arctan2(goal_xy[1] - y, goal_xy[0] - x) - psi
    goal_bearing = (goal_bearing + np.pi) % (2 * np.pi) - np.pi
    k = config.n_candidates
    ends = np.clip(goal_bearing + np.linspace(-config.fan_half_angle_rad, config.fan_half_angle_rad, k), -1.4, 1.4)
    length = min(config.length_m, max(1.0, float(np.hypot(goal_xy[0] - x, goal_xy[1] - y)) + 0.5))
    s = np.arange(0.0, length + 1e-9, step_m)
    out = np.empty((k, s.size, 3))
    for i, phi in enumerate(ends):
        # an arc from the origin, heading 0, ending at bearing phi: curvature 2 sin(phi) / chord;
        # for a fixed arc length L, chord = L sin(phi)/phi, so curvature = 2 phi / L.
        kappa = 2.0 * phi / length
        th = kappa * s
        if abs(kappa) < 1e-9:
            xl, yl = s, np.zeros_like(s)
        else:
            xl, yl = np.sin(th) / kappa, (1 - np.cos(th)) / kappa
        c, sn = np.cos(psi), np.sin(psi)
        out[i, :, 0] = x + c * xl - sn * yl
        out[i, :, 1] = y + sn * xl + c * yl
        out[i, :, 2] = psi + th
    return out


def project_paths(paths_map: NDArray[np.float64], T_map_optical: NDArray[np.float64], camera: Any,
                  ground_z: float = 0.0) -> list[NDArray[np.float64]]:
    """Project each path (on the ground at ``ground_z``) into the image.

    Returns one ``(m, 2)`` array of (u, v) pixel coordinates per path, keeping only the poses
    in front of the camera and inside the image (possibly empty).
    """
    T_optical_map = np.linalg.inv(np.asarray(T_map_optical, dtype=np.float64))
    out = []
    for path in np.asarray(paths_map, dtype=np.float64):
        pts = np.column_stack([path[:, 0], path[:, 1], np.full(path.shape[0], ground_z)])
        p_opt = pts @ T_optical_map[:3, :3].T + T_optical_map[:3, 3]
        uv, valid = camera.project(p_opt)
        out.append(np.asarray(uv, dtype=np.float64)[np.asarray(valid, dtype=bool)])
    return out


def draw_candidates(rgb: NDArray[np.uint8], paths_uv: list[NDArray[np.float64]],
                    line_width_px: int = 5) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """Draw numbered candidate paths on a copy of ``rgb``.

    Returns
    -------
    image : (H, W, 3) uint8
        The annotated image.
    masks : (K, H, W) bool
        Pixels covered by each drawn path (before numbering).
    """
    img = np.ascontiguousarray(np.asarray(rgb, dtype=np.uint8)[..., :3]).copy()
    h, w = img.shape[:2]
    masks = np.zeros((len(paths_uv), h, w), dtype=bool)
    for i, uv in enumerate(paths_uv):
        if uv.shape[0] < 2:
            continue
        pts = np.round(uv).astype(np.int32).reshape(-1, 1, 2)
        m = np.zeros((h, w), dtype=np.uint8)
        cv2.polylines(m, [pts], False, 1, thickness=int(line_width_px))
        masks[i] = m.astype(bool)
        cv2.polylines(img, [pts], False, _PALETTE[i % len(_PALETTE)], thickness=int(line_width_px),
                      lineType=cv2.LINE_AA)
    scale = max(0.4, h / 480.0)
    for i, uv in enumerate(paths_uv):
        if uv.shape[0] < 1:
            continue
        u, v = np.round(uv[-1]).astype(int)
        u, v = int(np.clip(u, 8, w - 16)), int(np.clip(v, 14, h - 4))
        label = str(i + 1)
        cv2.putText(img, label, (u, v), cv2.FONT_HERSHEY_SIMPLEX, 0.8 * scale, (0, 0, 0), 4, cv2.LINE_AA)
        cv2.putText(img, label, (u, v), cv2.FONT_HERSHEY_SIMPLEX, 0.8 * scale, _PALETTE[i % len(_PALETTE)], 2,
                    cv2.LINE_AA)
    return img, masks


class SimulatedPathChoiceOracle:
    """Seeded stand-in for a VLM choosing a path: scores paths by the true terrain they cover.

    Score of candidate k: ``0.5 * mean + 0.5 * q10`` of the true traversability means of the
    terrain under its poses that are in view (``request.path_uv``, equally spaced on the ground;
    the pixels of the drawn line when those are not given), ``q10`` = 10th percentile so that a
    short stretch of mud or a wall matters, plus
    ``goal_weight * cos(end bearing error)``, plus N(0, ``choice_noise_std``²). A candidate
    not visible at all scores -inf. The argmax is the answer; latency as the paper's histogram.

    Parameters
    ----------
    class_traversability : mapping int -> (mean, std)
        True traversability per class id (``World.class_traversability()``).
    config : ConvoiConfig
    seed : int
    latency : SimOracleConfig, optional
        Latency model (the same as the region oracle's, ``zestnav.oracle.sample_latencies``).
    """

    name = "sim-path-choice"

    def __init__(self, class_traversability: Mapping[int, tuple[float, float]],
                 config: ConvoiConfig | None = None, seed: int = 0, latency: Any = None) -> None:
        self.config = config or ConvoiConfig()
        self.latency = latency
        self._rng = np.random.default_rng(seed)
        ids = np.array(sorted(int(k) for k in class_traversability), dtype=np.int64)
        if ids.size == 0 or ids.min() < 0:
            raise InputError("class_traversability: need non-negative class ids")
        self._lut = np.full(int(ids.max()) + 1, np.nan)
        for k, (mean, _std) in class_traversability.items():
            self._lut[int(k)] = float(mean)

    def choose(self, request: PathChoiceRequest) -> PathChoiceAnswer:
        """Score the candidates and return the best one."""
        if request.class_image is None:
            raise InputError("class_image: the simulated path-choice oracle needs ground-truth classes")
        cls = np.asarray(request.class_image)
        scores = np.full(request.n_paths, -np.inf)
        h, w = cls.shape
        for k in range(request.n_paths):
            if request.path_uv:
                uv = np.round(np.asarray(request.path_uv[k], dtype=np.float64)).astype(np.int64).reshape(-1, 2)
                ok = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
                ids = cls[uv[ok, 1], uv[ok, 0]]
            else:
                ids = cls[request.path_masks[k]]
            ids = ids[(ids >= 0) & (ids < self._lut.size)]
            if ids.size == 0:
                continue
            t = self._lut[ids]
            t = t[np.isfinite(t)]
            if t.size == 0:
                continue
            scores[k] = 0.5 * t.mean() + 0.5 * np.quantile(t, 0.1)
        noise = self._rng.normal(0.0, self.config.choice_noise_std, request.n_paths)
        total = scores + self.config.goal_weight * np.cos(request.end_bearing_error_rad) + noise
        from zestnav.oracle import sample_latencies

        latency = float(sample_latencies(1, self._rng, self.latency)[0])
        if not np.isfinite(total).any():
            return PathChoiceAnswer(None, latency, "none of the paths is visible", self.name, error="no visible path")
        k = int(np.argmax(total))
        return PathChoiceAnswer(k, latency, str(k + 1), self.name, prompt_tokens=None, completion_tokens=None,
                                scores=tuple(float(v) for v in total))


class OpenAIPathChoiceOracle:
    """Path choice by any OpenAI-compatible VLM, through the region oracle's transport.

    The endpoint, key, model, timeout, retries/backoff and image encoding are the region
    oracle's (``oracle.*``, :class:`~zestnav.oracle.OpenAIOracle`): ``oracle.base_url`` else
    ``$OPENAI_BASE_URL``, the key from ``$<oracle.api_key_env>`` (never logged or put in an
    answer's error). One request per image with :data:`PATH_CHOICE_PROMPT`; the first integer in
    ``1..K`` of the reply is the choice (:func:`parse_path_choice`; the text is never evaluated).

    Parameters
    ----------
    config : OracleConfig, optional
        The ``oracle`` section (default: its defaults, GPT-4o on api.openai.com).
    robot_name : str, optional
        The robot named in the prompt (default: the prompt profile's name).
    client : openai.OpenAI, optional
        Injected SDK client (tests); otherwise created on the first query.
    sleep : callable, optional
        Used for the retry waits (default ``time.sleep``).

    Raises
    ------
    OracleNotConfiguredError
        At construction, when neither a key nor a base URL is available (and no client is given).
    """

    def __init__(self, config: Any = None, robot_name: str | None = None, *, client: Any = None,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        from zestnav.oracle import OpenAIOracle

        self._backend = OpenAIOracle(config, client=client, sleep=sleep)
        self._backend.check_configured()
        self.robot_name = robot_name or self._backend.profile.name
        self.model = self._backend.config.model
        self.name = f"openai-path-choice:{self.model}"

    def messages(self, request: PathChoiceRequest) -> list[dict[str, Any]]:
        """The chat messages for ``request``: the prompt, then the drawn image as a data URL."""
        from zestnav.oracle.encode import encode_image, image_data_url

        cfg = self._backend.config
        data = encode_image(np.asarray(request.image), cfg.image)
        image_part: dict[str, Any] = {"url": image_data_url(data, cfg.image.format)}
        if cfg.image.detail != "omit":
            image_part["detail"] = cfg.image.detail
        prompt = PATH_CHOICE_PROMPT.format(robot=self.robot_name, n=request.n_paths, goal=request.goal_text)
        return [{"role": "user", "content": [{"type": "text", "text": prompt},
                                             {"type": "image_url", "image_url": image_part}]}]

    def choose(self, request: PathChoiceRequest) -> PathChoiceAnswer:
        """Send the drawn image; the first path number in range in the reply is the choice.

        A failed request (after the retries), an empty reply or one with no number in ``1..K``
        is an answer with ``choice=None`` and ``error`` saying which; the loop keeps its path.
        """
        from zestnav.oracle.errors import OracleBackendError

        messages = self.messages(request)
        t0 = time.perf_counter()
        try:
            texts, tokens, model, latency, _attempts = self._backend.complete(messages, 1)
        except OracleBackendError as exc:  # the message names the endpoint, never the key
            return PathChoiceAnswer(None, time.perf_counter() - t0, "", self.model, error=str(exc))
        text = texts[0] if texts else None
        if text is None:
            return PathChoiceAnswer(None, latency, "", model, tokens[0], tokens[1],
                                    error="the model returned no text (refusal or empty message)")
        k = parse_path_choice(text, request.n_paths)
        error = None if k is not None else f"no path number in 1..{request.n_paths} in the answer"
        return PathChoiceAnswer(k, latency, text, model, tokens[0], tokens[1], error=error)


def make_path_choice_oracle(config: Any, class_traversability: Mapping[int, tuple[float, float]],
                            seed: int = 0, backend: str | None = None) -> PathChoiceOracle:
    """The path-choice oracle of the CoNVOI-style method for the configured region backend.

    Parameters
    ----------
    config : ZestConfig
    class_traversability : mapping int -> (mean, std)
        For the simulated oracle (``World.class_traversability()``).
    seed : int
    backend : {"sim", "openai", "replay"}, optional
        Default ``config.oracle.backend``.

    Returns
    -------
    PathChoiceOracle
        ``sim``: :class:`SimulatedPathChoiceOracle` (``navigation.convoi``, the region oracle's
        latency model); ``openai``: :class:`OpenAIPathChoiceOracle` on ``config.oracle``.

    Raises
    ------
    ConfigError
        ``replay`` (path choices are not recorded, so there is nothing to replay), or an unknown backend.
    OracleNotConfiguredError
        ``openai`` with neither a key nor a base URL.
    """
    name = config.oracle.backend if backend is None else backend
    check_path_choice_backend(name)
    if name == "sim":
        return SimulatedPathChoiceOracle(class_traversability, config.navigation.convoi, seed=seed,
                                         latency=config.oracle.sim)
    return OpenAIPathChoiceOracle(config.oracle)


def check_path_choice_backend(backend: str) -> None:
    """Raise :class:`~zestnav.errors.ConfigError` unless the CoNVOI-style method can use ``backend``."""
    from zestnav.errors import ConfigError

    if backend == "replay":
        raise ConfigError("oracle backend 'replay': the CoNVOI-style method ('convoi') has no recorded path choices "
                          "to replay; run it with --backend sim or --backend openai")
    if backend not in ("sim", "openai"):
        raise ConfigError(f"oracle backend {backend!r}: the CoNVOI-style method knows 'sim' and 'openai'")
