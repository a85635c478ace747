"""Compiled rigid-body kernels of a serial chain of n revolute/prismatic joints, for any n.

A chain is a :class:`Chain`: a namedtuple of numpy arrays (float64, int64), one row per
moving joint in chain order (base to tip).  numba types a namedtuple of arrays once per
field-type signature, so ONE compiled kernel serves every robot and every n; inside an
``@njit`` loop the namedtuple costs nothing (its fields are unpacked at compile time), from
Python each call pays numba's argument typing (about 1-2 us for the 12 fields)::

    jtype     int64[n]       0 = revolute (or continuous), 1 = prismatic
    axis      float64[n, 3]  unit joint axis in the joint (= child body) frame
    rot, pos  float64[n,3,3], float64[n, 3]
                             placement of joint i's frame at q_i = 0 in body i-1's frame
                             (body -1 = the base), fixed joints already composed in
    mass      float64[n]     kg, body i (the links merged into it through fixed joints)
    mc        float64[n, 3]  first moment m c (kg m) in body i's frame
    inertia   float64[n,3,3] rotational inertia about body i's frame origin (kg m^2)
    armature  float64[n]     reflected rotor inertia (kg m^2, or kg for prismatic joints)
    gravity   float64[3]     gravity in the base frame (m/s^2)
    frame_body int64[L]      body of each link frame (-1 = base), for forward kinematics
    frame_rot, frame_pos     placement of each link frame in its body's frame

Units: rad, m, rad/s, m/s, N m (N for prismatic joints).  Conventions are pinocchio's
(joint frame = child link frame, spatial algebra of Featherstone), and the results equal
pinocchio's ``rnea``, ``crba``, ``computeGeneralizedGravity``, ``nonLinearEffects``,
``computeCoriolisMatrix``, ``aba`` and ``forwardKinematics`` (test/model/test_arm_model.py).

Every kernel writes into ``out`` in an ``..._into`` variant and allocates its result in the
plain one; work arrays are allocated per call (a few 100 ns at n = 7; bench/model_costs.py).
All compiled code of the package is in this one module: numba's on-disk cache is keyed on
this file, so no cross-module cache refresh is needed.
"""

from __future__ import annotations

from collections import namedtuple
from math import cos, sin, sqrt

import numpy as np
from numba import njit

REVOLUTE, PRISMATIC = 0, 1

#: The chain description the kernels take (see the module docstring for the layout).
Chain = namedtuple(
    "Chain",
    (
        "jtype",
        "axis",
        "rot",
        "pos",
        "mass",
        "mc",
        "inertia",
        "armature",
        "gravity",
        "frame_body",
        "frame_rot",
        "frame_pos",
    ),
)

#: Parameters of the modelling-error torque (paper eq. 27 form), per joint:
#: ``Delta'_i = viscous_i qd_i + amplitude_i sin(frequency_i q_i)``.
Uncertainty = namedtuple("Uncertainty", ("viscous", "amplitude", "frequency"))


# --- small 3-vector helpers (compiled inline) ------------------------------------------------


@njit(cache=True, error_model="numpy", inline="always")
def _cross(a, b, out):
    x = a[1] * b[2] - a[2] * b[1]
    y = a[2] * b[0] - a[0] * b[2]
    z = a[0] * b[1] - a[1] * b[0]
    out[0], out[1], out[2] = x, y, z


@njit(cache=True, error_model="numpy", inline="always")
def _matvec(r, v, out):
    x = r[0, 0] * v[0] + r[0, 1] * v[1] + r[0, 2] * v[2]
    y = r[1, 0] * v[0] + r[1, 1] * v[1] + r[1, 2] * v[2]
    z = r[2, 0] * v[0] + r[2, 1] * v[1] + r[2, 2] * v[2]
    out[0], out[1], out[2] = x, y, z


@njit(cache=True, error_model="numpy", inline="always")
def _tmatvec(r, v, out):
    x = r[0, 0] * v[0] + r[1, 0] * v[1] + r[2, 0] * v[2]
    y = r[0, 1] * v[0] + r[1, 1] * v[1] + r[2, 1] * v[2]
    z = r[0, 2] * v[0] + r[1, 2] * v[1] + r[2, 2] * v[2]
    out[0], out[1], out[2] = x, y, z


@njit(cache=True, error_model="numpy")
def _placements(model, q, rot, pos):
    """rot[i], pos[i]: body i's frame in body i-1's frame at joint positions q."""
    n = q.shape[0]
    for i in range(n):
        a = model.axis[i]
        r0 = model.rot[i]
        if model.jtype[i] == PRISMATIC:
            for r in range(3):
                for c in range(3):
                    rot[i, r, c] = r0[r, c]
                pos[i, r] = model.pos[i, r] + q[i] * (
                    r0[r, 0] * a[0] + r0[r, 1] * a[1] + r0[r, 2] * a[2]
                )
        else:  # Rodrigues: rot0 @ exp(q [a]x)
            s, c1 = sin(q[i]), cos(q[i])
            v = 1.0 - c1
            x, y, z = a[0], a[1], a[2]
            e00, e01, e02 = c1 + v * x * x, v * x * y - s * z, v * x * z + s * y
            e10, e11, e12 = v * x * y + s * z, c1 + v * y * y, v * y * z - s * x
            e20, e21, e22 = v * x * z - s * y, v * y * z + s * x, c1 + v * z * z
            for r in range(3):
                r_0, r_1, r_2 = r0[r, 0], r0[r, 1], r0[r, 2]
                rot[i, r, 0] = r_0 * e00 + r_1 * e10 + r_2 * e20
                rot[i, r, 1] = r_0 * e01 + r_1 * e11 + r_2 * e21
                rot[i, r, 2] = r_0 * e02 + r_1 * e12 + r_2 * e22
                pos[i, r] = model.pos[i, r]


@njit(cache=True, error_model="numpy")
def _motion_subspace(model, i, sw, sv):
    """S_i = (sw, sv): angular and linear part of joint i's motion subspace, body frame."""
    for k in range(3):
        if model.jtype[i] == PRISMATIC:
            sw[k], sv[k] = 0.0, model.axis[i, k]
        else:
            sw[k], sv[k] = model.axis[i, k], 0.0


@njit(cache=True, error_model="numpy")
def _rnea(model, q, qd, qdd, g, with_armature, tau):
    """Recursive Newton-Euler in body frames, gravity ``g``: tau = M qdd + C qd + g(q)."""
    n = q.shape[0]
    rot = np.empty((n, 3, 3))
    work = np.empty((7 * n + 10, 3))  # one allocation; the rows below are views of it
    pos = work[0:n]
    _placements(model, q, rot, pos)
    w = work[n : 2 * n]  # angular velocity
    v = work[2 * n : 3 * n]  # linear velocity of the body frame origin
    aw = work[3 * n : 4 * n]  # spatial acceleration, angular
    av = work[4 * n : 5 * n]  # spatial acceleration, linear
    fn = work[5 * n : 6 * n]  # force on body i from its parent, moment at origin
    ff = work[6 * n : 7 * n]  # ... and linear part
    sw, sv, t1, t2 = work[7 * n], work[7 * n + 1], work[7 * n + 2], work[7 * n + 3]
    pw, pv, paw, pav = work[7 * n + 4], work[7 * n + 5], work[7 * n + 6], work[7 * n + 7]
    hn, hf = work[7 * n + 8], work[7 * n + 9]
    for k in range(3):
        pw[k], pv[k], paw[k], pav[k] = 0.0, 0.0, 0.0, -g[k]
    for i in range(n):
        if i > 0:
            for k in range(3):
                pw[k], pv[k], paw[k], pav[k] = w[i - 1, k], v[i - 1, k], aw[i - 1, k], av[i - 1, k]
        r = rot[i]
        p = pos[i]
        _motion_subspace(model, i, sw, sv)
        # v_i = X v_parent + S qd
        _cross(pw, p, t1)
        for k in range(3):
            t1[k] = pv[k] + t1[k]
        _tmatvec(r, t1, t2)
        _tmatvec(r, pw, t1)
        for k in range(3):
            w[i, k] = t1[k] + sw[k] * qd[i]
            v[i, k] = t2[k] + sv[k] * qd[i]
        # a_i = X a_parent + S qdd + v_i x (S qd)
        _cross(paw, p, t1)
        for k in range(3):
            t1[k] = pav[k] + t1[k]
        _tmatvec(r, t1, t2)
        _tmatvec(r, paw, t1)
        for k in range(3):
            aw[i, k] = t1[k] + sw[k] * qdd[i]
            av[i, k] = t2[k] + sv[k] * qdd[i]
        wi = w[i]
        vi = v[i]
        _cross(wi, sw, t1)
        for k in range(3):
            aw[i, k] += t1[k] * qd[i]
        _cross(wi, sv, t1)
        _cross(vi, sw, t2)
        for k in range(3):
            av[i, k] += (t1[k] + t2[k]) * qd[i]
        # f_i = I a_i + v_i x* (I v_i)
        m = model.mass[i]
        h = model.mc[i]
        ib = model.inertia[i]
        ai = aw[i]
        li = av[i]
        _matvec(ib, ai, t1)
        _cross(h, li, t2)
        for k in range(3):
            fn[i, k] = t1[k] + t2[k]
        _cross(h, ai, t1)
        for k in range(3):
            ff[i, k] = m * li[k] - t1[k]
        # I v
        _matvec(ib, wi, t1)
        _cross(h, vi, t2)
        for k in range(3):
            hn[k] = t1[k] + t2[k]
        _cross(h, wi, t1)
        for k in range(3):
            hf[k] = m * vi[k] - t1[k]
        _cross(wi, hn, t1)
        _cross(vi, hf, t2)
        for k in range(3):
            fn[i, k] += t1[k] + t2[k]
        _cross(wi, hf, t1)
        for k in range(3):
            ff[i, k] += t1[k]
    for i in range(n - 1, -1, -1):
        _motion_subspace(model, i, sw, sv)
        tau[i] = (
            sw[0] * fn[i, 0]
            + sw[1] * fn[i, 1]
            + sw[2] * fn[i, 2]
            + sv[0] * ff[i, 0]
            + sv[1] * ff[i, 1]
            + sv[2] * ff[i, 2]
        )
        if with_armature:
            tau[i] += model.armature[i] * qdd[i]
        if i > 0:  # f_parent += X^T f_i
            _matvec(rot[i], ff[i], t1)
            _matvec(rot[i], fn[i], t2)
            _cross(pos[i], t1, pw)
            for k in range(3):
                ff[i - 1, k] += t1[k]
                fn[i - 1, k] += t2[k] + pw[k]
    return tau


@njit(cache=True, error_model="numpy")
def rnea_into(tau, model, q, qd, qdd):
    """tau = M(q) qdd + C(q, qd) qd + g(q) (N m), armature included, written into ``tau``."""
    return _rnea(model, q, qd, qdd, model.gravity, True, tau)


@njit(cache=True, error_model="numpy")
def rnea(model, q, qd, qdd):
    """Inverse dynamics: tau = M(q) qdd + C(q, qd) qd + g(q) (N m), armature included."""
    return _rnea(model, q, qd, qdd, model.gravity, True, np.empty(q.shape[0]))


@njit(cache=True, error_model="numpy")
def gravity_into(out, model, q):
    """g(q) (N m): the torque that holds the chain still at q, written into ``out``."""
    z = np.zeros(q.shape[0])
    return _rnea(model, q, z, z, model.gravity, False, out)


@njit(cache=True, error_model="numpy")
def gravity(model, q):
    """g(q) (N m): the torque that holds the chain still at q."""
    return gravity_into(np.empty(q.shape[0]), model, q)


@njit(cache=True, error_model="numpy")
def coriolis_into(out, model, q, qd):
    """C(q, qd) qd (N m): the velocity-product (Coriolis and centrifugal) torque."""
    z = np.zeros(q.shape[0])
    return _rnea(model, q, qd, z, np.zeros(3), False, out)


@njit(cache=True, error_model="numpy")
def coriolis(model, q, qd):
    """C(q, qd) qd (N m): the velocity-product (Coriolis and centrifugal) torque."""
    return coriolis_into(np.empty(q.shape[0]), model, q, qd)


@njit(cache=True, error_model="numpy")
def nonlinear_effects_into(out, model, q, qd):
    """C(q, qd) qd + g(q) (N m), written into ``out``."""
    z = np.zeros(q.shape[0])
    return _rnea(model, q, qd, z, model.gravity, False, out)


@njit(cache=True, error_model="numpy")
def nonlinear_effects(model, q, qd):
    """C(q, qd) qd + g(q) (N m)."""
    return nonlinear_effects_into(np.empty(q.shape[0]), model, q, qd)


@njit(cache=True, error_model="numpy")
def _add_transformed_inertia(r, p, m, h, ib, hp, ibp):
    """Add body inertia (m, h, ib) given in a child frame placed at (r, p) to the parent's
    (m, hp, ibp) expressed in the parent frame (masses are added by the caller)."""
    rh = np.empty(3)
    _matvec(r, h, rh)
    # R ib R^T
    for a in range(3):
        for b in range(3):
            s = 0.0
            for k in range(3):
                for c in range(3):
                    s += r[a, k] * ib[k, c] * r[b, c]
            ibp[a, b] += s
    # - m [p]x^2 - [p]x [rh]x - [rh]x [p]x  =  m (|p|^2 1 - p p^T) + 2 (p.rh) 1 - p rh^T - rh p^T
    pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
    prh = p[0] * rh[0] + p[1] * rh[1] + p[2] * rh[2]
    for a in range(3):
        for b in range(3):
            d = 1.0 if a == b else 0.0
            ibp[a, b] += m * (pp * d - p[a] * p[b]) + 2.0 * prh * d - p[a] * rh[b] - rh[a] * p[b]
        hp[a] += rh[a] + m * p[a]


@njit(cache=True, error_model="numpy")
def crba_into(out, model, q):
    """M(q), the joint-space inertia matrix (kg m^2), armature on the diagonal, into ``out``."""
    n = q.shape[0]
    rot = np.empty((n, 3, 3))
    pos = np.empty((n, 3))
    _placements(model, q, rot, pos)
    cm = model.mass.copy()
    ch = model.mc.copy()
    ci = model.inertia.copy()
    for i in range(n - 1, 0, -1):
        cm[i - 1] += cm[i]
        _add_transformed_inertia(rot[i], pos[i], cm[i], ch[i], ci[i], ch[i - 1], ci[i - 1])
    work = np.empty((7, 3))
    sw, sv, fn, ff, t1, t2, t3 = work[0], work[1], work[2], work[3], work[4], work[5], work[6]
    for i in range(n - 1, -1, -1):
        _motion_subspace(model, i, sw, sv)
        # F = Ic S: n = Ib sw + h x sv, f = m sv - h x sw
        _matvec(ci[i], sw, t1)
        _cross(ch[i], sv, t2)
        _cross(ch[i], sw, t3)
        for k in range(3):
            fn[k] = t1[k] + t2[k]
            ff[k] = cm[i] * sv[k] - t3[k]
        out[i, i] = model.armature[i] + (
            sw[0] * fn[0]
            + sw[1] * fn[1]
            + sw[2] * fn[2]
            + sv[0] * ff[0]
            + sv[1] * ff[1]
            + sv[2] * ff[2]
        )
        for j in range(i, 0, -1):  # F to body j-1's frame
            _matvec(rot[j], ff, t1)
            _matvec(rot[j], fn, t2)
            _cross(pos[j], t1, t3)
            for k in range(3):
                ff[k] = t1[k]
                fn[k] = t2[k] + t3[k]
            _motion_subspace(model, j - 1, sw, sv)
            mji = (
                sw[0] * fn[0]
                + sw[1] * fn[1]
                + sw[2] * fn[2]
                + sv[0] * ff[0]
                + sv[1] * ff[1]
                + sv[2] * ff[2]
            )
            out[j - 1, i] = mji
            out[i, j - 1] = mji
    return out


@njit(cache=True, error_model="numpy")
def crba(model, q):
    """M(q), the joint-space inertia matrix (kg m^2), armature on the diagonal."""
    n = q.shape[0]
    return crba_into(np.empty((n, n)), model, q)


@njit(cache=True, error_model="numpy")
def _cholesky_solve_from(a, m, b, x):
    """x = a^-1 b for a symmetric positive definite a; ``m`` receives the factor (``m`` may
    be ``a``: then a is overwritten by its factor)."""
    n = b.shape[0]
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= m[j, k] * m[j, k]
        d = sqrt(s)
        m[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= m[i, k] * m[j, k]
            m[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= m[i, k] * x[k]
        x[i] = s / m[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= m[k, i] * x[k]
        x[i] = s / m[i, i]
    return x


@njit(cache=True, error_model="numpy")
def _cholesky_solve(m, b, x):
    """x = m^-1 b for a symmetric positive definite m; m is overwritten by its factor."""
    return _cholesky_solve_from(m, m, b, x)


@njit(cache=True, error_model="numpy")
def forward_dynamics_into(out, model, q, qd, tau):
    """qdd = M(q)^-1 (tau - C(q, qd) qd - g(q)) (rad/s^2), armature in M, into ``out``.

    CRBA and a Cholesky solve: the same qdd as pinocchio's ``aba``."""
    n = q.shape[0]
    m = crba_into(np.empty((n, n)), model, q)
    b = nonlinear_effects_into(np.empty(n), model, q, qd)
    for i in range(n):
        b[i] = tau[i] - b[i]
    return _cholesky_solve(m, b, out)


@njit(cache=True, error_model="numpy")
def forward_dynamics(model, q, qd, tau):
    """qdd = M(q)^-1 (tau - C(q, qd) qd - g(q)) (rad/s^2), armature in M."""
    return forward_dynamics_into(np.empty(q.shape[0]), model, q, qd, tau)


@njit(cache=True, error_model="numpy")
def body_placements(model, q):
    """World (base-frame) placement of every moving body: (rot (n,3,3), pos (n,3))."""
    n = q.shape[0]
    rot = np.empty((n, 3, 3))
    pos = np.empty((n, 3))
    _placements(model, q, rot, pos)
    orot = np.empty((n, 3, 3))
    opos = np.empty((n, 3))
    for i in range(n):
        if i == 0:
            orot[0] = rot[0]
            opos[0] = pos[0]
        else:
            for a in range(3):
                opos[i, a] = opos[i - 1, a]
                for b in range(3):
                    s = 0.0
                    for k in range(3):
                        s += orot[i - 1, a, k] * rot[i, k, b]
                    orot[i, a, b] = s
                    opos[i, a] += orot[i - 1, a, b] * pos[i, b]
    return orot, opos


@njit(cache=True, error_model="numpy")
def forward_kinematics_into(out, model, q):
    """4x4 homogeneous transform, base frame to each link frame (``frame_*``), into ``out``
    (shape (L, 4, 4))."""
    orot, opos = body_placements(model, q)
    for f in range(model.frame_body.shape[0]):
        b = model.frame_body[f]
        fr = model.frame_rot[f]
        fp = model.frame_pos[f]
        for a in range(3):
            for c in range(3):
                if b < 0:
                    out[f, a, c] = fr[a, c]
                else:
                    s = 0.0
                    for k in range(3):
                        s += orot[b, a, k] * fr[k, c]
                    out[f, a, c] = s
            if b < 0:
                out[f, a, 3] = fp[a]
            else:
                out[f, a, 3] = (
                    opos[b, a]
                    + orot[b, a, 0] * fp[0]
                    + orot[b, a, 1] * fp[1]
                    + orot[b, a, 2] * fp[2]
                )
            out[f, 3, a] = 0.0
        out[f, 3, 3] = 1.0
    return out


@njit(cache=True, error_model="numpy")
def forward_kinematics(model, q):
    """4x4 homogeneous transform, base frame to each link frame, shape (L, 4, 4)."""
    return forward_kinematics_into(np.empty((model.frame_body.shape[0], 4, 4)), model, q)


# --- Coriolis matrix (world-frame spatial algebra, 6-vectors [angular, linear]) ---------------


@njit(cache=True, error_model="numpy")
def _cross_motion(v, u, out):
    """out = v x u (spatial motion cross product)."""
    out[0] = v[1] * u[2] - v[2] * u[1]
    out[1] = v[2] * u[0] - v[0] * u[2]
    out[2] = v[0] * u[1] - v[1] * u[0]
    out[3] = v[1] * u[5] - v[2] * u[4] + v[4] * u[2] - v[5] * u[1]
    out[4] = v[2] * u[3] - v[0] * u[5] + v[5] * u[0] - v[3] * u[2]
    out[5] = v[0] * u[4] - v[1] * u[3] + v[3] * u[1] - v[4] * u[0]


@njit(cache=True, error_model="numpy")
def _skew_into(a, out, r0, c0, scale):
    """out[r0:r0+3, c0:c0+3] += scale * [a]x."""
    out[r0 + 0, c0 + 1] -= scale * a[2]
    out[r0 + 0, c0 + 2] += scale * a[1]
    out[r0 + 1, c0 + 0] += scale * a[2]
    out[r0 + 1, c0 + 2] -= scale * a[0]
    out[r0 + 2, c0 + 0] -= scale * a[1]
    out[r0 + 2, c0 + 1] += scale * a[0]


@njit(cache=True, error_model="numpy")
def coriolis_matrix_into(out, model, q, qd):
    """C(q, qd) (kg m^2/s) with C qd = the velocity-product torque and dM/dt - 2 C skew:
    the Christoffel-consistent factorisation, as pinocchio's ``computeCoriolisMatrix``.

    Per body k (world frame): B_k = 1/2 [(v x*) I + (I v) xbar - I (v x)], and for j <= i
    C_ij = S_i . (Ic_i dS_j + Bc_i S_j),  C_ji = S_j . (Ic_i dS_i + Bc_i S_i), with
    Ic, Bc the sums over bodies i..n-1 and dS_j = v_j x S_j."""
    n = q.shape[0]
    orot, opos = body_placements(model, q)
    s = np.empty((n, 6))  # world-frame motion subspace
    ds = np.empty((n, 6))
    vel = np.zeros(6)
    ic = np.zeros((n, 6, 6))
    bc = np.zeros((n, 6, 6))
    sw = np.empty(3)
    sv = np.empty(3)
    t1 = np.empty(3)
    t2 = np.empty(3)
    c0 = np.empty(3)
    iv = np.empty(6)
    tmp = np.empty(6)
    for i in range(n):
        r = orot[i]
        p = opos[i]
        _motion_subspace(model, i, sw, sv)
        _matvec(r, sw, t1)
        _matvec(r, sv, t2)
        s[i, 0], s[i, 1], s[i, 2] = t1[0], t1[1], t1[2]
        _cross(p, t1, c0)
        for k in range(3):
            s[i, 3 + k] = t2[k] + c0[k]
        for k in range(6):
            vel[k] += s[i, k] * qd[i]
        _cross_motion(vel, s[i], tmp)
        for k in range(6):
            ds[i, k] = tmp[k]
        # world-frame spatial inertia at the world origin: m, h0 = m c0, Ibar0
        m = model.mass[i]
        _matvec(r, model.mc[i], t1)  # R h
        hw = np.empty(3)
        for k in range(3):
            hw[k] = t1[k] + m * p[k]
        # Ibar0 = R Ibar R^T - m[p]x^2 - [p]x[Rh]x - [Rh]x[p]x
        ib = np.zeros((3, 3))
        hz = np.zeros(3)
        _add_transformed_inertia(r, p, m, model.mc[i], model.inertia[i], hz, ib)
        y = ic[i]
        for a in range(3):
            for b in range(3):
                y[a, b] = ib[a, b]
            y[3 + a, 3 + a] = m
        _skew_into(hw, y, 0, 3, 1.0)  # n = Ib w + h x v
        _skew_into(hw, y, 3, 0, -1.0)  # f = m v - h x w
        # B = 1/2 [(v x*) Y + (Y v) xbar - Y (v x)]
        for a in range(6):
            s_ = 0.0
            for b in range(6):
                s_ += y[a, b] * vel[b]
            iv[a] = s_
        bm = bc[i]
        vx = np.zeros((6, 6))  # motion cross matrix of vel
        _skew_into(vel[:3], vx, 0, 0, 1.0)
        _skew_into(vel[:3], vx, 3, 3, 1.0)
        _skew_into(vel[3:], vx, 3, 0, 1.0)
        for a in range(6):
            for b in range(6):
                acc = 0.0
                for k in range(6):
                    # (v x*) = -(v x)^T
                    acc += -vx[k, a] * y[k, b] - y[a, k] * vx[k, b]
                bm[a, b] = 0.5 * acc
        # (f xbar) with f = (fn, ff): [[-[fn]x, -[ff]x], [-[ff]x, 0]]
        _skew_into(iv[:3], bm, 0, 0, -0.5)
        _skew_into(iv[3:], bm, 0, 3, -0.5)
        _skew_into(iv[3:], bm, 3, 0, -0.5)
    for i in range(n - 2, -1, -1):
        for a in range(6):
            for b in range(6):
                ic[i, a, b] += ic[i + 1, a, b]
                bc[i, a, b] += bc[i + 1, a, b]
    f1 = np.empty(6)
    for i in range(n):
        y = ic[i]
        bm = bc[i]
        for j in range(i + 1):
            # f1 = Ic_i dS_j + Bc_i S_j ;  f2 = Ic_i dS_i + Bc_i S_i
            for a in range(6):
                acc1 = 0.0
                acc2 = 0.0
                for b in range(6):
                    acc1 += y[a, b] * ds[j, b] + bm[a, b] * s[j, b]
                    acc2 += y[a, b] * ds[i, b] + bm[a, b] * s[i, b]
                f1[a] = acc1
                tmp[a] = acc2
            cij = 0.0
            cji = 0.0
            for a in range(6):
                cij += s[i, a] * f1[a]
                cji += s[j, a] * tmp[a]
            out[i, j] = cij
            out[j, i] = cji
    return out


@njit(cache=True, error_model="numpy")
def coriolis_matrix(model, q, qd):
    """C(q, qd) (kg m^2/s): C qd = the velocity-product torque, dM/dt - 2 C skew."""
    n = q.shape[0]
    return coriolis_matrix_into(np.empty((n, n)), model, q, qd)


@njit(cache=True, error_model="numpy")
def uncertainty_torque_into(out, unc, q, qd):
    """Delta'_i = viscous_i qd_i + amplitude_i sin(frequency_i q_i) (N m), into ``out``."""
    for i in range(q.shape[0]):
        out[i] = unc.viscous[i] * qd[i] + unc.amplitude[i] * sin(unc.frequency[i] * q[i])
    return out


@njit(cache=True, error_model="numpy")
def uncertainty_torque(unc, q, qd):
    """Delta'_i = viscous_i qd_i + amplitude_i sin(frequency_i q_i) (N m)."""
    return uncertainty_torque_into(np.empty(q.shape[0]), unc, q, qd)
