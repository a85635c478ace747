"""One sender per input (ftc_common.senders): the contract's publisher told apart from a
foreign one by publication sequence numbers, online (SenderGuard) and in a bag
(filter_senders); the publishers status the runner reads; the supervisor's safe hold on an
untrusted input and on a real-time gap; the runner's stall message."""

import pytest

from ftc_bringup.graph import EDGES, TICK_ORDER
from ftc_bringup.watcher import stall_reason
from ftc_common.senders import (
    FOREIGN,
    UNKNOWN_NODE,
    SenderGuard,
    filter_senders,
    foreign_publishers,
)
from ftc_controller.supervisor import RESUME, SAFE, TRACKING, Supervisor
from ftc_ros import instrumentation, topics

pytestmark = pytest.mark.unit


class Graph:
    """The publishers a guard sees, changed by the test; counts the guard's questions."""

    def __init__(self, *names):
        self.names, self.asked = list(names), 0

    def __call__(self):
        self.asked += 1
        return list(self.names)


def test_foreign_publishers_by_name_with_a_stand_in_where_the_sender_is_absent():
    assert foreign_publishers(["puma_sim"], "puma_sim") == ()
    assert foreign_publishers(["puma_sim", "rogue", "b"], "puma_sim") == ("b", "rogue")
    # a restarted sender's old writer may still be listed: not foreign (stamps judge it)
    assert foreign_publishers(["puma_sim", "puma_sim"], "puma_sim") == ()
    assert foreign_publishers(["ftc_player"], "puma_sim") == ()  # a player stands in
    assert foreign_publishers(["ftc_player", "rogue"], "puma_sim") == ("ftc_player", "rogue")
    assert foreign_publishers([], "puma_sim") == ()


def test_a_clean_input_asks_the_graph_only_for_its_first_message():
    graph = Graph("puma_sim")
    g = SenderGuard("/joint_states", "puma_sim", graph)
    assert [g.admit(s) for s in range(40, 1040)] == [None] * 1000
    assert graph.asked == 1 and g.foreign == () and g.untrusted is None and g.refused == 0


def test_a_rogue_appearing_mid_run_is_refused_and_the_sender_goes_on():
    graph = Graph("puma_sim")
    g = SenderGuard("/joint_states", "puma_sim", graph)
    assert g.admit(500) is None
    graph.names.append("rogue")
    assert g.matched() == ("rogue",) and g.changed
    # interleaved, in any order: the rogue numbers 1, 2, ..., the sender 501, 502, ...
    got = [(s, g.admit(s)) for s in (1, 501, 502, 2, 3, 503, 4, 504)]
    assert [s for s, r in got if r is None] == [501, 502, 503, 504]
    assert [s for s, r in got if r == FOREIGN] == [1, 2, 3, 4]
    assert g.untrusted is None and g.refused == 4 and g.foreign == ("rogue",)


def test_a_rogue_seen_first_by_its_message_is_found_in_the_graph():
    graph = Graph("puma_sim")
    g = SenderGuard("/joint_states", "puma_sim", graph)
    g.admit(10)
    graph.names.append("rogue")  # no matched event yet: its first message comes first
    assert g.admit(1) == FOREIGN and g.foreign == ("rogue",)
    assert g.admit(11) is None and g.admit(2) == FOREIGN


def test_sequences_that_meet_make_the_input_untrusted():
    """A flooding rogue numbers up to the sender's newest number: not told apart."""
    g = SenderGuard("/ftc_controller/torque", "ftc_controller", Graph("ftc_controller"))
    g.admit(100)
    g.publishers = Graph("ftc_controller", "rogue")
    assert g.admit(100) == FOREIGN  # the rogue's sequence, at the sender's newest
    assert g.admit(101) == FOREIGN  # continues both: the sender's and the rogue's
    assert g.untrusted and "met at 101" in g.untrusted
    assert g.admit(102) == FOREIGN  # from now on everything


def test_a_foreign_publisher_before_the_first_message_makes_the_input_untrusted():
    g = SenderGuard("/joint_states", "puma_sim", Graph("puma_sim", "rogue"))
    assert g.admit(1) == FOREIGN
    assert "another publisher than puma_sim was on /joint_states before its first" in g.untrusted
    assert g.foreign == ("rogue",)


def test_more_new_sequences_than_foreign_publishers_is_untrusted():
    g = SenderGuard("/joint_states", "puma_sim", Graph("puma_sim"))
    g.admit(50)
    g.publishers = Graph("puma_sim", "rogue")
    assert g.admit(1) == FOREIGN and g.untrusted is None  # the rogue's sequence
    assert g.admit(900) == FOREIGN and "continues no publisher's sequence" in g.untrusted


def test_a_restarted_sender_and_lost_messages_continue_its_sequence():
    g = SenderGuard("/ftc_observers/velocity", "ftc_observers", Graph("ftc_observers"))
    assert [g.admit(s) for s in (300, 301, 1, 2, 40, 41)] == [None] * 6
    assert g.refused == 0 and g.foreign == ()


def test_without_sequence_numbers_a_foreign_publisher_is_untrusted_at_once():
    graph = Graph("ftc_observers")
    g = SenderGuard("/ftc_observers/velocity", "ftc_observers", graph, sequence=False)
    assert [g.admit(None) for _ in range(3)] == [None] * 3 and graph.asked == 1
    graph.names.append("rogue")
    g.matched()
    assert g.untrusted and "without publication sequence numbers" in g.untrusted
    assert g.admit(None) == FOREIGN


def test_a_publisher_not_named_yet_is_named_once_the_graph_knows_it():
    graph = Graph("ftc_observers")
    g = SenderGuard("/ftc_observers/velocity", "ftc_observers", graph, sequence=False)
    g.admit(None)
    graph.names.append(UNKNOWN_NODE)  # its writer matched before its node was discovered
    g.matched()
    assert g.foreign == (UNKNOWN_NODE,) and g.untrusted
    graph.names[-1] = "rogue"
    g.changed = False
    g.refresh()
    assert g.foreign == ("rogue",) and g.changed


def test_filter_senders_in_a_bag():
    assert filter_senders([7, 1, 8, 2, 9, 3]) == [True, False] * 3
    assert filter_senders([5, 6, 1, 2]) == [True] * 4  # restart after the old writer ended
    assert filter_senders([5, 6, 20, 21]) == [True] * 4  # a gap
    assert filter_senders([5, 1, 6, 7, 2]) == [True, False, True, True, False]
    assert filter_senders([0, 0, 0]) == [True] * 3  # numbers unknown
    assert filter_senders([]) == []


def test_publishers_status_round_trip():
    from diagnostic_msgs.msg import DiagnosticStatus

    a = SenderGuard(topics.JOINT_STATES, "puma_sim")
    b = SenderGuard(topics.TORQUE, "ftc_controller")
    s = instrumentation.publishers_status("ftc_observers", [a, b])
    assert s.level == DiagnosticStatus.OK and s.values == []
    assert s.name == "ftc_observers: publishers"
    a.foreign = ("rogue",)
    b.foreign, b.untrusted = ("x", "y"), "cannot tell"
    assert instrumentation.publishers_status("x", [a]).level == DiagnosticStatus.WARN
    s = instrumentation.publishers_status("ftc_observers", [a, b])
    assert s.level == DiagnosticStatus.ERROR
    assert instrumentation.parse_publishers_status(s) == (
        "ftc_observers",
        {topics.JOINT_STATES: (("rogue",), None), topics.TORQUE: (("x", "y"), "cannot tell")},
    )
    assert instrumentation.parse_publishers_status(type(s)(name="x: refused input")) is None


def test_every_input_of_the_graph_has_its_sender_in_the_contract():
    for topic, _, _ in EDGES:
        assert topic in topics.PUBLISHER
    assert TICK_ORDER[0] == (topics.JOINT_STATES, "puma_sim")


def test_the_tick_s_topics_edges_and_tick_order_as_declared():
    """The graph's per-tick topics as the runner checks their edges (EDGES: topic, minimum
    publishers, minimum subscribers) and as one lockstep tick publishes them (TICK_ORDER:
    topic, publisher): one list of topics, held here as written out in full."""
    assert EDGES == (
        ("/joint_states", 1, 3),
        ("/puma_sim/ground_truth", 1, 2),
        ("/clock", 1, 1),
        ("/ftc_controller/torque", 1, 4),
        ("/fault_injector/fault", 1, 2),
        ("/ftc_observers/velocity", 1, 2),
        ("/ftc_observers/uncertainty", 1, 2),
        ("/ftc_observers/fault", 1, 2),
        ("/ftc_observers/torque_fault", 1, 1),
        ("/ftc_controller/reference", 1, 1),
    )
    assert TICK_ORDER == (
        ("/joint_states", "puma_sim"),
        ("/puma_sim/ground_truth", "puma_sim"),
        ("/clock", "puma_sim"),
        ("/ftc_observers/velocity", "ftc_observers"),
        ("/ftc_observers/uncertainty", "ftc_observers"),
        ("/ftc_observers/fault", "ftc_observers"),
        ("/ftc_observers/torque_fault", "ftc_observers"),
        ("/ftc_controller/torque", "ftc_controller"),
        ("/ftc_controller/reference", "ftc_controller"),
        ("/fault_injector/fault", "fault_injector"),
    )


def test_supervisor_untrusted_input_holds_safely_for_good():
    s = Supervisor(stale_ticks=3, stale_timeout=0.0)
    s.measurement(0, now=0.0)
    assert [a.mode for a in s.distrust()] == [SAFE]  # the waiting measurement
    for k in range(1, 4):
        s.measurement(k, now=0.0)
        assert s.state == SAFE
        assert s.velocity(k) == [] and s.uncertainty() == [] and s.fault() == []  # no resume
    assert s.commands == 4


def test_supervisor_counts_a_real_time_gap_as_missed_ticks():
    s = Supervisor(stale_ticks=5, stale_timeout=0.0)
    s.measurement(0, now=0.0)
    s.velocity(0), s.uncertainty(), s.fault()
    s.gap(3000)  # the next measurement came 3 s late at 1 kHz
    (answer,) = s.measurement(1, now=3.0)
    assert answer.mode == SAFE and answer.engage and s.gaps == 1
    s.velocity(1), s.uncertainty()
    assert [a.kind for a in s.fault()] == [RESUME] and s.state == TRACKING
    s.gap(2)  # fewer than stale_ticks: the estimates are used as they come
    s.measurement(2, now=3.1)
    assert s.state == TRACKING


def test_stall_reason_names_every_topic_behind_and_what_came_before():
    counts = {t: 100 for t, _ in TICK_ORDER}
    for t in (topics.TORQUE, topics.REFERENCE, topics.FAULT):
        counts[t] = 99
    refusals = {"puma_sim": {(topics.TORQUE, "future_stamp"): 3}}
    foreign = {topics.TORQUE: ["rogue"]}
    why = stall_reason(counts, refusals, foreign)
    assert why.startswith("ftc_controller stopped publishing /ftc_controller/torque (99 recorded")
    assert "behind too: /ftc_controller/reference (99), /fault_injector/fault (99)" in why
    assert "refused before it: puma_sim: /ftc_controller/torque: future_stamp 3" in why
    assert "foreign publishers: rogue on /ftc_controller/torque (the graph contract" in why
