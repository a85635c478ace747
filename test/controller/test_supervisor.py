"""Property tests of the controller's supervisor (ftc_controller.supervisor): tracking,
holding the estimates, safe hold, whatever the sequence of events."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ftc_controller.supervisor import ANSWER, HOLDING, RESUME, SAFE, TRACKING, Supervisor

TICK = 1_000_000

events = st.lists(
    st.one_of(
        st.tuples(st.just("y"), st.integers(1, 3)),  # a measurement 1-3 ticks after the last
        st.tuples(st.just("v"), st.integers(-2, 1)),  # velocity for newest + offset ticks
        st.just(("u", 0)),
        st.just(("f", 0)),
        st.tuples(st.just("t"), st.floats(0.0, 2.0)),  # wall time passes (s)
    ),
    max_size=80,
)


@settings(max_examples=400, deadline=None)
@given(events, st.integers(1, 6), st.sampled_from([0.0, 0.5]))
def test_transitions(seq, stale_ticks, stale_timeout):
    s = Supervisor(stale_ticks, stale_timeout)
    now, y_ns, vel_ns = 0.0, -TICK, -1
    measurements = answers = engages = 0
    for kind, arg in seq:
        before = s.state
        was_answered, unc, flt = s.answered, s.n_unc, s.n_fault
        if kind == "y":
            y_ns += arg * TICK
            measurements += 1
            actions = s.measurement(y_ns, now)
        elif kind == "v":
            ns = max(y_ns + arg * TICK, 0)
            if ns <= vel_ns:
                continue  # the node's stamp gate refuses non-newer stamps
            vel_ns = ns
            actions = s.velocity(ns)
        elif kind == "u":
            actions = s.uncertainty()
        elif kind == "f":
            actions = s.fault()
        else:
            now += arg
            actions = s.timer(now)
        kinds = [a.kind for a in actions]
        # at most one answer per event, and a resume only out of the safe hold, first
        assert kinds.count(ANSWER) <= 1
        if RESUME in kinds:
            assert before == SAFE and kinds[0] == RESUME and kinds.count(RESUME) == 1
        for a in actions:
            if a.kind != ANSWER:
                continue
            answers += 1
            assert kind == "y" or not was_answered  # only the newest, unanswered measurement
            engages += a.engage
            assert a.engage == (a.mode == SAFE and before != SAFE)
            if a.mode == TRACKING:
                # the law only on fresh estimates: its velocity, one of each other estimate
                assert s.vel_ns == y_ns
                assert kind in "yvuf" and (unc + (kind == "u") >= 1) and (flt + (kind == "f") >= 1)
            elif a.mode == HOLDING:
                assert kind == "t" and stale_timeout > 0 and s.missed < stale_ticks
            else:
                assert s.missed >= stale_ticks
            assert s.n_unc == s.n_fault == 0  # the estimates are used up by the command
        if kind == "t" and stale_timeout == 0.0:
            assert actions == []
        if kind == "y" and before == SAFE and s.state == SAFE:
            assert kinds == [ANSWER]  # in safe hold every measurement is answered at once
        if s.fresh:
            assert s.state != SAFE and s.missed == 0 and s.answered
        assert s.state in (TRACKING, HOLDING, SAFE)
        assert s.missed <= s.missed_total
    assert s.commands == answers <= measurements
    assert s.safe_entries == engages


def test_missed_ticks_lead_to_the_safe_hold_and_fresh_estimates_out_of_it():
    s = Supervisor(stale_ticks=2, stale_timeout=0.0)
    assert s.measurement(0, 0.0) == []  # waits for its estimates
    assert s.measurement(TICK, 0.0) == []  # tick 0 missed (1)
    actions = s.measurement(2 * TICK, 0.0)  # tick 1 missed (2): safe hold, answered at once
    assert [(a.kind, a.mode, a.engage) for a in actions] == [(ANSWER, SAFE, True)]
    assert s.state == SAFE and s.safe_entries == 1
    assert [a.mode for a in s.measurement(3 * TICK, 0.0)] == [SAFE]  # still, not re-engaged
    s.velocity(4 * TICK)
    s.uncertainty()
    # the fault estimate is still missing: in the safe hold, answered at once all the same
    assert [a.mode for a in s.measurement(4 * TICK, 0.0)] == [SAFE]
    s.uncertainty()  # (the hold's command used up the estimates before it)
    assert [a.kind for a in s.fault()] == [RESUME]  # fresh: out of the hold (answered already)
    assert s.state == TRACKING and s.missed == 0
    assert s.measurement(5 * TICK, 0.0) == []
    # one estimate of each since the last command is here already: the velocity completes
    assert [(a.kind, a.mode) for a in s.velocity(5 * TICK)] == [(ANSWER, TRACKING)]


def test_a_late_measurement_is_answered_with_the_newest_estimates_after_the_timeout():
    s = Supervisor(stale_ticks=3, stale_timeout=0.5)
    s.measurement(0, now=10.0)
    assert s.timer(10.4) == []
    assert [(a.mode, s.missed) for a in s.timer(10.5)] == [(HOLDING, 1)]
    assert s.timer(11.5) == []  # answered: nothing more to do
    assert s.waiting_for() == ()
    s.measurement(TICK, now=12.0)
    assert s.waiting_for() == ("velocity", "uncertainty", "fault")


@pytest.mark.parametrize("ticks, timeout", [(0, 0.5), (1, -1.0), (1, float("inf"))])
def test_bad_parameters_are_refused(ticks, timeout):
    with pytest.raises(ValueError):
        Supervisor(ticks, timeout)
