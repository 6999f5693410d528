"""OpenAI-compatible chat-completions backend (GPT-4o by default; vLLM, Ollama, LM Studio, llama.cpp).

Talks through the official ``openai`` SDK (``openai.OpenAI(...).chat.completions.create``). The
endpoint and key follow the SDK's conventions: ``oracle.base_url`` if set, else
``$OPENAI_BASE_URL``, else api.openai.com; the key from ``$OPENAI_API_KEY`` (or the variable
named by ``oracle.api_key_env``). A local server needs no key: when only a base URL is set, a
placeholder is sent. The marked image goes as a base64 data URL, after the prompt built from
the robot profile.

Retries are ours (the SDK's own are disabled, ``max_retries=0``) so that the backoff is
configurable: a 408/409/429, a 5xx, a timeout or a connection error is retried up to
``max_retries`` times, waiting ``backoff_s * backoff_factor**k`` (capped by ``backoff_max_s``,
at least a server's ``Retry-After`` within that cap). Other HTTP errors (400, 401, 403, 404,
422) fail at once with :class:`~zestnav.oracle.OracleBackendError`.

Several samples per image (``samples_per_query``): ``n_strategy="native"`` sends ``n``;
``"repeat"`` sends one request per sample; ``"auto"`` sends ``n`` and tops up with single
requests when the server returned fewer choices (Ollama and llama.cpp ignore ``n``).

The API key is never logged, printed, cached or put in an error message: messages are scrubbed
of the key and of anything that looks like one (``sk-...``).
"""

from __future__ import annotations

import hashlib
import os
import re
import time
from collections.abc import Callable
from typing import Any
from urllib.parse import urlsplit, urlunsplit

import numpy as np

from zestnav.oracle.config import OracleConfig, check_http_url
from zestnav.oracle.encode import encode_image, image_data_url
from zestnav.oracle.errors import OracleBackendError, OracleNotConfiguredError
from zestnav.oracle.profile import RobotProfile, build_prompt, load_profile
from zestnav.oracle.types import OracleAnswer, OracleRequest, answer_from_text

__all__ = ["OpenAIOracle", "resolve_endpoint", "not_configured_message", "OLLAMA_BASE_URL", "DEFAULT_BASE_URL"]

DEFAULT_BASE_URL = "https://api.openai.com/v1"
OLLAMA_BASE_URL = "http://localhost:11434/v1"
_PLACEHOLDER_KEY = "no-key-required"
_RETRY_STATUS = frozenset({408, 409, 429})
_RE_KEYLIKE = re.compile(r"\b(sk-[A-Za-z0-9_\-*]{4,})")


def not_configured_message(api_key_env: str = "OPENAI_API_KEY") -> str:
    """What to set to use the OpenAI-compatible backend (the text of OracleNotConfiguredError)."""
    return (
        "the OpenAI-compatible backend is not configured: neither an API key nor a base URL is set.\n"
        f"  - OpenAI (GPT-4o, the paper's model): export {api_key_env}=<your key>\n"
        f"  - a local Ollama server: export OPENAI_BASE_URL={OLLAMA_BASE_URL} and pick a vision "
        "model you pulled, e.g. --model llava (or oracle.model in the config)\n"
        "  - vLLM, LM Studio or llama.cpp's server: export OPENAI_BASE_URL=http://<host>:<port>/v1 "
        "(or set oracle.base_url / --base-url)\n"
        "  - no model at all: --backend replay --cache-dir DIR (answers recorded earlier), or --backend sim "
        "(the simulated oracle, from ground-truth class ids, not a VLM: the default of zest demo and zest bench nav; "
        "zest label needs --class-image CLASSES.png for it)"
    )


def _strip_userinfo(url: str) -> str:
    parts = urlsplit(url)
    if parts.username is None and parts.password is None:
        return url
    host = parts.hostname or ""
    if parts.port is not None:
        host = f"{host}:{parts.port}"
    return urlunsplit((parts.scheme, host, parts.path, parts.query, parts.fragment))


def resolve_endpoint(config: OracleConfig, environ: dict[str, str] | None = None) -> tuple[str, str | None]:
    """The effective base URL and API key (key possibly None), following the SDK's conventions.

    Parameters
    ----------
    config : OracleConfig
        ``base_url`` (wins over the environment) and ``api_key_env``.
    environ : mapping, optional
        Environment to read (default ``os.environ``).

    Returns
    -------
    base_url : str
        ``config.base_url``, else ``$OPENAI_BASE_URL``, else :data:`DEFAULT_BASE_URL`.
    api_key : str or None
        The key from ``$<api_key_env>`` (None when unset or empty).

    Raises
    ------
    ConfigError
        The base URL is not an http(s) URL (e.g. ``localhost:11434/v1`` without ``http://``).
    """
    env = os.environ if environ is None else environ
    if config.base_url:
        base = check_http_url(config.base_url, "oracle.base_url")
    elif env.get("OPENAI_BASE_URL"):
        base = check_http_url(env["OPENAI_BASE_URL"], "$OPENAI_BASE_URL")
    else:
        base = DEFAULT_BASE_URL
    key = env.get(config.api_key_env) or None
    return base.rstrip("/"), key


class OpenAIOracle:
    """Oracle backed by any OpenAI-compatible chat-completions endpoint.

    Parameters
    ----------
    config : OracleConfig, optional
        Model, endpoint, timeouts, retries, sampling, image encoding, parse policy.
    profile : RobotProfile, optional
        Robot description for the prompt (default: ``config.profile`` or the packaged one).
    client : openai.OpenAI, optional
        Injected SDK client (tests, custom HTTP clients). By default one is created on the
        first query, so building the oracle (e.g. for cache keys) needs no key.
    sleep : callable, optional
        Used for the retry waits (default ``time.sleep``).
    """

    def __init__(
        self,
        config: OracleConfig | None = None,
        profile: RobotProfile | None = None,
        *,
        client: Any = None,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self._config = config or OracleConfig()
        self._profile = profile if profile is not None else load_profile(self._config.profile)
        self._client = client
        self._sleep = sleep
        self._secret: str | None = None

    @property
    def name(self) -> str:
        """``"openai:<model>"``."""
        return f"openai:{self._config.model}"

    @property
    def config(self) -> OracleConfig:
        """The oracle configuration."""
        return self._config

    @property
    def profile(self) -> RobotProfile:
        """The robot profile of the prompt."""
        return self._profile

    @property
    def samples_per_query(self) -> int:
        """Answers per request."""
        return self._config.samples_per_query

    @property
    def base_url(self) -> str:
        """Effective endpoint (user:password parts removed)."""
        return _strip_userinfo(resolve_endpoint(self._config)[0])

    def check_configured(self) -> None:
        """Raise :class:`OracleNotConfiguredError` unless a key or a base URL is available."""
        if self._client is not None:
            return
        _, key = resolve_endpoint(self._config)
        if key is None and not (self._config.base_url or os.environ.get("OPENAI_BASE_URL")):
            raise OracleNotConfiguredError(not_configured_message(self._config.api_key_env))

    def _get_client(self) -> Any:
        if self._client is None:
            import openai

            self.check_configured()
            base, key = resolve_endpoint(self._config)
            self._secret = key
            self._client = openai.OpenAI(
                api_key=key or _PLACEHOLDER_KEY, base_url=base, timeout=self._config.timeout_s, max_retries=0
            )
        return self._client

    # ------------------------------------------------------------------ request building
    def prompt(self, n_regions: int) -> str:
        """The prompt text for ``n_regions`` regions."""
        return build_prompt(self._profile, n_regions)

    def build_messages(self, request: OracleRequest) -> tuple[list[dict[str, Any]], bytes, str]:
        """Chat messages for ``request``, plus the encoded image bytes and the prompt text."""
        cfg = self._config
        prompt = self.prompt(request.n_regions)
        data = encode_image(request.image, cfg.image)
        image_part: dict[str, Any] = {"url": image_data_url(data, cfg.image.format)}
        if cfg.image.detail != "omit":
            image_part["detail"] = cfg.image.detail
        messages: list[dict[str, Any]] = []
        if cfg.system_prompt:
            messages.append({"role": "system", "content": cfg.system_prompt})
        messages.append(
            {
                "role": "user",
                "content": [{"type": "text", "text": prompt}, {"type": "image_url", "image_url": image_part}],
            }
        )
        return messages, data, prompt

    def cache_fingerprint(self, request: OracleRequest) -> dict[str, Any]:
        """What determines the answers (model, endpoint, prompt, image bytes, parameters) — no key."""
        cfg = self._config
        _, data, prompt = self.build_messages(request)
        return {
            "backend": "openai",
            "base_url": self.base_url,
            "model": cfg.model,
            "system_prompt": cfg.system_prompt,
            "prompt": prompt,
            "image_sha256": hashlib.sha256(data).hexdigest(),
            "image_format": cfg.image.format,
            "detail": cfg.image.detail,
            "temperature": cfg.temperature,
            "max_tokens": cfg.max_tokens,
            "seed": cfg.seed,
            "n_regions": request.n_regions,
        }

    # ------------------------------------------------------------------ querying
    def complete(self, messages: list[dict[str, Any]], n: int = 1
                 ) -> tuple[list[str | None], tuple[int | None, int | None], str, float, int]:
        """Send chat ``messages`` with this oracle's model, parameters, timeout and retries.

        The transport under :meth:`query`, public so that other prompts (the CoNVOI-style path
        choice, ``zestnav.navigation.convoi``) share the endpoint, key handling and backoff.

        Parameters
        ----------
        messages : list of dict
            Chat-completions messages (the caller builds the prompt and the image part).
        n : int
            Choices to ask for (sent as ``n`` when above 1).

        Returns
        -------
        texts : list of (str or None)
            One per returned choice in index order; None for an empty or refused message.
        tokens : (int or None, int or None)
            The response's prompt and completion tokens, when it reports them.
        model : str
            The model the response names (else ``oracle.model``).
        latency_s : float
            Wall time of the request, retries and waits included.
        attempts : int

        Raises
        ------
        OracleNotConfiguredError
            No key and no base URL.
        OracleBackendError
            The endpoint failed after the retries, or answered with a non-retryable error
            (the message names the endpoint and never holds the key).
        ValueError
            ``n < 1``.
        """
        if n < 1:
            raise ValueError(f"n: need at least 1 choice, got {n}")
        return self._create(self._get_client(), messages, int(n))

    def query(self, request: OracleRequest) -> list[OracleAnswer]:
        """Ask the endpoint; one answer per sample.

        Raises
        ------
        OracleNotConfiguredError
            No key and no base URL.
        OracleBackendError
            The endpoint failed after the retries, or answered with a non-retryable error.
        """
        cfg = self._config
        messages, _, _ = self.build_messages(request)
        strict = cfg.parse_policy == "strict"
        want = cfg.samples_per_query
        answers: list[OracleAnswer] = []
        first_n = 1 if cfg.n_strategy == "repeat" else want
        texts, usage, model, latency, attempts = self.complete(messages, first_n)
        self._append(answers, texts, usage, model, latency, attempts, request.n_regions, strict)
        if cfg.n_strategy != "native":
            while len(answers) < want:
                texts, usage, model, latency, attempts = self.complete(messages, 1)
                if not texts:
                    raise OracleBackendError(f"{self.base_url}: model {cfg.model} returned no choices")
                self._append(answers, texts[:1], usage, model, latency, attempts, request.n_regions, strict)
        return answers[:want] if cfg.n_strategy != "native" else answers

    def _append(self, answers: list[OracleAnswer], texts: list[str | None], usage: tuple[int | None, int | None],
                model: str, latency: float, attempts: int, n: int, strict: bool) -> None:
        for j, text in enumerate(texts):
            tokens = usage if j == 0 else (None, None)
            if text is None:
                answers.append(OracleAnswer(
                    values=np.full(n, np.nan), raw_text="", model=model,
                    latency_s=latency, prompt_tokens=tokens[0], completion_tokens=tokens[1],
                    sample_index=len(answers), error="the model returned no text (refusal or empty message)",
                    attempts=attempts,
                ))
                continue
            answers.append(answer_from_text(
                text, n, strict, model, latency, len(answers), prompt_tokens=tokens[0],
                completion_tokens=tokens[1], attempts=attempts,
            ))

    def _scrub(self, text: str) -> str:
        if self._secret:
            text = text.replace(self._secret, "***")
        return _RE_KEYLIKE.sub("sk-***", text)

    def _create(self, client: Any, messages: list[dict[str, Any]], n: int
                ) -> tuple[list[str | None], tuple[int | None, int | None], str, float, int]:
        import openai

        cfg = self._config
        kwargs: dict[str, Any] = {
            "model": cfg.model,
            "messages": messages,
            "temperature": cfg.temperature,
            cfg.token_limit_param: cfg.max_tokens,
            "timeout": cfg.timeout_s,
        }
        if n > 1:
            kwargs["n"] = n
        if cfg.seed is not None:
            kwargs["seed"] = cfg.seed
        where = f"{self.base_url} (model {cfg.model})"
        t0 = time.perf_counter()
        attempt = 0
        while True:
            attempt += 1
            retry_after: float | None = None
            try:
                resp = client.chat.completions.create(**kwargs)
                break
            except openai.APIStatusError as exc:
                status = int(getattr(exc, "status_code", 0) or 0)
                retryable = status in _RETRY_STATUS or status >= 500
                last = f"HTTP {status}: {self._scrub(str(getattr(exc, 'message', exc)))}"
                retry_after = _retry_after_s(exc)
                if not retryable:
                    hint = {
                        401: f" (check ${cfg.api_key_env})",
                        403: f" (check ${cfg.api_key_env} and the model's access)",
                        404: " (check oracle.model and the base URL)",
                    }.get(status, "")
                    raise OracleBackendError(f"{where}: {last}{hint}") from None
            except openai.APITimeoutError:
                last = f"no answer within the {cfg.timeout_s:g} s timeout"
            except openai.APIConnectionError as exc:
                last = f"connection failed ({self._scrub(str(exc))})"
            except openai.OpenAIError as exc:
                raise OracleBackendError(f"{where}: {self._scrub(type(exc).__name__ + ': ' + str(exc))}") from None
            if attempt > cfg.max_retries:
                raise OracleBackendError(f"{where}: failed after {attempt} attempt(s); last error: {last}")
            wait = min(cfg.backoff_s * cfg.backoff_factor ** (attempt - 1), cfg.backoff_max_s)
            if retry_after is not None:
                wait = min(max(wait, retry_after), cfg.backoff_max_s)
            self._sleep(wait)
        latency = time.perf_counter() - t0
        choices = getattr(resp, "choices", None)
        if not isinstance(choices, list):
            raise OracleBackendError(f"{where}: the response holds no 'choices' list")
        texts: list[str | None] = []
        for choice in sorted(choices, key=lambda c: getattr(c, "index", 0) or 0):
            msg = getattr(choice, "message", None)
            content = getattr(msg, "content", None)
            texts.append(content if isinstance(content, str) and content.strip() else None)
        usage = getattr(resp, "usage", None)
        tokens = (
            _int_or_none(getattr(usage, "prompt_tokens", None)),
            _int_or_none(getattr(usage, "completion_tokens", None)),
        )
        model = getattr(resp, "model", None) or cfg.model
        return texts, tokens, str(model), latency, attempt


def _int_or_none(x: Any) -> int | None:
    return int(x) if isinstance(x, int) and not isinstance(x, bool) else None


def _retry_after_s(exc: Any) -> float | None:
    response = getattr(exc, "response", None)
    headers = getattr(response, "headers", None)
    if headers is None:
        return None
    for name, scale in (("retry-after-ms", 1e-3), ("retry-after", 1.0)):
        raw = headers.get(name)
        if raw is None:
            continue
        try:
            value = float(raw) * scale
        except (TypeError, ValueError):
            continue
        if value >= 0:
            return value
    return None
