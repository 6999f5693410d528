"""AsyncOracle: bounded in-flight count, newest wins, sim clock never early, cancellation, wall mode."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zestnav.errors import InputError
from zestnav.oracle import AsyncOracle, OracleAnswer, OracleConfig, SimulatedOracle

from .conftest import CLASS_TABLE


class FixedLatencyOracle:
    """Answers instantly, reporting a given latency per request id; counts concurrency."""

    def __init__(self, latencies, sleep_s=0.0):
        self.latencies = latencies
        self.sleep_s = sleep_s
        self.active = 0
        self.max_active = 0
        self.calls = []
        self._lock = threading.Lock()

    @property
    def name(self):
        return "fixed"

    def query(self, request):
        with self._lock:
            self.active += 1
            self.max_active = max(self.max_active, self.active)
            self.calls.append(request.request_id)
        try:
            if self.sleep_s:
                time.sleep(self.sleep_s)
            lat = self.latencies.get(request.request_id, 1.0)
            return [OracleAnswer(values=np.full(request.n_regions, 0.5), raw_text="[..]", model="fixed", latency_s=lat)]
        finally:
            with self._lock:
                self.active -= 1


class FailingOracle:
    name = "failing"

    def query(self, request):
        raise RuntimeError("endpoint exploded")


def test_sim_clock_never_before_arrival(request_factory):
    oracle = SimulatedOracle(CLASS_TABLE, OracleConfig(samples_per_query=2), seed=0)
    ao = AsyncOracle(oracle, max_in_flight=2, clock="sim")
    delivered = []
    t = 0.0
    for i in range(60):
        t = i * 0.1
        if i % 5 == 0:
            ao.submit(request_factory(f"img{i}"), t, context=("pose", i))
        for d in ao.poll(t):
            assert d.arrival_time_s <= t + 1e-12
            assert d.arrival_time_s >= d.capture_time_s + d.answer.latency_s - 1e-9
            assert d.arrival_time_s >= d.start_time_s + d.answer.latency_s - 1e-9
            assert d.context == ("pose", int(d.request.request_id[3:]))
            delivered.append((t, d))
    delivered += [(np.inf, d) for d in ao.drain()]
    assert delivered
    # answers are not delivered at a poll much later than needed: each at the first poll >= arrival
    for t_poll, d in delivered:
        if np.isfinite(t_poll):
            assert t_poll - d.arrival_time_s < 0.1 + 1e-9
    ao.close()


def test_sim_clock_deterministic(request_factory):
    def run():
        oracle = SimulatedOracle(CLASS_TABLE, OracleConfig(), seed=5)
        out = []
        with AsyncOracle(oracle, max_in_flight=1) as ao:
            for i in range(20):
                ao.submit(request_factory(f"i{i}"), i * 0.4, context=i)
                out += [(d.context, round(d.arrival_time_s, 12), d.answer.raw_text) for d in ao.poll(i * 0.4)]
            out += [(d.context, round(d.arrival_time_s, 12), d.answer.raw_text) for d in ao.drain()]
        return out

    assert run() == run()


def test_bounded_in_flight_and_newest_wins(request_factory):
    oracle = FixedLatencyOracle({"a": 2.0, "b": 1.0, "c": 1.0, "d": 1.0})
    ao = AsyncOracle(oracle, max_in_flight=1, backlog="newest", clock="sim")
    assert ao.submit(request_factory("a"), 0.0, "A")
    assert ao.in_flight == 1
    assert ao.submit(request_factory("b"), 0.5, "B")  # waits
    assert ao.submit(request_factory("c"), 1.0, "C")  # replaces b
    assert ao.in_flight == 1 and ao.waiting == 1
    assert ao.poll(1.9) == []
    out = ao.poll(2.0)
    assert [d.context for d in out] == ["A"] and out[0].arrival_time_s == pytest.approx(2.0)
    # c started when a's slot freed (t=2.0) and arrives 1.0 s later
    assert ao.poll(2.99) == []
    out = ao.poll(3.0)
    assert [d.context for d in out] == ["C"]
    assert out[0].start_time_s == pytest.approx(2.0) and out[0].capture_time_s == pytest.approx(1.0)
    c = ao.counters()
    assert c.dropped == 1 and c.submitted == 3 and c.completed == 2
    assert "b" not in oracle.calls
    ao.close()


def test_max_in_flight_two_runs_concurrently_in_wall_mode(request_factory):
    oracle = FixedLatencyOracle({}, sleep_s=0.15)
    for k in range(4):
        oracle.latencies[f"r{k}"] = 0.0
    ao = AsyncOracle(oracle, max_in_flight=2, backlog="queue", clock="wall")
    t0 = time.monotonic()
    for k in range(4):
        assert ao.submit(request_factory(f"r{k}"), time.monotonic() - t0, k)
    assert ao.in_flight == 2 and ao.waiting == 2
    out = ao.drain(timeout_s=10)
    assert sorted(d.context for d in out) == [0, 1, 2, 3]
    assert oracle.max_active == 2
    ao.close()


def test_drop_and_queue_backlogs(request_factory):
    oracle = FixedLatencyOracle({})
    ao = AsyncOracle(oracle, max_in_flight=1, backlog="drop")
    assert ao.submit(request_factory("a"), 0.0)
    assert not ao.submit(request_factory("b"), 0.1)
    assert ao.counters().rejected == 1
    ao.close()
    aq = AsyncOracle(oracle, max_in_flight=1, backlog="queue", max_queue=2)
    assert aq.submit(request_factory("a"), 0.0)
    assert aq.submit(request_factory("b"), 0.1) and aq.submit(request_factory("c"), 0.2)
    assert not aq.submit(request_factory("d"), 0.3)
    out = aq.drain()
    assert [d.request.request_id for d in out] == ["a", "b", "c"]
    assert [d.arrival_time_s for d in out] == pytest.approx([1.0, 2.0, 3.0])  # FIFO, one at a time
    aq.close()


def test_cancel_all_and_close(request_factory):
    oracle = FixedLatencyOracle({})
    ao = AsyncOracle(oracle, max_in_flight=1)
    ao.submit(request_factory("a"), 0.0)
    ao.submit(request_factory("b"), 0.1)
    assert ao.cancel_all() == 2
    assert ao.poll(100.0) == [] and ao.in_flight == 0 and ao.waiting == 0
    assert ao.counters().cancelled == 2
    ao.close()
    assert ao.closed and not ao.submit(request_factory("c"), 1.0)
    assert ao.poll(200.0) == []
    ao.close()  # idempotent


def test_backend_exception_becomes_failed_answer(request_factory):
    ao = AsyncOracle(FailingOracle())
    ao.submit(request_factory("x"), 0.0, "ctx")
    (d,) = ao.drain()
    assert d.context == "ctx" and "endpoint exploded" in d.answer.error
    assert np.isnan(d.answer.values).all()
    assert ao.counters().failed == 1
    ao.close()


def test_wall_mode_waits_for_reported_latency(request_factory):
    oracle = FixedLatencyOracle({"w": 0.25})
    ao = AsyncOracle(oracle, clock="wall")
    t0 = time.monotonic()
    ao.submit(request_factory("w"), 0.0)
    time.sleep(0.05)
    assert ao.poll(time.monotonic() - t0) == []  # computed instantly, but 0.25 s not elapsed yet
    out = ao.drain(timeout_s=5)
    assert len(out) == 1
    assert time.monotonic() - t0 >= 0.25
    assert out[0].arrival_time_s >= 0.25 - 0.02
    ao.close()


def test_latency_stats_and_histogram(request_factory, tmp_path):
    oracle = SimulatedOracle(CLASS_TABLE, seed=0)
    ao = AsyncOracle(oracle, max_in_flight=4, backlog="queue", max_queue=64)
    for i in range(40):
        ao.submit(request_factory(f"h{i}"), i * 0.01)
    ao.drain()
    stats = ao.latency_stats()
    assert stats["latency"]["n"] == 40 and stats["counters"]["completed"] == 40
    assert min(ao.ages_s) >= min(ao.latencies_s) - 1e-9
    path = tmp_path / "lat.png"
    ao.plot_latency_histogram(path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ao.close()


def test_invalid_arguments(request_factory):
    oracle = FixedLatencyOracle({})
    with pytest.raises(InputError):
        AsyncOracle(oracle, max_in_flight=0)
    with pytest.raises(InputError):
        AsyncOracle(oracle, backlog="lifo")  # type: ignore[arg-type]
    with pytest.raises(InputError):
        AsyncOracle(oracle, clock="gps")  # type: ignore[arg-type]
    with AsyncOracle(oracle) as ao:
        with pytest.raises(InputError):
            ao.submit("not a request", 0.0)  # type: ignore[arg-type]
        with pytest.raises(InputError):
            ao.submit(request_factory(), float("nan"))
        with pytest.raises(InputError):
            ao.poll(float("inf"))


def test_from_config(request_factory):
    cfg = OracleConfig.model_validate({"queries": {"max_in_flight": 3, "backlog": "drop", "clock": "sim"}})
    with AsyncOracle.from_config(FixedLatencyOracle({}), cfg) as ao:
        for k in range(4):
            ao.submit(request_factory(f"q{k}"), 0.0)
        assert ao.in_flight == 3 and ao.counters().rejected == 1


@settings(max_examples=40, deadline=None)
@given(
    gaps=st.lists(st.floats(0.0, 2.0), min_size=1, max_size=25),
    lats=st.lists(st.floats(0.0, 5.0), min_size=25, max_size=25),
    max_in_flight=st.integers(1, 3),
    backlog=st.sampled_from(["newest", "drop", "queue"]),
    poll_dt=st.floats(0.05, 1.5),
)
def test_sim_clock_invariants_property(gaps, lats, max_in_flight, backlog, poll_dt):
    """Random schedules: never early, never more than max_in_flight at once, each answer once."""
    from zestnav.oracle import OracleRequest

    from .conftest import make_scene

    image, labels, classes = make_scene(6, 8)
    oracle = FixedLatencyOracle({f"q{i}": lats[i] for i in range(25)})
    ao = AsyncOracle(oracle, max_in_flight=max_in_flight, backlog=backlog, clock="sim", max_queue=4)
    times = np.cumsum(gaps)
    accepted, delivered = set(), []
    t_poll = 0.0
    for i, t in enumerate(times):
        while t_poll + poll_dt <= t:
            t_poll += poll_dt
            delivered += [(t_poll, d) for d in ao.poll(t_poll)]
        req = OracleRequest(image=image, labels=labels, n_regions=4, class_image=classes, request_id=f"q{i}")
        if ao.submit(req, float(t), context=i):
            accepted.add(i)
    delivered += [(np.inf, d) for d in ao.drain()]
    ids = [d.context for _, d in delivered]
    assert len(ids) == len(set(ids)) and set(ids) <= accepted
    counters = ao.counters()
    assert len(ids) + counters.dropped == len(accepted)
    for t_seen, d in delivered:
        assert d.start_time_s >= d.capture_time_s - 1e-12
        assert d.arrival_time_s == pytest.approx(d.start_time_s + d.answer.latency_s)
        assert d.arrival_time_s <= t_seen + 1e-9
    # at most max_in_flight intervals [start, arrival) overlap at any instant
    events = sorted([(d.start_time_s, 1) for _, d in delivered] + [(d.arrival_time_s, -1) for _, d in delivered],
                    key=lambda e: (e[0], e[1]))
    running = 0
    for _, step in events:
        running += step
        assert running <= max_in_flight
    ao.close()


def test_wall_mode_capture_older_than_now(request_factory):
    """An image captured 5 s before it is submitted: arrival is in the caller's clock, not capture-based."""
    oracle = FixedLatencyOracle({"old": 0.05})
    with AsyncOracle(oracle, clock="wall") as ao:
        t0 = time.monotonic()
        assert ao.poll(100.0) == []  # caller clock: 100 s now
        ao.submit(request_factory("old"), 95.0, "ctx")
        out = []
        while not out and time.monotonic() - t0 < 5:
            out = ao.poll(100.0 + (time.monotonic() - t0))
            time.sleep(0.01)
    (d,) = out
    assert d.capture_time_s == 95.0
    assert d.start_time_s >= 100.0 - 1e-6
    assert 100.05 - 0.02 <= d.arrival_time_s <= 100.0 + (time.monotonic() - t0) + 1e-6


class BlockingOracle:
    """Blocks in query until released; answers with latency 0."""

    name = "blocking"

    def __init__(self):
        self.release = threading.Event()
        self.entered = threading.Event()

    def query(self, request):
        self.entered.set()
        assert self.release.wait(5.0)
        return [OracleAnswer(values=np.full(request.n_regions, 0.25), raw_text="[..]", model="b", latency_s=0.0)]


@pytest.mark.parametrize("clock", ["wall", "sim"])
def test_cancel_discards_a_running_call_that_finishes_later(request_factory, clock):
    oracle = BlockingOracle()
    with AsyncOracle(oracle, max_in_flight=1, clock=clock) as ao:
        ao.submit(request_factory("slow"), 0.0, "cancelled")
        assert oracle.entered.wait(5.0)  # the backend call is running
        assert ao.cancel_all() == 1 and ao.in_flight == 0
        oracle.release.set()  # it finishes after the cancellation
        assert ao.submit(request_factory("next"), 1.0, "kept")
        out = ao.drain(timeout_s=5.0) if clock == "wall" else ao.drain()
    assert [d.context for d in out] == ["kept"]
    assert ao.counters().cancelled == 1
