"""Asynchronous oracle queries: bounded in-flight count, backlog policy, sim or wall clock.

The oracle is slow (GPT-4o: 1-2.5 s, outliers to 5 s; paper "Latency Analysis"), so the
navigator submits each marked image and keeps mapping, planning and controlling; answers are
picked up later with :meth:`AsyncOracle.poll` and carry the capture time and the ``context``
(pose, scan) of their image, so the map fuses them with the data captured with the image,
never with the pose at arrival (DESIGN §1).

Clocks
------
``clock="sim"``
    Time is the caller's (simulated) time. A request submitted at capture time ``t`` and
    started at once is available at ``t + latency_s`` (the latency the backend reports; the
    simulated oracle does not sleep), never earlier, whatever the wall clock. A request that
    waited in the backlog starts when a slot frees (at the finishing request's arrival time)
    and is available at ``start + latency_s``. Results are deterministic: they depend only on
    the submitted times and the backend's answers, not on thread timing (``poll`` waits for a
    backend computation when it needs its latency).
``clock="wall"``
    Real time. An answer is available when the backend has returned *and* at least its
    reported ``latency_s`` has elapsed since it started (so the simulated oracle can be used
    for real-time demos without sleeping in a worker). ``arrival_time_s`` is expressed in the
    caller's clock, using the ``now_s`` given to :meth:`poll` (between polls the caller's clock
    is extrapolated from the last one; ``capture_time_s`` may be older than "now").

Backlog (all slots busy): ``"newest"`` keeps only the newest waiting request (an older waiting
one is dropped), ``"drop"`` rejects the new request, ``"queue"`` keeps a FIFO of at most
``max_queue`` (a full queue rejects). Slots are freed and waiting requests started inside
:meth:`submit` and :meth:`poll`. A backend exception becomes a delivered answer with all
values NaN and ``error`` set, so a failed query never stops the caller.

The class is not thread-safe: call it from one thread (the worker threads are internal).
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import dataclasses
import math
import os
import time
from typing import Any, Literal

from zestnav.errors import InputError
from zestnav.oracle.latency import latency_stats, plot_latency_histogram
from zestnav.oracle.types import Oracle, OracleAnswer, OracleRequest, failed_answer

__all__ = ["AsyncOracle", "Delivered", "AsyncOracleCounters"]


@dataclasses.dataclass(frozen=True, eq=False)
class Delivered:
    """One answer (sample) delivered by :meth:`AsyncOracle.poll`.

    Attributes
    ----------
    answer : OracleAnswer
        The sample (values NaN and ``error`` set if the query failed).
    request : OracleRequest
        The request it answers (image, labels, N).
    capture_time_s : float
        When the image was captured (as given to :meth:`AsyncOracle.submit`).
    arrival_time_s : float
        When the answer became available (caller's clock); ``>= capture_time_s + latency_s``.
    context : Any
        The object passed to :meth:`AsyncOracle.submit` (pose, scan...), untouched.
    start_time_s : float
        When the query was sent (later than capture if it waited in the backlog).
    """

    answer: OracleAnswer
    request: OracleRequest
    capture_time_s: float
    arrival_time_s: float
    context: Any
    start_time_s: float = math.nan


@dataclasses.dataclass(frozen=True)
class AsyncOracleCounters:
    """Counts of what happened to submitted requests."""

    submitted: int
    started: int
    completed: int
    failed: int
    dropped: int
    rejected: int
    cancelled: int
    answers_delivered: int


@dataclasses.dataclass(eq=False)
class _Job:
    request: OracleRequest
    capture_time_s: float
    context: Any
    seq: int
    start_time_s: float = math.nan
    start_mono: float = math.nan
    done_mono: float = math.nan
    future: cf.Future | None = None
    _result: tuple[list[OracleAnswer], float] | None = None


class AsyncOracle:
    """Non-blocking front of an :class:`~zestnav.oracle.Oracle` (see the module docstring).

    Parameters
    ----------
    oracle : Oracle
        Backend (``query(request) -> list[OracleAnswer]``).
    max_in_flight : int
        Requests running at once (>= 1).
    backlog : {"newest", "drop", "queue"}
        What to do with a request when every slot is busy.
    clock : {"sim", "wall"}
        Simulated or real time.
    max_queue : int
        Bound of the FIFO for ``backlog="queue"``.

    Raises
    ------
    InputError
        Invalid ``max_in_flight``, ``backlog``, ``clock`` or ``max_queue``.
    """

    def __init__(
        self,
        oracle: Oracle,
        max_in_flight: int = 1,
        backlog: Literal["newest", "drop", "queue"] = "newest",
        clock: Literal["sim", "wall"] = "sim",
        *,
        max_queue: int = 16,
    ) -> None:
        if not hasattr(oracle, "query"):
            raise InputError("oracle: expected an object with query(request) -> list[OracleAnswer]")
        if isinstance(max_in_flight, bool) or not isinstance(max_in_flight, int) or max_in_flight < 1:
            raise InputError(f"max_in_flight: expected an int >= 1, got {max_in_flight!r}")
        if backlog not in ("newest", "drop", "queue"):
            raise InputError(f"backlog: expected 'newest', 'drop' or 'queue', got {backlog!r}")
        if clock not in ("sim", "wall"):
            raise InputError(f"clock: expected 'sim' or 'wall', got {clock!r}")
        if isinstance(max_queue, bool) or not isinstance(max_queue, int) or max_queue < 1:
            raise InputError(f"max_queue: expected an int >= 1, got {max_queue!r}")
        self._oracle = oracle
        self._max_in_flight = max_in_flight
        self._backlog = backlog
        self._clock = clock
        self._max_queue = max_queue
        self._executor = cf.ThreadPoolExecutor(max_workers=max_in_flight, thread_name_prefix="zest-oracle")
        self._running: list[_Job] = []
        self._waiting: collections.deque[_Job] = collections.deque()
        self._ready: list[Delivered] = []
        self._seq = 0
        self._closed = False
        self._latencies: list[float] = []
        self._ages: list[float] = []
        self._n = collections.Counter()
        self._wall_offset: float | None = None

    @classmethod
    def from_config(cls, oracle: Oracle, config: Any) -> AsyncOracle:
        """Build from an :class:`~zestnav.oracle.OracleConfig` (its ``queries`` section)."""
        q = config.queries
        return cls(oracle, q.max_in_flight, q.backlog, q.clock, max_queue=q.max_queue)

    # ------------------------------------------------------------------ properties
    @property
    def oracle(self) -> Oracle:
        """The wrapped backend."""
        return self._oracle

    @property
    def clock(self) -> str:
        """``"sim"`` or ``"wall"``."""
        return self._clock

    @property
    def in_flight(self) -> int:
        """Requests started and not yet arrived (as of the last submit/poll)."""
        return len(self._running)

    @property
    def waiting(self) -> int:
        """Requests in the backlog, not yet started."""
        return len(self._waiting)

    @property
    def closed(self) -> bool:
        """True after :meth:`close`."""
        return self._closed

    @property
    def latencies_s(self) -> list[float]:
        """Service latency (``latency_s``, max over samples) of every completed request."""
        return list(self._latencies)

    @property
    def ages_s(self) -> list[float]:
        """Arrival minus capture time of every completed request (includes backlog waits)."""
        return list(self._ages)

    def counters(self) -> AsyncOracleCounters:
        """What happened to the submitted requests so far."""
        n = self._n
        return AsyncOracleCounters(
            submitted=n["submitted"], started=n["started"], completed=n["completed"], failed=n["failed"],
            dropped=n["dropped"], rejected=n["rejected"], cancelled=n["cancelled"],
            answers_delivered=n["answers_delivered"],
        )

    def latency_stats(self) -> dict[str, Any]:
        """``{"latency": latency_stats(latencies_s), "age": latency_stats(ages_s), "counters": ...}``."""
        return {
            "latency": latency_stats(self._latencies),
            "age": latency_stats(self._ages),
            "counters": dataclasses.asdict(self.counters()),
        }

    def plot_latency_histogram(self, path: str | os.PathLike[str], title: str = "Histogram of latency") -> None:
        """Write the histogram of :attr:`latencies_s` as a PNG (like the paper's Fig. latency)."""
        plot_latency_histogram(self._latencies, path, title=title)

    # ------------------------------------------------------------------ API
    def submit(self, request: OracleRequest, capture_time_s: float, context: Any = None) -> bool:
        """Queue ``request`` without blocking.

        Parameters
        ----------
        request : OracleRequest
            The marked image and its regions.
        capture_time_s : float
            When the image was captured (caller's clock; in sim mode also the submit time).
        context : Any
            Returned untouched with each answer (e.g. the pose and scan captured with the image).

        Returns
        -------
        bool
            True if the request was started or put in the backlog; False if rejected
            (``backlog="drop"`` or a full ``"queue"``, or the oracle is closed).

        Raises
        ------
        InputError
            ``request`` is not an OracleRequest or ``capture_time_s`` is not finite.
        """
        if not isinstance(request, OracleRequest):
            raise InputError(f"request: expected an OracleRequest, got {type(request).__name__}")
        t = float(capture_time_s)
        if not math.isfinite(t):
            raise InputError(f"capture_time_s: expected a finite number, got {capture_time_s!r}")
        if self._closed:
            self._n["rejected"] += 1
            return False
        self._n["submitted"] += 1
        self._seq += 1
        job = _Job(request=request, capture_time_s=t, context=context, seq=self._seq)
        if self._clock == "wall":
            # the caller's "now": extrapolated from the last poll (the capture time may be older)
            if self._wall_offset is None:
                self._wall_offset = t - time.monotonic()
            now = time.monotonic() + self._wall_offset
            self._advance(now)
            start = max(now, t)
        else:
            self._advance(t)
            start = t
        if len(self._running) < self._max_in_flight:
            self._start(job, start)
            return True
        if self._backlog == "newest":
            if self._waiting:
                self._n["dropped"] += len(self._waiting)
                self._waiting.clear()
            self._waiting.append(job)
            return True
        if self._backlog == "queue" and len(self._waiting) < self._max_queue:
            self._waiting.append(job)
            return True
        self._n["rejected"] += 1
        return False

    def poll(self, now_s: float) -> list[Delivered]:
        """Answers available at ``now_s`` (each delivered once), ordered by arrival time.

        In sim mode this may wait for a backend computation whose latency is needed; the
        simulated oracle computes in milliseconds.

        Raises
        ------
        InputError
            ``now_s`` is not finite.
        """
        t = float(now_s)
        if not math.isfinite(t):
            raise InputError(f"now_s: expected a finite number, got {now_s!r}")
        if self._closed:
            return []
        if self._clock == "wall":
            self._wall_offset = t - time.monotonic()
        self._advance(t)
        out = sorted(self._ready, key=lambda d: (d.arrival_time_s, d.answer.sample_index))
        self._ready = []
        self._n["answers_delivered"] += len(out)
        return out

    def drain(self, timeout_s: float | None = None) -> list[Delivered]:
        """Wait for everything submitted (backlog included) and return all remaining answers.

        Sim clock: advances to the last arrival. Wall clock: blocks up to ``timeout_s``
        (None: no limit); what is still running then stays in flight. The caller's clock is
        extrapolated from the last ``submit``/``poll`` time.
        """
        if self._clock == "sim":
            out: list[Delivered] = []
            while self._running:  # a waiting request implies a running one
                out += self.poll(min(self._result_of(j)[1] for j in self._running))
            return out
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        out = []
        offset = self._wall_offset or 0.0  # caller clock = monotonic + offset (from the last poll)
        while self._running or self._waiting:
            out += self.poll(time.monotonic() + offset)
            if deadline is not None and time.monotonic() > deadline:
                break
            time.sleep(0.005)
        return out + self.poll(time.monotonic() + offset)

    def cancel_all(self) -> int:
        """Cancel waiting and running requests and discard undelivered answers.

        Running backend calls cannot be interrupted; their results are discarded.

        Returns
        -------
        int
            Number of requests cancelled (waiting + running).
        """
        n = len(self._waiting) + len(self._running)
        for job in self._running:
            if job.future is not None:
                job.future.cancel()
        self._waiting.clear()
        self._running.clear()
        self._ready.clear()
        self._n["cancelled"] += n
        return n

    def close(self) -> None:
        """Cancel everything and stop the worker threads (idempotent)."""
        if self._closed:
            return
        self.cancel_all()
        self._closed = True
        self._executor.shutdown(wait=False, cancel_futures=True)

    def __enter__(self) -> AsyncOracle:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self._executor.shutdown(wait=False, cancel_futures=True)
        except Exception:
            pass

    # ------------------------------------------------------------------ internals
    def _start(self, job: _Job, start_time_s: float) -> None:
        job.start_time_s = start_time_s
        job.start_mono = time.monotonic()

        def run(request: OracleRequest = job.request) -> list[OracleAnswer]:
            return list(self._oracle.query(request))

        fut = self._executor.submit(run)

        def mark_done(_f: cf.Future, job: _Job = job) -> None:
            job.done_mono = time.monotonic()

        fut.add_done_callback(mark_done)
        job.future = fut
        self._running.append(job)
        self._n["started"] += 1

    def _result_of(self, job: _Job) -> tuple[list[OracleAnswer], float]:
        """(answers, arrival time in the sim clock) — waits for the backend (sim mode)."""
        if job._result is None:
            assert job.future is not None
            n = job.request.n_regions
            model = getattr(self._oracle, "name", type(self._oracle).__name__)
            try:
                answers = job.future.result()
                if not answers:
                    answers = [failed_answer(n, model, "backend returned no answer")]
                bad = [a for a in answers if not isinstance(a, OracleAnswer) or a.values.shape != (n,)]
                if bad:
                    answers = [failed_answer(n, model, "backend returned a malformed answer object")]
            except cf.CancelledError:
                answers = [failed_answer(n, model, "cancelled")]
            except Exception as exc:  # a failed query must not stop the caller
                elapsed = (job.done_mono if math.isfinite(job.done_mono) else time.monotonic()) - job.start_mono
                answers = [failed_answer(n, model, f"{type(exc).__name__}: {exc}", latency_s=max(elapsed, 0.0))]
                self._n["failed"] += 1
            lat = max((float(a.latency_s) for a in answers if math.isfinite(a.latency_s)), default=0.0)
            job._result = (answers, job.start_time_s + max(lat, 0.0))
        return job._result

    def _wall_available(self, job: _Job, mono_now: float) -> float | None:
        """Monotonic time at which a wall-clock job became available, or None if not yet."""
        assert job.future is not None
        if not job.future.done():
            return None
        answers, _ = self._result_of(job)
        lat = max((float(a.latency_s) for a in answers if math.isfinite(a.latency_s)), default=0.0)
        done = job.done_mono if math.isfinite(job.done_mono) else mono_now
        avail = max(done, job.start_mono + lat)
        return avail if avail <= mono_now else None

    def _finish(self, job: _Job, arrival_s: float) -> None:
        answers, _ = self._result_of(job)
        self._running.remove(job)
        self._n["completed"] += 1
        lat = max((float(a.latency_s) for a in answers if math.isfinite(a.latency_s)), default=float("nan"))
        self._latencies.append(lat)
        self._ages.append(arrival_s - job.capture_time_s)
        for a in answers:
            self._ready.append(
                Delivered(answer=a, request=job.request, capture_time_s=job.capture_time_s,
                          arrival_time_s=arrival_s, context=job.context, start_time_s=job.start_time_s)
            )

    def _advance(self, t: float) -> None:
        if self._clock == "sim":
            while self._running:
                job = min(self._running, key=lambda j: (self._result_of(j)[1], j.seq))
                arrival = self._result_of(job)[1]
                if arrival > t:
                    break
                self._finish(job, arrival)
                if self._waiting:
                    nxt = self._waiting.popleft()
                    self._start(nxt, max(arrival, nxt.capture_time_s))
            return
        mono_now = time.monotonic()
        progressed = True
        while progressed:
            progressed = False
            for job in list(self._running):
                avail = self._wall_available(job, mono_now)
                if avail is None:
                    continue
                self._finish(job, t - (mono_now - avail))
                progressed = True
            while self._waiting and len(self._running) < self._max_in_flight:
                nxt = self._waiting.popleft()
                self._start(nxt, t)
