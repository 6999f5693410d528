"""Configuration of the traversability oracle (prompt, backends, parsing, async queries).

The oracle section nests one model per concern: the OpenAI-compatible endpoint (flat fields
at the top level, as they are what users change most), :class:`ImageEncodingConfig`,
:class:`SimOracleConfig` (the simulated oracle's error and latency model) and
:class:`AsyncQueryConfig` (in-flight bound, backlog policy, clock).
"""

from __future__ import annotations

from typing import Literal
from urllib.parse import urlsplit

from pydantic import field_validator, model_validator

from zestnav.config_base import ConfigModel, field, paper
from zestnav.errors import ConfigError

__all__ = ["OracleConfig", "ImageEncodingConfig", "SimOracleConfig", "AsyncQueryConfig", "check_http_url"]


def check_http_url(url: str, source: str) -> str:
    """Return ``url`` if it is an ``http(s)://host[:port][/path]`` URL.

    Parameters
    ----------
    url : str
        The endpoint, e.g. ``http://localhost:11434/v1``.
    source : str
        Where it came from (``oracle.base_url``, ``$OPENAI_BASE_URL``), for the message.

    Raises
    ------
    ConfigError
        Not an http(s) URL with a host (e.g. ``localhost:11434/v1`` without the scheme). The
        message never repeats a user:password part.
    """
    try:
        parts = urlsplit(url)
        ok = parts.scheme in ("http", "https") and bool(parts.hostname)
        _ = parts.port  # raises ValueError on a non-numeric port
    except ValueError:
        ok = False
    if not ok:
        shown = url if "@" not in url else "<URL with user info>"
        raise ConfigError(
            f"{source}: expected an http(s) URL such as http://localhost:11434/v1, got {shown!r}"
        )
    return url


class ImageEncodingConfig(ConfigModel):
    """How the marked image is encoded for the request (base64 data URL)."""

    format: Literal["jpeg", "png"] = field("jpeg", "Image encoding sent to the model")
    longest_side_px: int = field(
        1024, "Images larger than this are downscaled (aspect kept) before encoding; never upscaled",
        ge=16, le=8192,
    )
    jpeg_quality: int = field(90, "JPEG quality (1..100); ignored for PNG", ge=1, le=100)
    png_compression: int = field(3, "PNG compression level (0..9); ignored for JPEG", ge=0, le=9)
    detail: Literal["auto", "low", "high", "omit"] = field(
        "auto", "OpenAI image 'detail' hint; 'omit' leaves it out for servers that reject it"
    )


class SimOracleConfig(ConfigModel):
    """Error and latency model of the simulated oracle (answers from ground-truth classes)."""

    noise_std: float = field(
        0.05, "Extra Gaussian noise sigma added to every region value (on top of the class std)", ge=0
    )
    image_noise_std: float = field(
        0.0, "Sigma of one offset shared by all regions of an answer (correlated error)", ge=0
    )
    bias: float = field(0.0, "Offset added to every value before clipping to [0, 1]", ge=-1, le=1)
    class_bias: dict[int, float] = field(
        {}, "Per-class offset added to that class's values (class id -> offset)"
    )
    missing_prob: float = field(
        0.02, "Probability that a region's value is left out of the answer (written as None)", ge=0, le=1
    )
    malformed_prob: float = field(
        0.02, "Probability that a whole answer is malformed (refusal, truncated list, wrong length)",
        ge=0, le=1,
    )
    decimals: int = field(2, "Decimals of the values written in the answer text", ge=0, le=6)
    latency_median_s: float = field(
        1.6, "Median of the lognormal latency body (paper Fig. latency: most answers 1-2.5 s)", gt=0
    )
    latency_sigma: float = field(0.28, "Log-space sigma of the lognormal latency body", ge=0)
    latency_outlier_prob: float = field(
        0.05, "Share of answers drawn from the outlier component (paper: occasional outliers)", ge=0, le=1
    )
    latency_outlier_range_s: tuple[float, float] = field(
        (2.5, 5.0), "Uniform range of outlier latencies, seconds (paper: outliers up to 5 s)"
    )
    latency_min_s: float = field(0.3, "Latencies are clipped below at this value, seconds", ge=0)
    latency_max_s: float = field(5.0, "Latencies are clipped above at this value (paper: 5 s)", gt=0)
    min_region_fraction: float = field(
        0.5,
        "A region whose majority class covers less than this share of its labelled pixels gets the "
        "pixel-weighted mean of its classes instead of the majority class's value",
        ge=0, le=1,
    )

    @model_validator(mode="after")
    def _check_ranges(self) -> SimOracleConfig:
        lo, hi = self.latency_outlier_range_s
        if not (0 <= lo <= hi):
            raise ValueError(
                f"latency_outlier_range_s: expected 0 <= lower <= upper, got {self.latency_outlier_range_s}"
            )
        if self.latency_max_s < self.latency_min_s:
            raise ValueError(
                f"latency_max_s ({self.latency_max_s}) must be >= latency_min_s ({self.latency_min_s})"
            )
        for cid, b in self.class_bias.items():
            if not -1.0 <= b <= 1.0:
                raise ValueError(f"class_bias[{cid}]: expected an offset in [-1, 1], got {b}")
        return self


class AsyncQueryConfig(ConfigModel):
    """Asynchronous querying: how many requests run at once and what happens to the rest."""

    max_in_flight: int = field(1, "Requests running at the same time", ge=1, le=64)
    backlog: Literal["newest", "drop", "queue"] = field(
        "newest",
        "When all slots are busy: 'newest' keeps only the newest waiting image, 'drop' rejects "
        "the new one, 'queue' keeps all (FIFO, bounded by max_queue)",
    )
    max_queue: int = field(16, "Bound of the FIFO for backlog='queue'", ge=1)
    clock: Literal["sim", "wall"] = field(
        "sim",
        "'sim': an answer is available at capture time + its reported latency (simulator time); "
        "'wall': when it really arrives (and not before its reported latency has elapsed)",
    )


class OracleConfig(ConfigModel):
    """Backend choice, request parameters, parsing policy, cache and async querying."""

    backend: Literal["openai", "sim", "replay"] = field("sim", "Which oracle backend answers")
    model: str = paper("gpt-4o", "Model name for the OpenAI-compatible backend (the paper: GPT-4o)")
    base_url: str | None = field(
        None,
        "OpenAI-compatible endpoint, e.g. http://localhost:11434/v1 for Ollama; None uses "
        "$OPENAI_BASE_URL, else the SDK default (api.openai.com)",
    )
    api_key_env: str = field(
        "OPENAI_API_KEY", "Environment variable holding the API key (the key itself never goes in a file)"
    )
    timeout_s: float = field(30.0, "Timeout of one HTTP request, seconds", gt=0)
    max_retries: int = field(3, "Retries after a 429, a 5xx, a timeout or a connection error", ge=0, le=20)
    backoff_s: float = field(1.0, "Wait before the first retry, seconds", ge=0)
    backoff_factor: float = field(2.0, "Each further retry waits this factor longer", ge=1)
    backoff_max_s: float = field(20.0, "Upper bound of one retry wait (also caps Retry-After)", ge=0)
    temperature: float = field(0.2, "Sampling temperature", ge=0, le=2)
    max_tokens: int = field(600, "Upper bound of the answer length, tokens", ge=1)
    token_limit_param: Literal["max_tokens", "max_completion_tokens"] = field(
        "max_tokens",
        "Request field carrying max_tokens: 'max_tokens' (GPT-4o, vLLM, Ollama, llama.cpp) or "
        "'max_completion_tokens' (newer OpenAI reasoning models reject max_tokens)",
    )
    samples_per_query: int = field(
        1, "Answers per image; each answer is one oracle sample fused into the map", ge=1, le=32
    )
    n_strategy: Literal["auto", "native", "repeat"] = field(
        "auto",
        "How several samples are obtained: 'native' sends n (accepts what comes back), 'repeat' "
        "sends one request per sample, 'auto' sends n and repeats for any choices missing",
    )
    seed: int | None = field(None, "Seed passed to the endpoint (best effort; None omits it)")
    system_prompt: str | None = field(
        "You rate terrain for a ground robot. Reply only with the list asked for.",
        "System message sent before the prompt (None: no system message)",
    )
    profile: str | None = field(
        None, "Robot profile YAML for the prompt; None uses the packaged TerraSentia profile"
    )
    parse_policy: Literal["lenient", "strict"] = field(
        "lenient",
        "'lenient': NaN for missing, clip out-of-range, warn; 'strict': a flawed answer counts "
        "as failed (all NaN, error set)",
    )
    cache_dir: str | None = field(
        None, "Directory of the on-disk answer cache (None: no cache; required for replay)"
    )
    image: ImageEncodingConfig = ImageEncodingConfig()
    sim: SimOracleConfig = SimOracleConfig()
    queries: AsyncQueryConfig = AsyncQueryConfig()

    @field_validator("base_url")
    @classmethod
    def _check_base_url(cls, v: str | None) -> str | None:
        return None if v is None else check_http_url(v, "base_url")

    @field_validator("model", "api_key_env")
    @classmethod
    def _check_non_empty(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("must not be empty")
        return v
