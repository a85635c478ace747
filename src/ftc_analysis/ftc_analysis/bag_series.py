"""A recorded run as the same time series the headless run produces.

Reads a bag of this graph (a rosbag2 directory; MCAP storage read with ``mcap``, any other
storage with ``rosbags``) and aligns it per tick k (docs/graph_contract.md), by stamps,
never by position:

* stamped JointState topics (measurement, ground truth, velocity estimate, torque,
  reference) by their header stamps;
* the observer's Float64MultiArray estimates (uncertainty, fault), which carry no stamp, by
  send time: the observer publishes uncertainty, fault, then the velocity estimate of the
  same tick, so each belongs to the first velocity estimate sent at or after it;
* the injector's fault (no stamp either) by its place in the injector's sequence (MCAP
  sequence): the injector publishes exactly one per tick, so the n-th belongs to the n-th
  tick it answered, the offset read from the send times of all of them
  (:func:`pair_by_publication_order`), since with one process per node a fault can reach
  the recorder before the ground truth it answers;
* the per-joint fault status from the observer's stamped ``/diagnostics`` entries;
* the diagnosis' final times from its latched topics: the flag time per joint
  (``/ftc_observers/fault_flag_time``; a bag recorded before the observer published it has
  none, and the flag time is then reported as not recorded, never estimated), and with
  ``method: robust`` the actuator view (flag times from the actuator statuses on
  ``/diagnostics``, onset estimates from ``/ftc_observers/actuator_onset``);
* the true fault's shape and faulty joints/actuators from ``/fault_injector/state``.

The send time is the publisher's (the middleware's source timestamp, MCAP publish time) where
the recorder got it, else the recorder's receive time (MCAP log time), which keeps the
order of one publisher's messages (the observer's four of a tick), not always that of two
publishers' (docs/bag_analysis.md, "Pairing by stamps").

What the bag lacks is reported, not guessed: the ticks missing per topic (on the plant's
tick grid, from the first to the last measurement), unstamped messages that no tick claims,
duplicate stamps, and messages that cannot be decoded, do not hold three joint values or
carry a stamp off the run's tick grid (skipped and counted per topic).  A tick enters the
series only if every per-tick value is there; metrics are computed on the ticks that are.

The scenario file of the run (:func:`recorded_scenario`) is read from the bag: the
recorder's attachment ``scenario.yaml``, else metadata.yaml's ``custom_data`` entry.

Errors that leave nothing to analyse (missing topics, no metadata, a damaged file) raise
:class:`BagError` with what is wrong, never a bare traceback.
"""

from __future__ import annotations

import bisect
import math
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from arm_model import model_error
from ftc_analysis.metrics import fault_onset
from ftc_common.senders import filter_senders
from ftc_common.timebase import seconds, tick_ns
from ftc_ros import topics
from puma_sim.plant import uncertainty_acceleration

#: Name of the scenario file in the bag (attachment and custom_data key; the recorder's).
SCENARIO_NAME = "scenario.yaml"
#: How many missing stamps per topic the report lists (the count is always complete).
FIRST_MISSING = 5

#: Per-tick topics and, per field used, the number of values it must hold.
STAMPED = {
    topics.JOINT_STATES: ("position",),
    topics.GROUND_TRUTH: ("position", "velocity"),
    topics.TORQUE: ("effort",),
    topics.REFERENCE: ("position", "velocity", "effort"),
    topics.VELOCITY_ESTIMATE: ("position", "velocity"),
}
UNSTAMPED = {
    topics.UNCERTAINTY_ESTIMATE: ("data",),
    topics.FAULT_ESTIMATE: ("data",),
    topics.FAULT: ("data",),
    topics.TORQUE_FAULT_ESTIMATE: ("data",),
}


class BagError(ValueError):
    """The bag cannot be analysed; the message says why."""


@dataclass
class Received:
    """One message as the bag holds it."""

    log_ns: int  # the recorder's receive time
    sent_ns: int  # the publisher's send time (the receive time if the bag lacks it)
    msg: object
    #: The MCAP sequence: the publisher's publication sequence number, or the recorder's
    #: count of the topic where it could not get that; None where the storage has none.
    seq: int | None = None


@dataclass
class Recording:
    """Every readable message of a bag, per topic in file order, and what could not be read."""

    path: Path
    messages: dict = field(default_factory=dict)  # topic -> [Received]
    unreadable: dict = field(default_factory=dict)  # topic -> {"count", "first"}
    attachments: dict = field(default_factory=dict)  # name -> bytes
    custom_data: dict = field(default_factory=dict)

    def skip(self, topic: str, log_ns: int, reason: str) -> None:
        u = self.unreadable.setdefault(topic, {"count": 0, "first": None})
        u["count"] += 1
        if u["first"] is None:
            u["first"] = {"log_time_ns": int(log_ns), "reason": reason}


def _metadata(path: Path) -> dict:
    """The bag's rosbag2 metadata (``ftc_recording.bag.read_metadata``); BagError if none."""
    from ftc_recording.bag import BagMetadataError, read_metadata

    try:
        return read_metadata(path)
    except BagMetadataError as err:
        raise BagError(str(err)) from None


def recorded_scenario(path) -> tuple[str | None, str]:
    """(text of the scenario file recorded in the bag or None, where it was found)."""
    path = Path(path)
    info = _metadata(path)
    if info.get("storage_identifier") == "mcap":
        from ftc_recording.bag import mcap_attachments

        for rel in info["relative_file_paths"]:
            try:
                for a in mcap_attachments(path / rel):
                    if a.name == SCENARIO_NAME:
                        return a.data.decode("utf-8"), f"attachment {SCENARIO_NAME}"
            except Exception:  # noqa: BLE001 - a damaged file: custom_data may still say it
                break
    text = (info.get("custom_data") or {}).get(SCENARIO_NAME)
    if text:
        return str(text), f"metadata.yaml custom_data {SCENARIO_NAME}"
    return None, "none recorded"


def read_bag(path) -> Recording:
    """Every message of the bag, decoded; undecodable ones skipped and counted per topic."""
    from ftc_recording.bag import mcap_attachments, mcap_messages, typestore

    path = Path(path)
    info = _metadata(path)
    rec = Recording(path, custom_data=dict(info.get("custom_data") or {}))
    store = typestore()
    try:
        if info.get("storage_identifier") == "mcap":
            for rel in info["relative_file_paths"]:
                for a in mcap_attachments(path / rel):
                    rec.attachments[a.name] = a.data
                for schema, channel, m in mcap_messages(path / rel, log_time_order=False):
                    _decode(rec, store, channel.topic, schema.name if schema else "", m)
        else:
            _read_with_rosbags(rec, store)
    except BagError:
        raise
    except (OSError, EOFError) as err:
        raise BagError(f"{path}: cannot read the bag ({err})") from None
    except Exception as err:  # noqa: BLE001 - a corrupted file fails in the reader's depths
        raise BagError(
            f"{path}: cannot read the bag, the file is damaged "
            f"({type(err).__name__}: {err}); try "
            f"python -m ftc_recording.bag_tools recover {path}"
        ) from None
    _drop_foreign(rec)
    return rec


def _drop_foreign(rec: Recording) -> None:
    """Leave out, and count as skipped, the messages of publishers the graph contract does
    not name, told apart by their publication sequence numbers
    (:func:`ftc_common.senders.filter_senders`; docs/graph_contract.md, "One sender per
    input")."""
    for topic in topics.PUBLISHER:
        received = rec.messages.get(topic)
        if not received:
            continue
        keep = filter_senders([r.seq for r in received])
        if all(keep):
            continue
        rec.messages[topic] = [r for r, k in zip(received, keep, strict=True) if k]
        for r, k in zip(received, keep, strict=True):
            if not k:
                rec.skip(
                    topic,
                    r.log_ns,
                    f"a foreign publisher's (its publication sequence numbers are not "
                    f"{topics.PUBLISHER[topic]}'s)",
                )


def _decode(rec: Recording, store, topic: str, msgtype: str, m) -> None:
    try:
        msg = store.deserialize_cdr(bytes(m.data), msgtype)
    except Exception as err:  # noqa: BLE001 - garbage fails anywhere in the deserializer
        rec.skip(topic, m.log_time, f"cannot decode as {msgtype} ({type(err).__name__})")
        return
    sent = m.publish_time or m.log_time
    rec.messages.setdefault(topic, []).append(Received(m.log_time, sent, msg, m.sequence))


def _read_with_rosbags(rec: Recording, store) -> None:
    from rosbags.highlevel import AnyReader

    count: dict = {}  # per topic, as the recorder counts where it has no publication numbers
    with AnyReader([rec.path], default_typestore=store) as reader:
        for conn, t, raw in reader.messages():
            n = count[conn.topic] = count.get(conn.topic, -1) + 1
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as err:  # noqa: BLE001
                rec.skip(conn.topic, t, f"cannot decode as {conn.msgtype} ({type(err).__name__})")
                continue
            rec.messages.setdefault(conn.topic, []).append(Received(t, t, msg, n))


def read_topics(path) -> dict:
    """{topic: [(log_time_ns, message), ...]} of every readable message, in log order."""
    rec = read_bag(path)
    return {t: [(r.log_ns, r.msg) for r in v] for t, v in rec.messages.items()}


def _stamp(m) -> int:
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


def _usable(rec: Recording, topic: str, fields, received: list, n: int = 3) -> list:
    """The messages of ``received`` whose ``fields`` hold n values (one per joint); the rest
    skipped."""
    out = []
    for r in received:
        bad = [f for f in fields if len(getattr(r.msg, f, ())) != n]
        if bad:
            rec.skip(
                topic,
                r.log_ns,
                "malformed: "
                + ", ".join(f"{f} has {len(getattr(r.msg, f, ()))} values" for f in bad),
            )
        else:
            out.append(r)
    return out


def _by_stamp(received: list) -> tuple[dict, int]:
    """({stamp: Received}, duplicates): the first message of each stamp."""
    out, dup = {}, 0
    for r in received:
        k = _stamp(r.msg)
        if k in out:
            dup += 1
        else:
            out[k] = r
    return out, dup


#: A measurement stamp this far (ticks) from both neighbours is garbage, not a tick.
MAX_JUMP_TICKS = 10_000
#: More measurements off the grid than this fraction: the scenario's rate is not the run's.
MAX_OFF_GRID = 0.01


def tick_grid(path, measurements: dict, rate: float) -> range:
    """The run's ticks (ns): the plant's rate, from the first to the last measurement.

    Stamps off the grid's phase and isolated stamps (more than :data:`MAX_JUMP_TICKS` from
    both neighbours) are not ticks; the caller skips them as unreadable.
    """
    step = tick_ns(rate)
    meas = np.array(sorted(measurements), dtype=np.int64)
    if len(meas) < 2:
        raise BagError(f"{path}: fewer than two measurements recorded")
    phases, counts = np.unique(meas % step, return_counts=True)
    phase = phases[np.argmax(counts)]
    on = meas[meas % step == phase]
    if len(meas) - len(on) > MAX_OFF_GRID * len(meas):
        raise BagError(
            f"{path}: {len(meas) - len(on)} of {len(meas)} measurement stamps off the "
            f"{rate:g} Hz grid: another rate than the scenario's?"
        )
    if len(on) >= 2:
        far = np.diff(on) > MAX_JUMP_TICKS * step
        alone = np.concatenate(([far[0]], far[:-1] & far[1:], [far[-1]]))
        on = on[~alone]
    if len(on) < 2:
        raise BagError(f"{path}: fewer than two measurements on the tick grid")
    return range(int(on[0]), int(on[-1]) + step, step)


def pair_by_send_time(anchors: dict, received: list, side: str) -> tuple[dict, int]:
    """Give each unstamped message the stamp of its anchor; ({stamp: Received}, unpaired).

    ``anchors`` = {stamp: Received} of a stamped topic.  ``side="next"``: a message belongs
    to the first anchor sent at or after it (of the ones it could belong to, the last one
    sent before the anchor wins); ``side="previous"``: to the last anchor sent at or before
    it (the first one sent after the anchor wins).  Messages no anchor claims are unpaired.
    """
    order = sorted(anchors.items(), key=lambda kv: kv[1].sent_ns)
    times = [r.sent_ns for _, r in order]
    out, unpaired = {}, 0
    for r in received:
        if side == "next":
            i = bisect.bisect_left(times, r.sent_ns)
            if i == len(order):
                unpaired += 1
                continue
            k = order[i][0]
            if k in out:
                unpaired += 1  # an earlier message of the same anchor: superseded
            out[k] = r
        else:
            i = bisect.bisect_right(times, r.sent_ns) - 1
            if i < 0:
                unpaired += 1
                continue
            k = order[i][0]
            if k in out:
                unpaired += 1  # a later message of the same anchor: the first one answered it
                continue
            out[k] = r
    return out, unpaired


#: What a change of offset costs :func:`pair_by_publication_order`, in votes against it: a
#: change needs more than this many messages after it (or before it) that agree on it.
OFFSET_CHANGE_COST = 10
#: Distinct offsets it considers (the most frequent ones): more only in a damaged bag.
MAX_OFFSETS = 16


def publication_positions(received: list) -> list:
    """Each message's place in its publisher's sequence: its MCAP ``sequence`` (the
    publisher's publication sequence number, or where the recorder could not get it, its
    count of the topic, which one publisher's in-order delivery makes the same order), else
    its index in ``received``."""
    if all(r.seq is not None for r in received):
        return [int(r.seq) for r in received]
    return list(range(len(received)))


def _offsets(votes: list, change_cost: int) -> list | None:
    """The non-decreasing step function closest to ``votes`` (one per message, None = no
    vote): the fewest votes against it plus ``change_cost`` per step (Viterbi over the most
    frequent vote values).  None if nothing voted."""
    freq: dict = {}
    for v in votes:
        if v is not None:
            freq[v] = freq.get(v, 0) + 1
    if not freq:
        return None
    states = sorted(sorted(freq, key=lambda v: -freq[v])[:MAX_OFFSETS])
    n_states = len(states)
    cost = [0] * n_states  # no cost for where it starts
    back = []  # per message, per state: the state it came from
    for v in votes:
        came, best, best_j, new = [0] * n_states, None, 0, [0] * n_states
        for j in range(n_states):
            stay = cost[j]
            if best is not None and best + change_cost < stay:
                new[j], came[j] = best + change_cost, best_j
            else:
                new[j], came[j] = stay, j
            if v is not None and v != states[j]:
                new[j] += 1
            if best is None or cost[j] < best:  # the cheapest lower state, for the next j
                best, best_j = cost[j], j
        cost = new
        back.append(came)
    j = min(range(n_states), key=lambda i: cost[i])
    out = [0] * len(votes)
    for i in range(len(votes) - 1, -1, -1):
        out[i] = states[j]
        j = back[i][j]
    return out


def pair_by_publication_order(
    anchors: dict, received: list, grid: range, change_cost: int = OFFSET_CHANGE_COST
) -> tuple[dict, int]:
    """Give each message of a topic that its one publisher sends exactly once per tick (the
    injector's fault) the stamp of its tick; ({stamp: Received}, unpaired).

    The n-th message published answers the n-th tick: its tick on ``grid`` is its place in
    the publisher's sequence (:func:`publication_positions`) plus an offset, the same from
    the first tick the publisher answered on until it skips a tick (or the recorder loses
    one of its messages where the bag has no publication numbers), when it grows by one.
    The offset is read from the send times: each message votes for the tick of the last
    anchor (``anchors`` = {stamp: Received} of the stamped topic it answers) sent at or
    before it, less its place, and the offsets are the non-decreasing step function that the
    fewest votes contradict, a step costing ``change_cost`` votes (:func:`_offsets`).  So a
    message received before its tick's anchor, or after the next one (two publishers'
    messages reach the recorder on separate deliveries, whose order need not be the order
    they were sent in: the processes layout), still goes to its own tick however many come
    in a row, but for more than ``change_cost`` received early at the start of the bag or
    late at its end; and a message missing from the bag leaves a gap in the sequence and
    moves nothing.  Messages whose tick is off the grid or taken by an earlier one (a
    duplicate) are unpaired.
    """
    if not received:
        return {}, 0
    step = grid.step
    order = sorted(anchors.items(), key=lambda kv: kv[1].sent_ns)
    times = [r.sent_ns for _, r in order]
    ticks = [(k - grid.start) // step for k, _ in order]
    pos = publication_positions(received)
    # Publication order (equal places: file order); a message's vote: its candidate - place.
    seq = sorted(range(len(received)), key=lambda i: pos[i])
    votes = []
    for i in seq:
        a = bisect.bisect_right(times, received[i].sent_ns) - 1
        votes.append(ticks[a] - pos[i] if a >= 0 else None)
    offset = _offsets(votes, change_cost)
    if offset is None:  # no anchor sent before any of them
        return {}, len(received)
    out, unpaired = {}, 0
    for j, i in enumerate(seq):
        tick = pos[i] + offset[j]
        if not 0 <= tick < len(grid) or grid[tick] in out:
            unpaired += 1
            continue
        out[grid[tick]] = received[i]
    return out, unpaired


def _status_steps(diag_msgs, n=3):
    """[(stamp_ns, (s1, ..., sn), onsets)] from the observer's per-joint diagnostics of an
    n-joint arm, in stamp order.  ``n``: the joint count (joints named ``joint_1..joint_n``,
    the PUMA's) or the tuple of the arm's joint names (:func:`joint_names`)."""
    names = tuple(f"joint_{i}" for i in range(1, n + 1)) if isinstance(n, int) else tuple(n)
    keys = [f"ftc_observers: {j} fault" for j in names]
    wanted = set(keys)
    steps = []
    for _, m in diag_msgs:
        joints = {s.name: s for s in m.status if s.name in wanted}
        if len(joints) != len(keys):
            continue
        try:
            levels = tuple(int(joints[k].level == 2) for k in keys)
            onsets = tuple(
                float({kv.key: kv.value for kv in joints[k].values}.get("onset_s", "nan"))
                for k in keys
            )
        except (KeyError, ValueError):
            continue
        steps.append((_stamp(m), levels, onsets))
    steps.sort(key=lambda s: s[0])
    return steps


def _learning_steps(diag_msgs):
    """[(stamp_ns, learning)] from the observer's node status (published on every change)."""
    steps = []
    for _, m in diag_msgs:
        for st in m.status:
            if st.name == "ftc_observers: observer":
                values = {kv.key: kv.value for kv in st.values}
                if "learning" in values:
                    steps.append((_stamp(m), values["learning"] == "True"))
    steps.sort(key=lambda x: x[0])
    return steps


def _step_function(ticks, steps, initial):
    """The value of a piecewise-constant signal, given by (stamp, value) changes, per tick."""
    out, i, current = [], 0, initial
    for k in ticks:
        while i < len(steps) and steps[i][0] <= k:
            current = steps[i][1]
            i += 1
        out.append(current)
    return out


def last_array(received: list, n: int = 3) -> list | None:
    """The n values (one per joint) of the last message sent on a latched Float64MultiArray
    topic, or None if the bag has none."""
    ok = [r for r in received if len(getattr(r.msg, "data", ())) == n]
    if not ok:
        return None
    return [float(x) for x in max(ok, key=lambda r: (r.sent_ns, r.log_ns)).msg.data]


def joint_count(joint_states: list) -> int:
    """The arm's number of joints: the length of the name list of the recorded measurement
    ``JointState`` messages (the most common one, so that a malformed message does not
    decide), their position lists' if they name none; 3 (the PUMA preset) without any."""
    lengths = Counter(len(r.msg.name) or len(r.msg.position) for r in joint_states)
    lengths.pop(0, None)
    return lengths.most_common(1)[0][0] if lengths else 3


def joint_names(joint_states: list, n: int) -> tuple:
    """The arm's joint names: the most common name list of the recorded measurement
    ``JointState`` messages of ``n`` names; ``joint_1..joint_n`` (the PUMA's) without any."""
    names = Counter(tuple(r.msg.name) for r in joint_states if len(r.msg.name) == n)
    if names:
        return names.most_common(1)[0][0]
    return tuple(f"joint_{i}" for i in range(1, n + 1))


def actuator_view(diag_msgs, n: int = 3):
    """(flag times, onset estimates) per actuator of an n-joint arm (s, nan = none) from the
    observer's last actuator statuses on /diagnostics (``method: robust``), or (None, None)
    without them."""
    last = None
    for _, m in diag_msgs:
        acts = {s.name: s for s in m.status if s.name.startswith("ftc_observers: actuator_")}
        if len(acts) == n and (last is None or _stamp(m) >= last[0]):
            last = (_stamp(m), acts)
    if last is None:
        return None, None
    flag, onset = [], []
    try:
        for i in range(1, n + 1):
            values = {
                kv.key: kv.value for kv in last[1][f"ftc_observers: actuator_{i} fault"].values
            }
            flag.append(float(values["detected_at_s"]))
            onset.append(float(values["onset_s"]))
    except (KeyError, ValueError):
        return None, None
    return flag, onset


def injected_fault(received: list) -> dict:
    """{"shape", "joints", "magnitude"} of the last fault the injector reported on
    ``/fault_injector/state`` (its KeyValues), {} if it reported none."""
    for r in sorted(received, key=lambda r: (r.sent_ns, r.log_ns), reverse=True):
        values = {kv.key: kv.value for kv in getattr(r.msg, "values", ())}
        if "shape" not in values:
            continue
        try:
            joints = [int(j) for j in yaml.safe_load(values.get("joints", "[]"))]
            magnitude = [float(x) for x in yaml.safe_load(values.get("magnitude", "[]"))]
        except (yaml.YAMLError, TypeError, ValueError):
            continue
        return {"shape": values["shape"], "joints": joints, "magnitude": magnitude or None}
    return {}


def controller_mode(diag_msgs) -> str | None:
    """The controller's mode as its /diagnostics report it (None if it never did)."""
    for _, m in diag_msgs:
        for s in m.status:
            for kv in s.values:
                if kv.key == "mode" and s.name.startswith("ftc_controller"):
                    return kv.value
    return None


def scenario_of_bag(path, scenario=None) -> tuple[str, str]:
    """(text of the scenario file to analyse the bag with, where it came from): the file
    ``scenario`` if given, else the one recorded in the bag, else the paper's."""
    from ftc_analysis.headless import scenario_file

    if scenario is not None:
        return Path(scenario).read_text(), f"{scenario} (given with --scenario)"
    text, where = recorded_scenario(path)
    if text is None:
        return scenario_file().read_text(), f"{scenario_file()} (the paper's: the bag has none)"
    return text, f"recorded in the bag ({where})"


def load_scenario(path, scenario=None):
    """(the :class:`ftc_analysis.headless.Scenario` to analyse the bag with, where it came
    from), as :func:`scenario_of_bag` chooses it."""
    from ftc_analysis.headless import Scenario

    text, source = scenario_of_bag(path, scenario)
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / SCENARIO_NAME
        f.write_text(text)
        try:
            sc = Scenario.load(f)
        except ValueError as err:
            raise BagError(f"{path}: the scenario {source}: {err}") from None
    sc.path = source
    return sc, source


def series_from_bag(path, uncertainty_scale: float | None = None, mode=None, scenario=None):
    """The run recorded in ``path`` as a :class:`ftc_analysis.headless.Series`.

    ``scenario`` (a :class:`~ftc_analysis.headless.Scenario`, default: the one recorded in
    the bag, else the paper's) gives the plant's rate (the tick grid), its
    ``uncertainty_scale`` (the true Δ is computed from the recorded ground truth, for
    evaluation, as the headless run does; the argument overrides it) and the torque limits
    (a tick is saturated where |τ| is at the limit).  ``mode`` defaults to the controller
    mode the bag's /diagnostics report.  ``info`` holds the per-topic counts, ``gaps``,
    ``unreadable`` messages and ``scenario_source``.
    """
    from ftc_analysis.headless import Scenario, Series

    path = Path(path)
    if scenario is None:
        scenario, source = load_scenario(path)
    else:
        source = scenario.path or "given"
    if not isinstance(scenario, Scenario):
        raise TypeError("scenario must be a ftc_analysis.headless.Scenario")
    if uncertainty_scale is None:
        uncertainty_scale = scenario.plant["uncertainty_scale"]
    rec = read_bag(path)
    by_topic = rec.messages
    needed = (*STAMPED, topics.UNCERTAINTY_ESTIMATE, topics.FAULT_ESTIMATE)
    missing = [t for t in needed if not by_topic.get(t)]
    if missing:
        raise BagError(f"{path}: no messages on {', '.join(missing)} (not a bag of this graph?)")
    n = joint_count(by_topic[topics.JOINT_STATES])
    stamped, duplicates = {}, {}
    for topic, fields in STAMPED.items():
        stamped[topic], duplicates[topic] = _by_stamp(
            _usable(rec, topic, fields, by_topic[topic], n)
        )
    # The tick grid: the plant's rate, from the first to the last measurement.
    grid = tick_grid(path, stamped[topics.JOINT_STATES], scenario.plant["rate"])
    on_grid = set(grid)
    for topic in STAMPED:
        for k in [k for k in stamped[topic] if k not in on_grid]:
            r = stamped[topic].pop(k)
            rec.skip(topic, r.log_ns, f"stamp {seconds(k):.9f} s off the run's tick grid")
    usable = {t: _usable(rec, t, f, by_topic.get(t, []), n) for t, f in UNSTAMPED.items()}
    paired, unpaired = {}, {}
    for topic in (topics.UNCERTAINTY_ESTIMATE, topics.FAULT_ESTIMATE):
        paired[topic], unpaired[topic] = pair_by_send_time(
            stamped[topics.VELOCITY_ESTIMATE], usable[topic], "next"
        )
    faults_recorded = bool(by_topic.get(topics.FAULT))
    if faults_recorded:
        paired[topics.FAULT], unpaired[topics.FAULT] = pair_by_publication_order(
            stamped[topics.GROUND_TRUTH], usable[topics.FAULT], grid
        )

    # The torque-space estimate: per tick in bags of this version, absent in older ones.
    torque_recorded = bool(by_topic.get(topics.TORQUE_FAULT_ESTIMATE))
    if torque_recorded:
        topic = topics.TORQUE_FAULT_ESTIMATE
        paired[topic], unpaired[topic] = pair_by_send_time(
            stamped[topics.VELOCITY_ESTIMATE], usable[topic], "next"
        )

    per_tick = {**stamped, **paired}
    gaps = {}
    for topic, values in per_tick.items():
        absent = [k for k in grid if k not in values]
        gaps[topic] = {
            "missing": len(absent),
            "first_missing_s": [seconds(k) for k in absent[:FIRST_MISSING]],
            "unpaired": unpaired.get(topic, 0),
            "duplicates": duplicates.get(topic, 0),
        }
    ticks = [k for k in grid if all(k in values for values in per_tick.values())]
    if len(ticks) < 2:
        raise BagError(f"{path}: fewer than two complete ticks recorded")

    mode = mode or controller_mode(read_diag(by_topic)) or "recorded"
    declared = declared_parameters(rec)

    def arr(topic, name):
        d = per_tick[topic]
        return np.array([tuple(getattr(d[k].msg, name)) for k in ticks], dtype=float)

    diag = read_diag(by_topic)
    steps = _status_steps(diag, joint_names(by_topic[topics.JOINT_STATES], n))
    status = _step_function(ticks, [(ns, levels) for ns, levels, _ in steps], (0,) * n)
    learning = _step_function(ticks, _learning_steps(diag), False)
    detection = steps[-1][2] if steps else (math.nan,) * n
    flag_time = last_array(by_topic.get(topics.FAULT_FLAG_TIME, []), n)
    a_flag, a_onset = actuator_view(diag, n)
    if a_flag is not None:
        recorded_onset = last_array(by_topic.get(topics.ACTUATOR_ONSET, []), n)
        a_onset = recorded_onset if recorded_onset is not None else a_onset
    injected = injected_fault(by_topic.get(topics.FAULT_STATE, []))
    qa, qda = arr(topics.GROUND_TRUTH, "position"), arr(topics.GROUND_TRUTH, "velocity")
    # The run's arm as the plant integrated it (its model error's, the nominal model for
    # ideal): its true uncertainty.
    model = model_error.true_dynamics(
        scenario.plant["robot"],
        scenario.plant.get("model_error", "ideal"),
        scenario.plant.get("model_error_seed", 0),
    ).model
    if int(model.chain.mass.shape[0]) != n:
        raise BagError(
            f"{path}: the bag's JointStates carry {n} joints, the scenario's robot "
            f"{scenario.plant['robot']} has {int(model.chain.mass.shape[0])} ({source})"
        )
    delta = np.array(
        [
            uncertainty_acceleration(a, b, uncertainty_scale, model)
            for a, b in zip(qa, qda, strict=False)
        ]
    )
    blank = np.full((len(ticks), n), math.nan)
    t = np.array([seconds(k) for k in ticks])
    fault_arr = arr(topics.FAULT, "data") if faults_recorded else np.zeros((len(ticks), n))
    tau = arr(topics.TORQUE, "effort")
    limits = np.asarray(scenario.controller["torque_limits"], dtype=float)
    saturated = np.abs(tau) >= limits  # the controller clips to the limit exactly
    return Series(
        mode=mode,
        t=t,
        q=qa,
        qd=qda,
        y=arr(topics.JOINT_STATES, "position"),
        x1_hat=arr(topics.VELOCITY_ESTIMATE, "position"),
        x2_hat=arr(topics.VELOCITY_ESTIMATE, "velocity"),
        delta_hat=arr(topics.UNCERTAINTY_ESTIMATE, "data"),
        delta=delta,
        fault_hat=arr(topics.FAULT_ESTIMATE, "data"),
        z_eq=blank,
        fault=fault_arr,
        tau=tau,
        saturated=saturated,
        q_ref=arr(topics.REFERENCE, "position"),
        qd_ref=arr(topics.REFERENCE, "velocity"),
        qdd_ref=arr(topics.REFERENCE, "effort"),
        status=np.array(status, dtype=int),
        detection_time=np.array(detection, dtype=float),
        learning=np.array(learning, dtype=bool),
        torque_fault_hat=arr(topics.TORQUE_FAULT_ESTIMATE, "data") if torque_recorded else blank,
        actuator_status=np.array(
            [t >= (f if math.isfinite(f) else math.inf) for f in (a_flag or (math.nan,) * n)],
            dtype=int,
        ).T,
        fault_onset=fault_onset(t, fault_arr),
        wall_time=math.nan,
        info={
            "bag": str(path),
            "ticks": len(ticks),
            "grid_ticks": len(grid),
            "counts": {t: len(v) for t, v in by_topic.items()},
            "faults_recorded": faults_recorded,
            "gaps": {
                t: g for t, g in gaps.items() if g["missing"] or g["unpaired"] or g["duplicates"]
            },
            "unreadable": rec.unreadable,
            "scenario_source": source,
            "plant": str(scenario.plant.get("plant", "builtin")),
            "saturation_counts": [int(n) for n in saturated.sum(axis=0)],
            "parameter_mismatches": parameter_mismatches(declared, scenario),
            "declared_parameter_nodes": sorted(declared),
            "torque_limits": [float(x) for x in limits],
            # The diagnosis' flag times (s, nan = none; None: not recorded in this bag).
            "flag_time": flag_time,
            "flag_time_source": topics.FAULT_FLAG_TIME if flag_time is not None else None,
            # The actuator view (method robust), None without one.
            "actuator_flag_time": a_flag,
            "actuator_onset": a_onset,
            # The injected fault, for isolation (None: the bag has no injector state).
            "fault_shape": injected.get("shape"),
            "fault_joints": injected.get("joints"),
            "fault_magnitude": injected.get("magnitude"),
            # Trajectories sent to the controller that took effect (a replay's input).
            "trajectories": trajectory_activations(by_topic),
        },
    )


#: ParameterValue fields by rcl_interfaces/ParameterType.
_PARAMETER_FIELDS = {
    1: "bool_value",
    2: "integer_value",
    3: "double_value",
    4: "string_value",
    5: "byte_array_value",
    6: "bool_array_value",
    7: "integer_array_value",
    8: "double_array_value",
    9: "string_array_value",
}


def declared_parameters(rec: Recording) -> dict:
    """{node: {name: value}} as the nodes declared and set them on ``/parameter_events``
    (what the recorder received: a node that declared before the recorder subscribed is
    absent)."""
    out: dict = {}
    events = sorted(rec.messages.get("/parameter_events", []), key=lambda r: r.log_ns)
    for r in events:
        node = r.msg.node.lstrip("/")
        for p in (*r.msg.new_parameters, *r.msg.changed_parameters):
            name = _PARAMETER_FIELDS.get(p.value.type)
            if name is None:
                continue
            v = getattr(p.value, name)
            out.setdefault(node, {})[p.name] = v.tolist() if hasattr(v, "tolist") else v
    return out


#: Parameters a runner sets for the run's control, not its numbers (the fault's onset is
#: read from the recorded fault): not compared with the scenario.
RUN_CONTROL = {
    ("puma_sim", "duration"),
    ("puma_sim", "autostart"),
    ("puma_sim", "start_subscribers"),
    ("fault_injector", "arm_on_start"),
    ("fault_injector", "fault.onset"),
}


def parameter_mismatches(declared: dict, scenario) -> list:
    """[(node, name, declared, scenario's)] where a node declared another value than the
    scenario's resolved one (nodes and parameters the bag has no declaration of, and
    :data:`RUN_CONTROL`, are skipped)."""
    tables = {
        "puma_sim": scenario.plant,
        "fault_injector": scenario.injector,
        "ftc_observers": scenario.observer,
        "ftc_controller": scenario.controller,
    }
    out = []
    for node, values in tables.items():
        for name, v in declared.get(node, {}).items():
            if (node, name) in RUN_CONTROL:
                continue
            if name in values and not _same(v, values[name]):
                out.append((node, name, v, values[name]))
    return out


def _same(a, b) -> bool:
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        a, b = list(a or []), list(b or [])
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=False))
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return float(a) == float(b)
    return a == b


#: The controller's trajectory input and its status (ftc_controller.controller_node).
TRAJECTORY_TOPIC = "/ftc_controller/joint_trajectory"
TRAJECTORY_STATUS = "ftc_controller: trajectory"


def trajectory_activations(by_topic) -> list:
    """The trajectories that took effect in the recorded run, in order:
    ``[{digest, start_s, tick_ns, message}]`` from the controller's ``active`` statuses on
    /diagnostics (the tick it took effect, its start) and the recorded messages on
    ``/ftc_controller/joint_trajectory`` (``message``: their fields,
    ``ftc_controller.joint_trajectory.message_fields``; None if not recorded).  A
    trajectory of the controller's parameters (digest ``initial``) is the scenario's."""
    from ftc_controller import joint_trajectory as jt

    sent = {}
    for r in by_topic.get(TRAJECTORY_TOPIC, []):
        f = jt.message_fields(r.msg)
        sent[jt.digest(*f)] = [list(x) if isinstance(x, list) else x for x in f]
    out = []
    for _, arr in read_diag(by_topic):
        for s in arr.status:
            if s.name != TRAJECTORY_STATUS:
                continue
            kv = {x.key: x.value for x in s.values}
            if kv.get("event") == "active" and kv.get("digest") != "initial":
                out.append({
                    "digest": kv["digest"], "start_s": float(kv["start_s"]),
                    "tick_ns": int(kv["tick_ns"]), "message": sent.get(kv["digest"]),
                })  # fmt: skip
    return out


def read_diag(by_topic) -> list:
    """[(log_ns, DiagnosticArray)] of the bag."""
    return [(r.log_ns, r.msg) for r in by_topic.get(topics.DIAGNOSTICS, [])]
