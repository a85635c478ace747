"""Property tests of the ROS-free lockstep core (ftc_common.lockstep): the stamp rule every
receiver applies, and matching inputs to ticks whatever the interleaving."""

from hypothesis import given, settings
from hypothesis import strategies as st

from ftc_common.lockstep import (
    DUPLICATE,
    FUTURE,
    STALE,
    Horizon,
    StampGate,
    TickMatcher,
)

TICK = 1_000_000
stamps = st.integers(0, 10**12)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(stamps, st.one_of(st.none(), stamps)), max_size=40), st.integers(0, 10))
def test_gate_accepts_only_newer_stamps_within_the_horizon_and_says_why(seq, lead_ticks):
    gate = StampGate(lead_ns=lead_ticks * TICK)
    last = None
    for ns, horizon in seq:
        refusal = gate.admit(ns, horizon)
        if last is not None and ns == last:
            assert refusal.reason == DUPLICATE
        elif last is not None and ns < last:
            assert refusal.reason == STALE
        elif horizon is not None and ns > horizon + lead_ticks * TICK:
            assert refusal.reason == FUTURE and str(ns) in refusal.detail
        else:
            assert refusal is None
            last = ns
        assert gate.last_ns == last  # a refused stamp changes nothing


def test_one_far_future_stamp_is_refused_and_the_stream_goes_on():
    """The observer's case: one torque stamped 2^31 - 1 s among the real ones."""
    h, gate = Horizon(), StampGate()
    accepted = []
    for k in range(50):
        h.see(k * TICK)
        if k == 20:
            assert gate.admit((2**31 - 1) * 10**9, h).reason == FUTURE
        if gate.admit(k * TICK, h) is None:
            accepted.append(k)
    assert accepted == list(range(50))


def test_horizon_lead_is_one_interval_at_least_the_minimum():
    h = Horizon(min_lead_ns=0)
    assert h.limit_ns == -1  # nothing seen: nothing ahead is acceptable
    h.see(0)
    h.see(TICK)
    assert h.limit_ns == 2 * TICK
    h2 = Horizon()
    assert h2.limit_ns == h2.min_lead_ns - 1  # a first answer (stamp 0) gets through


def _streams(draw_ticks, drop):
    """Per-input streams in stamp order (one publisher per topic keeps its order): the
    observer's measurement t_k and torque t_{k-1}; ``drop`` removes some messages."""
    y = [("y", k * TICK, ("y", k)) for k in range(1, draw_ticks + 1)]
    tau = [("tau", (k - 1) * TICK, ("tau", k - 1)) for k in range(1, draw_ticks + 1)]
    y = [m for i, m in enumerate(y) if ("y", i) not in drop]
    tau = [m for i, m in enumerate(tau) if ("tau", i) not in drop]
    return y, tau


@st.composite
def interleavings(draw):
    n = draw(st.integers(1, 30))
    drop = draw(st.sets(st.tuples(st.sampled_from(["y", "tau"]), st.integers(0, n - 1))))
    y, tau = _streams(n, drop)
    # a random merge that keeps each stream's own order
    picks = draw(st.permutations([0] * len(y) + [1] * len(tau)))
    merged, i, j = [], 0, 0
    for p in picks:
        if p == 0:
            merged.append(y[i])
            i += 1
        else:
            merged.append(tau[j])
            j += 1
    return n, drop, y, tau, merged


def _run(messages, window=100):
    m = TickMatcher({"y": 0, "tau": TICK}, window=window)
    out = []
    for name, ns, value in messages:
        ready = m.put(name, ns, value)
        assert isinstance(ready, list)
        out += ready
    return m, out


@settings(max_examples=300, deadline=None)
@given(interleavings())
def test_any_interleaving_gives_the_same_ticks_and_never_fills_a_missing_input(case):
    n, drop, y, tau, merged = case
    _, reference = _run(y + tau)  # every measurement first, then every torque
    _, out = _run(merged)
    complete = [(m.key_ns, m.values["y"], m.values["tau"]) for m in out if m.complete]
    ref_complete = [(m.key_ns, m.values["y"], m.values["tau"]) for m in reference if m.complete]
    assert complete == ref_complete
    # each complete tick pairs y_k with tau_{k-1}, in stamp order, each tick once
    for key, y_value, tau_value in complete:
        assert y_value == ("y", key // TICK) and tau_value == ("tau", key // TICK - 1)
    keys = [m.key_ns for m in out]
    assert keys == sorted(set(keys))
    # a tick is incomplete only for an input that never came, and says which
    for m in out:
        lost = {name for name, i in drop if i == m.key_ns // TICK - 1}
        if not m.complete:
            assert m.missing and set(m.missing) <= lost
            assert all(name not in m.values for name in m.missing)
    # with each stream in its order, every tick whose inputs all came is matched
    both = {k for k in range(1, n + 1) if ("y", k - 1) not in drop and ("tau", k - 1) not in drop}
    assert {c[0] // TICK for c in complete} == both


def test_missing_input_is_reported_waiting_then_missed():
    m = TickMatcher({"y": 0, "tau": TICK})
    assert m.put("y", TICK, "y1") == []
    assert m.waiting() == (TICK, ("tau",))
    # tick 2 completes: tick 1's torque can no longer come (its stream is past it)
    m.put("y", 2 * TICK, "y2")
    out = m.put("tau", TICK, "tau1")
    assert [(x.key_ns, x.complete, x.missing) for x in out] == [
        (TICK, False, ("tau",)),
        (2 * TICK, True, ()),
    ]
    assert m.put("tau", 0, "late").reason == STALE  # its tick is done
    assert m.put("y", 3 * TICK, "y3") == [] and m.put("y", 3 * TICK, "again").reason == DUPLICATE


def test_window_bounds_the_pending_ticks():
    m = TickMatcher({"y": 0, "tau": TICK}, window=3)
    out = []
    for k in range(1, 7):
        out += m.put("y", k * TICK, k)
    assert len(m.pending) == 3
    assert [(x.key_ns // TICK, x.missing) for x in out] == [
        (1, ("tau",)),
        (2, ("tau",)),
        (3, ("tau",)),
    ]


def test_required_inputs_can_change_per_tick():
    """The fault injector: the torque is needed only by a torque-dependent fault."""
    m = TickMatcher({"truth": 0, "tau": 0})
    out = m.put("truth", 0, "q0", required=("truth",))
    assert [x.key_ns for x in out if x.complete] == [0]
    assert m.put("tau", 0, "t0").reason == STALE  # not needed, its tick is done
    assert m.put("truth", TICK, "q1", required=("truth", "tau")) == []
    out = m.put("tau", TICK, "t1", required=("truth", "tau"))
    assert out[0].values == {"truth": "q1", "tau": "t1"}
