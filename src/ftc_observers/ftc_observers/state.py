"""State held in one float array per observer part, three values (joints 1-3) per quantity.

The compiled ticks (numba) work on these arrays; the parts' Python classes read them back
as tuples.  Both observers of the velocity keep the last measurement y, x̂1 and x̂2 first.
"""

from __future__ import annotations

#: Offsets of the quantities both observers hold first: y (rad), x̂1 (rad), x̂2 (rad/s).
Y, X1, X2 = 0, 3, 6


def triple(a, off: int, cast=float) -> tuple:
    """``a[off:off + 3]`` as a tuple of Python numbers."""
    return cast(a[off]), cast(a[off + 1]), cast(a[off + 2])


def floats3(v) -> tuple:
    """Any 3-sequence as the float tuple the compiled ticks take (one compiled signature)."""
    return float(v[0]), float(v[1]), float(v[2])


class VelocityObserverState:
    """``reset`` and the y, x̂1, x̂2 views of a part whose ``state`` array starts with them."""

    state = None

    def reset(self, y0) -> None:
        """x̂1 = y = y0 (rad); every other state 0."""
        s = self.state
        s[:] = 0.0
        s[Y : Y + 3] = s[X1 : X1 + 3] = [float(v) for v in y0]

    y = property(lambda self: triple(self.state, Y), doc="last measurement (rad)")
    x1 = property(lambda self: triple(self.state, X1), doc="x̂1 (rad)")
    x2 = property(lambda self: triple(self.state, X2), doc="x̂2 (rad/s)")
