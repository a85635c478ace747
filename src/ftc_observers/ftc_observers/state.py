"""State held in one float array per observer part, n values (one per joint) per quantity.

The compiled ticks (numba) work on these arrays; the parts' Python classes read them back
as tuples of n numbers.  Both observers of the velocity keep the last measurement y, x̂1
and x̂2 first.

Every array's layout is declared once, as a :class:`Layout` (its quantities in order, each
a fixed number of values or one per joint); the offsets follow from it as pairs (a, b), the
offset being a n + b for an arm of n joints (:func:`at`), so one compiled function serves
every n.  The modules take their named offsets from the declaration (module-level
constants, which the compiled code reads as such); ``test/observers/test_array_layouts.py`` holds
them against the values they had when written by hand.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from arm_model import dynamics as dyn
from puma560_model.jit import refresh

#: The size of a quantity of one value per joint in a :class:`Layout`.
PER_JOINT = "per joint"


class Layout:
    """Offsets of the quantities of one float array, in declaration order.

    ``entries``: (name, width) pairs, width :data:`PER_JOINT` (n values) or a number of
    values (an int >= 1).  ``offset(name)`` is the pair (a, b) of offset a n + b; ``size``
    the array's, as a pair.  Each quantity starts where the one before it ends, so the
    declaration tiles the array (:meth:`spans`); a name given twice is refused.
    """

    def __init__(self, *entries):
        self.names = tuple(name for name, _ in entries)
        self._offsets, self._widths = {}, {}
        a = b = 0
        for name, width in entries:
            if name in self._offsets:
                raise ValueError(f"layout quantity {name!r} declared twice")
            if width != PER_JOINT and not (type(width) is int and width >= 1):
                raise ValueError(
                    f"layout quantity {name!r}: width {width!r} is not {PER_JOINT!r} or an "
                    "int >= 1"
                )
            self._offsets[name], self._widths[name] = (a, b), width
            if width == PER_JOINT:
                a += 1
            else:
                b += width
        self.size = (a, b)

    def offset(self, name: str) -> tuple:
        """(a, b): the quantity ``name`` starts at a n + b."""
        return self._offsets[name]

    def offsets(self, *names) -> tuple:
        """:meth:`offset` of each of ``names``."""
        return tuple(self._offsets[name] for name in names)

    def scalar(self, name: str) -> int:
        """The index of ``name``, the same for every n: it must come before every per-joint
        quantity (ValueError otherwise; use :meth:`offset` and :func:`at` there)."""
        a, b = self._offsets[name]
        if a:
            raise ValueError(
                f"layout quantity {name!r} follows a per-joint quantity: its index depends on n"
            )
        return b

    def scalars(self, *names) -> tuple:
        """:meth:`scalar` of each of ``names``."""
        return tuple(self.scalar(name) for name in names)

    def width(self, name: str, n: int) -> int:
        """The number of values of ``name`` for n joints."""
        w = self._widths[name]
        return n if w == PER_JOINT else w

    def spans(self, n: int) -> list:
        """[(name, start, stop)] of every quantity for n joints, in declaration order."""
        out = []
        for name in self.names:
            a, b = self._offsets[name]
            start = a * n + b
            out.append((name, start, start + self.width(name, n)))
        return out

    def size_for(self, n: int) -> int:
        """The array's length for n joints."""
        return self.size[0] * n + self.size[1]


@njit(cache=True, error_model="numpy")
def at(off, n):
    """The offset a n + b of a :class:`Layout` offset pair ``off`` = (a, b) for n joints."""
    return off[0] * n + off[1]


#: Offsets of the quantities both observers hold first: y (rad), x̂1 (rad), x̂2 (rad/s).
VELOCITY_LAYOUT = (("y", PER_JOINT), ("x1", PER_JOINT), ("x2", PER_JOINT))
Y, X1, X2 = Layout(*VELOCITY_LAYOUT).offsets("y", "x1", "x2")


def values(a, off, n: int, cast=float) -> tuple:
    """The n values of ``a`` from the offset pair ``off`` (:func:`at`) as Python numbers."""
    o = off[0] * n + off[1]
    v = a[o : o + n].tolist()  # Python floats
    return tuple(v) if cast is float else tuple(map(cast, v))


def floats(v, n: int, name: str = "value") -> np.ndarray:
    """Any sequence of n numbers as a contiguous float array (the compiled ticks take
    arrays of that type); ValueError naming ``name`` for another length."""
    a = np.ascontiguousarray(v, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name} must have {n} values (one per joint), got shape {a.shape}")
    return a


def model_of(model=None):
    """``model`` (an ``arm_model.dynamics.Dynamics``), a robot name for ``dyn.load``, or None
    for the paper preset (robot ``puma560_3dof``); and its joint count."""
    if model is None:
        from ftc_common.parameters import ROBOT

        model = ROBOT.default
    if isinstance(model, str):
        model = dyn.load(model)
    return model, int(model.chain.mass.shape[0])


def model_work(n: int) -> np.ndarray:
    """Scratch of :func:`nominal_into`: M and its factor (2 x n x n)."""
    return np.zeros((2, n, n))


@njit(cache=True, error_model="numpy")
def nominal_into(out, model, q, qd, u, mw, b):
    """f(q, qd, u) = M(q)^-1 (u - h(q, qd)) (rad/s², paper eq. 6) into ``out`` (n); ``mw``
    (2 x n x n, :func:`model_work`) and ``b`` (n) are scratch."""
    return dyn.forward_into(out, model, q, qd, u, mw[0], b, mw[1])


class VelocityObserverState:
    """``reset`` and the y, x̂1, x̂2 views of a part whose ``state`` array starts with them
    (``n``: the joint count)."""

    state = None
    n = 0

    def reset(self, y0) -> None:
        """x̂1 = y = y0 (rad); every other state 0."""
        s, n = self.state, self.n
        y = floats(y0, n, "y0")
        s[:] = 0.0
        s[at(Y, n) : at(Y, n) + n] = y
        s[at(X1, n) : at(X1, n) + n] = y

    y = property(lambda self: values(self.state, Y, self.n), doc="last measurement (rad)")
    x1 = property(lambda self: values(self.state, X1, self.n), doc="x̂1 (rad)")
    x2 = property(lambda self: values(self.state, X2, self.n), doc="x̂2 (rad/s)")


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
