"""What every receiver checks: a message refused at the graph's boundary, with its reason.

Every node validates what it receives with :func:`joint_vector` or :func:`array_vector`,
which raise :class:`BadMessage` with the reason, and counts refusals with :class:`Refusals`.
No rclpy import: the codec and the tests use it as it is.
"""

from __future__ import annotations

import math

from ftc_common.senders import FOREIGN
from puma560_model.joints import JOINT_NAMES

#: Longest text of a refused value echoed in a reason or a log line (characters).
ECHO_LIMIT = 200


def shorten(text: str, limit: int = ECHO_LIMIT) -> str:
    """``text`` cut to ``limit`` characters, saying how long it was: a refusal never echoes
    a huge value back whole."""
    text = str(text)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


#: The one tuple object of each set of joint names in use (:func:`joint_names`): the
#: decoders (:mod:`ftc_ros.cdr`) hand it on, so that :func:`joint_vector` knows a message
#: naming a node's joints in order by identity.
_NAMES: dict = {JOINT_NAMES: JOINT_NAMES}


def joint_names(names) -> tuple:
    """The one tuple object of ``names`` (e.g. ``arm_model.robot.load_robot(robot)
    .joint_names``): what a node passes to :func:`joint_vector` and publishes with.  The
    PUMA preset's is ``puma560_model.joints.JOINT_NAMES`` itself."""
    t = tuple(str(n) for n in names)
    one = _NAMES.get(t)
    if one is None:
        one = _NAMES[t] = t
        import sys

        cdr = sys.modules.get("ftc_ros.cdr")
        if cdr is not None:  # layouts decoded before hold another tuple of these names
            cdr.forget_layouts()
    return one


def canonical(names: tuple) -> tuple:
    """``names`` (a tuple), or the one object of the same names if a node uses them."""
    return _NAMES.get(names, names)


def robot_joint_names(robot: str) -> tuple:
    """:func:`joint_names` of the arm_model robot ``robot``."""
    from arm_model.robot import load_robot

    return joint_names(load_robot(robot).joint_names)


class BadMessage(ValueError):
    """A message refused at the graph's boundary; ``reason`` is a short counter key.  The
    detail is shortened (:func:`shorten`)."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {shorten(detail)}")
        self.reason = reason


def _finite_vector(values, what: str, limit: float | None, n: int):
    if len(values) != n:
        raise BadMessage("wrong_length", f"{what} has {len(values)} values, expected {n}")
    out = tuple(float(v) for v in values)
    if not all(math.isfinite(v) for v in out):
        raise BadMessage("non_finite", f"{what} contains NaN or inf: {list(out)}")
    if limit is not None and max(abs(v) for v in out) > limit:
        raise BadMessage("out_of_range", f"{what} exceeds {limit:g} in magnitude: {list(out)}")
    return out


def _fast(values, limit, n):
    """``values`` if it is a tuple of ``n`` finite floats within ``limit`` (what the CDR
    decoders give for a valid message), else None: the checks of :func:`_finite_vector` in
    one pass, without building anything."""
    if type(values) is not tuple or len(values) != n:
        return None
    if n == 3:  # the PUMA preset, unrolled
        a, b, c = values
        if (
            type(a) is float
            and type(b) is float
            and type(c) is float
            and a - a == 0.0  # NaN and inf give NaN
            and b - b == 0.0
            and c - c == 0.0
            and (limit is None or (abs(a) <= limit and abs(b) <= limit and abs(c) <= limit))
        ):
            return values
        return None
    for v in values:
        if type(v) is not float or v - v != 0.0:  # NaN and inf give NaN
            return None
    if limit is not None:
        for v in values:
            if abs(v) > limit:
                return None
    return values


def joint_vector(msg, field: str, limit: float | None = None, names: tuple = JOINT_NAMES):
    """The ``field`` ('position', 'velocity' or 'effort') of a JointState, in joint order.

    The message must name exactly the joints ``names`` (the node's robot's, from
    :func:`joint_names`; default the PUMA preset's ``joint_1..joint_3``), in any order
    (values are reordered by name), and carry one finite value per joint in ``field``.

    Fast path: a decoded message (:mod:`ftc_ros.cdr`) naming the joints in order carries
    the ``names`` tuple itself, and its values are a tuple of floats; anything else,
    and any value that fails a check, takes the full checks (which raise with the reason).
    """
    if msg.name is names:
        values = _fast(getattr(msg, field), limit, len(names))
        if values is not None:
            return values
    got = list(msg.name)
    if sorted(got) != sorted(names):
        raise BadMessage("wrong_names", f"expected joint names {list(names)}, got {got}")
    values = _finite_vector(getattr(msg, field), f"JointState.{field}", limit, len(names))
    if got != list(names):
        by_name = dict(zip(got, values, strict=False))
        values = tuple(by_name[n] for n in names)
    return values


def array_vector(msg, limit: float | None = None, n: int = len(JOINT_NAMES)):
    """The ``n`` finite values of a Float64MultiArray, one per joint (``n``: the node's
    robot's joints; default the PUMA preset's three)."""
    values = _fast(msg.data, limit, n)
    if values is not None:
        return values
    return _finite_vector(msg.data, "Float64MultiArray.data", limit, n)


class Refusals:
    """Counts the refused messages of one input (``topic``) by reason and warns, throttled,
    through a node's logger.  :class:`ftc_ros.instrumentation.RefusalReport` reports them."""

    def __init__(self, logger, topic: str, throttle_s: float = 1.0):
        self.counts: dict[str, int] = {}
        self._logger = logger
        self.topic = topic
        self._throttle = throttle_s
        #: The input's :class:`ftc_common.senders.SenderGuard` (set by
        #: :func:`ftc_ros.messages.subscribe` on a topic of the contract), or None.
        self.guard = None
        #: Called (no arguments) when the guard's foreign publishers or trust change: the
        #: node's report sends at once, the controller holds safely.
        self.on_sender_change: list = []

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def refuse(self, err: BadMessage) -> None:
        self.counts[err.reason] = self.counts.get(err.reason, 0) + 1
        self._logger.warning(
            f"refused message on {self.topic} ({err}); holding the last valid value "
            f"[{self.total} refused so far]",
            throttle_duration_sec=self._throttle,
        )

    def refuse_stamp(self, refusal) -> None:
        """Count a :class:`ftc_common.lockstep.Refusal` (a stamp refused) like a bad message."""
        self.refuse(BadMessage(refusal.reason, refusal.detail))

    def sender_changed(self) -> None:
        """The guard saw a new foreign publisher or stopped trusting the input: say so in the
        log (at once, unthrottled: it happens once per publisher) and tell the listeners."""
        g = self.guard
        if g is None or not g.changed:
            return
        g.changed = False
        if g.untrusted is not None:
            self._logger.error(
                f"input {self.topic} untrusted: {g.untrusted}; every further message on it is "
                f"refused ({FOREIGN})"
            )
        else:
            self._logger.error(
                f"foreign publisher on {self.topic}: {', '.join(g.foreign)} (the graph contract "
                f"names {g.sender}); its messages are refused ({FOREIGN}), told apart from "
                f"{g.sender}'s by their publication sequence numbers"
            )
        for callback in self.on_sender_change:
            callback()
