"""The graph's loop compiled: plant, fault injector, observer and controller for N ticks.

:func:`run_loop` is the loop of :mod:`ftc_analysis.headless` (docs/graph_contract.md, "The
same loop without ROS") as one numba-compiled function.  It calls the very functions the
nodes call once per tick, on the cores' own state arrays:

* plant: :func:`puma_sim.plant.plant_tick` and :func:`puma_sim.plant.measurement`;
* fault injector: :func:`fault_injector.faults.fault_acceleration`;
* observer: :func:`ftc_observers.pipeline.observer_step` (NN, super-twisting or
  extended-state observer, diagnosis);
* controller: :func:`ftc_controller.trajectory.reference_into` and
  :func:`ftc_controller.law.computed_torque`.

So a compiled run gives the floats of the per-tick loop over the cores' Python interface
(``headless.run(..., compiled=False)``) and of the ROS graph, bit for bit
(``test/test_closed_loop.py``, ``analyze --compare-headless``).  What the loop does not
model is what the headless run has no use for: fault injection or clearing mid-run through
the service, the controller's safe hold and resume blend, lockstep waits.

Each tick k writes one row of ``rec`` (N x :data:`COLUMNS`), in the units of
:class:`ftc_analysis.headless.Series`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fault_injector.faults import fault_acceleration
from fault_injector.profiles import has_started
from ftc_controller.law import computed_torque
from ftc_controller.trajectory import reference_into
from ftc_observers import pipeline as obs
from ftc_observers.pipeline import observer_step
from puma560_model.akb_model import inertia_terms, solve_inertia
from puma560_model.jit import refresh
from puma_sim.plant import measurement, plant_tick, uncertainty_torque

#: Columns of the record, 3 each (joint 1..3) unless noted.
Q, QD, Y, X1, X2, DELTA_HAT, DELTA, FAULT_HAT, Z_EQ, FAULT, TAU = range(0, 33, 3)
SATURATED, Q_REF, QD_REF, QDD_REF, STATUS = range(33, 48, 3)
LEARNING = 48  # one column
#: The actuator view: torque-space fault estimate (N*m; both methods) and the robust
#: method's per-actuator flags.
TORQUE_FAULT_HAT, ACTUATOR_STATUS = 49, 52
COLUMNS = 55


@njit(cache=True)
def _put(rec, k, off, v):
    rec[k, off], rec[k, off + 1], rec[k, off + 2] = v[0], v[1], v[2]


@njit(cache=True)
def _get(a, off):
    return a[off], a[off + 1], a[off + 2]


@njit(cache=True)
def true_uncertainty(q, qd, scale):
    """Delta(q, qd) = -M(q)^-1 Delta'(q, qd) of eq. 3 (rad/s^2): evaluation only."""
    d = solve_inertia(inertia_terms(q), uncertainty_torque(q, qd, scale))
    return -d[0], -d[1], -d[2]


@njit(cache=True)
def run_loop(
    n, tick_ns, rec,
    q, qd, h, substeps, scale, plant_limits, max_speed, noise_std, noise, resolution,
    armed, onset, shape, incipient, on, magnitude, frequency, phase, rates, fault_limits,
    cfg, ps, sto, eso, gains, V, W, inv_s, inv_k, rho, k_nn, xbar, sig, omega, dgs, rds, out,
    model, use_nn, use_fault, kp, kv, ctrl_limits, q0, amplitude, omega_ref, y, sat_counts,
    refs, cw,
):  # fmt: skip
    """``n`` ticks of the loop from the plant state (q, qd), the measurement y (rad) and
    the observer state after ``ObserverPipeline.reset(y)``; ``noise`` (n x 3) holds the
    standard normal draws of the n measurements.  ``refs``: the reference per tick (n x 3 x
    joints: q_d, qd_d, qdd_d) when the controller follows a trajectory, or 0 x 3 x joints
    for the built-in cosine.  ``cw``: the controller's work arrays (:func:`controller_work`).
    Returns (q, qd, diverged)."""
    diverged = False
    est = _get(out, obs.O_X2), _get(out, obs.O_DELTA), _get(out, obs.O_FAULT)
    zero = (0.0, 0.0, 0.0)
    ctau, raw, csat, m, hw, v, cref, cy, cx2, cdh, cfh = cw
    nj = ctau.shape[0]
    for k in range(n):
        t = (k * tick_ns) * 1e-9  # ftc_common.timebase.seconds
        if refs.shape[0] > 0:
            ref = refs[k]
        else:
            ref = reference_into(cref, q0, amplitude, omega_ref, t)
        for i in range(nj):
            cy[i], cx2[i], cdh[i], cfh[i] = y[i], est[0][i], est[1][i], est[2][i]
        computed_torque(
            ctau, raw, csat, m, hw, v, model, use_nn, use_fault, kp, kv, ctrl_limits, ref, cy,
            cx2, cdh, cfh,
        )  # fmt: skip
        tau, sat = _get(ctau, 0), _get(csat, 0)  # 3-tuples for the plant, injector, record
        for i in range(nj):
            if csat[i]:
                sat_counts[i] += 1
        fault = zero
        if armed and has_started(t, onset):
            fault = fault_acceleration(
                shape, incipient, on, magnitude, frequency, phase, rates, t, onset, q, tau,
                fault_limits,
            )  # fmt: skip
        _put(rec, k, Q, q)
        _put(rec, k, QD, qd)
        _put(rec, k, Y, y)
        _put(rec, k, X1, _get(out, obs.O_X1))
        _put(rec, k, X2, est[0])
        _put(rec, k, DELTA_HAT, est[1])
        _put(rec, k, FAULT_HAT, est[2])
        _put(rec, k, Z_EQ, _get(out, obs.O_ZEQ))
        _put(rec, k, STATUS, _get(out, obs.O_STATUS))
        rec[k, LEARNING] = out[obs.O_LEARNING]
        _put(rec, k, TORQUE_FAULT_HAT, _get(out, obs.O_TORQUE))
        _put(rec, k, ACTUATOR_STATUS, _get(out, obs.O_ASTATUS))
        _put(rec, k, FAULT, fault)
        _put(rec, k, TAU, tau)
        _put(rec, k, SATURATED, (1.0 if sat[0] else 0.0, 1.0 if sat[1] else 0.0,
                                 1.0 if sat[2] else 0.0))  # fmt: skip
        _put(rec, k, Q_REF, ref[0])
        _put(rec, k, QD_REF, ref[1])
        _put(rec, k, QDD_REF, ref[2])
        _put(rec, k, DELTA, true_uncertainty(q, qd, scale))
        if not diverged:
            q, qd, _, _, diverged = plant_tick(
                q, qd, tau, fault, h, substeps, scale, plant_limits, max_speed
            )
        y = measurement(q, noise_std, noise[k], resolution)
        observer_step(
            cfg, ps, sto, eso, gains, V, W, inv_s, inv_k, rho, k_nn, xbar, sig, omega, dgs, rds,
            y, tau, ((k + 1) * tick_ns) * 1e-9, False, zero, out,
        )  # fmt: skip
        est = _get(out, obs.O_X2), _get(out, obs.O_DELTA), _get(out, obs.O_FAULT)
    return q, qd, diverged


def run(plant, injector, observer, controller, y0, n: int, tick_ns: int) -> np.ndarray:
    """Run :func:`run_loop` on the cores (``puma_sim.plant.PumaPlant``,
    ``fault_injector.injector.FaultInjector``, ``ftc_observers.pipeline.ObserverPipeline``
    after ``reset(y0)``, ``ftc_controller.law.FTCController``) and leave them in the state
    the per-tick loop would: the record (n x COLUMNS)."""
    from fault_injector.injector import ACTIVE, ARMED

    rec = np.empty((n, COLUMNS))
    noise = plant.noise_draws(n)
    armed = injector.state in (ARMED, ACTIVE)
    spec_args = (
        injector.spec.kernel_args() if armed else (0, False, (0.0,) * 3, *((0.0,) * 3,) * 4)
    )
    onset = float(injector.onset) if armed else 0.0
    traj = controller.trajectory
    refs = reference_table(controller, n, tick_ns)
    cw = controller_work(controller.n)
    counts = np.zeros(controller.n, dtype=np.int64)
    p = plant.params
    q, qd, diverged = run_loop(
        n, tick_ns, rec,
        plant.q, plant.qd, plant._h, plant._n, plant._scale, plant._limits, float(p.max_speed),
        plant.noise_std, noise, plant.resolution,
        armed, onset, *spec_args, injector.torque_limits,
        *observer.kernel_args(), observer.out,
        controller.model, controller._use_nn, controller._use_fault, controller._kp,
        controller._kv, controller._limits, traj._q0, traj._a, traj._w, tuple(map(float, y0)),
        counts, refs, cw,
    )  # fmt: skip
    # The cores' Python-side state, as the per-tick loop leaves it.
    plant.q, plant.qd, plant.diverged, plant.k = q, qd, diverged, plant.k + n
    if n:
        last = rec[-1]
        controller.saturation_counts = [c + int(x) for c, x in zip(controller.saturation_counts,
                                                                 counts, strict=True)]  # fmt: skip
        controller.reference = tuple(
            tuple(float(x) for x in last[off : off + 3]) for off in (Q_REF, QD_REF, QDD_REF)
        )
        controller.saturated = tuple(bool(x) for x in last[SATURATED : SATURATED + 3])
        if armed and has_started(((n - 1) * tick_ns) * 1e-9, onset):
            injector.state = ACTIVE
    return rec


def controller_work(joints: int) -> tuple:
    """The work arrays of :func:`ftc_controller.law.computed_torque` in :func:`run_loop`:
    (tau, raw, saturated, M, h, v, reference 3 x n, y, x2_hat, delta_hat, fault_hat)."""
    n = joints
    return (
        np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.bool_), np.empty((n, n)), np.empty(n),
        np.empty(n), np.empty((3, n)), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
    )  # fmt: skip


def reference_table(controller, n: int, tick_ns: int) -> np.ndarray:
    """The controller's reference at ticks 0..n-1 (n x 3 x joints: q_d, qd_d, qdd_d) when it
    follows a trajectory (``controller.source``, sampled as the node samples it, advancing
    it as the per-tick loop does), or an empty table for the built-in cosine, which
    :func:`run_loop` computes."""
    source = controller.source
    nj = controller.n
    if source.builtin and not source.schedule:
        return np.empty((0, 3, nj))
    refs = np.empty((n, 3, nj))
    for k in range(n):
        ref = controller.reference_at((k * tick_ns) * 1e-9)
        for r in range(3):
            refs[k, r] = ref[r]
    return refs


@njit(cache=True)
def observe_loop(
    cfg, ps, sto, eso, gains, V, W, inv_s, inv_k, rho, k_nn, xbar, sig, omega, dgs, rds, out,
    y, tau, t, fault_hat, x2_hat,
):  # fmt: skip
    """The observer alone over recorded series (open loop): from tick 1 on, y_k (rad), the
    torque tau_{k-1} (N*m) and t_k (s) as the observer node gets them; fills fault_hat and
    x2_hat (N x 3, row 0 left as it is)."""
    zero = (0.0, 0.0, 0.0)
    for k in range(1, t.shape[0]):
        observer_step(
            cfg, ps, sto, eso, gains, V, W, inv_s, inv_k, rho, k_nn, xbar, sig, omega, dgs, rds,
            (y[k, 0], y[k, 1], y[k, 2]), (tau[k - 1, 0], tau[k - 1, 1], tau[k - 1, 2]), t[k],
            False, zero, out,
        )  # fmt: skip
        _put(fault_hat, k, 0, _get(out, obs.O_FAULT))
        _put(x2_hat, k, 0, _get(out, obs.O_X2))


def observe(observer, y, tau, t):
    """:func:`observe_loop` for an ``ObserverPipeline`` reset at (y[0], t[0]): the fault and
    velocity estimates (N x 3, rad/s^2 and rad/s; row 0 zero)."""
    n = len(t)
    fh, x2 = np.zeros((n, 3)), np.zeros((n, 3))
    observe_loop(
        *observer.kernel_args(), observer.out, np.ascontiguousarray(y, dtype=float),
        np.ascontiguousarray(tau, dtype=float), np.ascontiguousarray(t, dtype=float), fh, x2,
    )  # fmt: skip
    return fh, x2


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
