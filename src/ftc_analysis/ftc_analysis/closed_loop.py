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
(``test/analysis/test_closed_loop.py``, ``analyze --compare-headless``).  What the loop does not
model is what the headless run has no use for: fault injection or clearing mid-run through
the service, the controller's safe hold and resume blend, lockstep waits.

Each tick k writes one row of ``rec`` (N x :func:`columns`), laid out as :data:`RECORD`
declares it, in the units of :class:`ftc_analysis.headless.Series`; every array is of the
arm's n joints (``puma_sim.robot``; the paper's PUMA 560 joints 1-3 by default).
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
from ftc_observers.state import PER_JOINT, Layout, at
from puma560_model.jit import refresh
from puma_sim.plant import measurement, plant_tick, plant_work, uncertainty_acceleration_into

#: One row of the record: the quantities of :class:`ftc_analysis.headless.Series` of one
#: tick, n values each (one per joint) but ``learning``; offsets as (a, b) pairs, a n + b
#: for n joints (``ftc_observers.state.at``).
RECORD = Layout(
    *((name, PER_JOINT) for name in (
        "q", "qd", "y", "x1_hat", "x2_hat", "delta_hat", "delta", "fault_hat", "z_eq", "fault",
        "tau", "saturated", "q_ref", "qd_ref", "qdd_ref", "status", "torque_fault_hat",
        "actuator_status",
    )),
    ("learning", 1),
)  # fmt: skip
Q, QD, Y, X1, X2, DELTA_HAT, DELTA, FAULT_HAT, Z_EQ, FAULT, TAU = RECORD.offsets(
    "q", "qd", "y", "x1_hat", "x2_hat", "delta_hat", "delta", "fault_hat", "z_eq", "fault", "tau"
)
SATURATED, Q_REF, QD_REF, QDD_REF, STATUS = RECORD.offsets(
    "saturated", "q_ref", "qd_ref", "qdd_ref", "status"
)
#: The actuator view: torque-space fault estimate (N*m; both methods) and the robust
#: method's per-actuator flags; ``learning``: 1 while the NN learns.
TORQUE_FAULT_HAT, ACTUATOR_STATUS, LEARNING = RECORD.offsets(
    "torque_fault_hat", "actuator_status", "learning"
)


def columns(n: int) -> int:
    """The record's row length for an arm of n joints."""
    return RECORD.size_for(n)


def column(rec, off, n: int) -> np.ndarray:
    """The n columns of the quantity at ``off`` (an offset pair of :data:`RECORD`), as a
    contiguous N x n array."""
    o = at(off, n)
    return np.ascontiguousarray(rec[:, o : o + n])


@njit(cache=True, error_model="numpy")
def _put(rec, k, o, v):
    for i in range(v.shape[0]):
        rec[k, o + i] = v[i]


@njit(cache=True, error_model="numpy")
def true_uncertainty(out, model, q, qd, scale, work, mwork):
    """Delta(q, qd) = -M(q)^-1 Delta'(q, qd) of eq. 3 (rad/s^2), the plant's (its ``model``,
    :func:`puma_sim.plant.uncertainty_acceleration_into`), into ``out``: evaluation only."""
    return uncertainty_acceleration_into(out, model, q, qd, scale, work, mwork)


@njit(cache=True, error_model="numpy")
def run_loop(
    n, tick_ns, rec,
    model, q, qd, h, substeps, scale, plant_limits, max_speed, noise_std, noise, resolution,
    pwork, pmwork, friction,
    armed, onset, shape, incipient, on, magnitude, frequency, phase, rates, fault_limits,
    fault_model,
    cfg, ps, sto, eso, gains, V, W, inv_s, inv_k, rho, k_nn, xbar, sig, omega, dgs, rds,
    obs_model, obs_mw, obs_work, out,
    ctrl_model, use_nn, use_fault, kp, kv, ctrl_limits, q0, amplitude, omega_ref, y, sat_counts,
    refs, truth,
):  # fmt: skip
    """``n`` ticks of the loop from the plant state (q, qd: arrays of the arm's joints,
    advanced in place), the measurement ``y`` (rad; overwritten by each tick's) and the
    observer state after ``ObserverPipeline.reset(y)``.  ``model``, ``fault_model``,
    ``obs_model``, ``ctrl_model``: each core's ``arm_model.dynamics`` model (one robot);
    ``noise`` (n x joints) holds the standard normal draws of the n measurements, ``pwork``
    and ``pmwork`` are the plant's work arrays (``puma_sim.plant.plant_work``), ``friction``
    its model error's friction (3 x joints, or None: the nominal plant); ``refs``:
    the reference per tick (n x 3 x joints: q_d, qd_d, qdd_d) when the controller follows a
    trajectory, or 0 x 3 x joints for the built-in cosine; ``truth``: record the plant's true
    uncertainty (``delta``, evaluation only: an M(q) solve per tick), else NaN there.
    Returns (q, qd, diverged)."""
    nj = q.shape[0]
    diverged = False
    zero = np.zeros(nj)
    # Each core's work arrays, allocated once.
    applied, clipped, delta = np.empty(nj), np.empty(nj, dtype=np.bool_), np.empty(nj)
    fault, frhs = np.zeros(nj), np.empty(nj)
    fmass, ffactor = np.empty((nj, nj)), np.empty((nj, nj))
    tau, raw, sat = np.zeros(nj), np.zeros(nj), np.zeros(nj, dtype=np.bool_)
    cm, ch, cv, cref = np.empty((nj, nj)), np.empty(nj), np.empty(nj), np.empty((3, nj))
    o_x1, o_x2, o_delta = at(obs.O_X1, nj), at(obs.O_X2, nj), at(obs.O_DELTA, nj)
    o_fault, o_zeq, o_status = at(obs.O_FAULT, nj), at(obs.O_ZEQ, nj), at(obs.O_STATUS, nj)
    o_learning, o_torque = at(obs.O_LEARNING, nj), at(obs.O_TORQUE, nj)
    o_astatus = at(obs.O_ASTATUS, nj)
    r_q, r_qd, r_y, r_x1, r_x2 = at(Q, nj), at(QD, nj), at(Y, nj), at(X1, nj), at(X2, nj)
    r_dh, r_delta, r_fh, r_zeq = at(DELTA_HAT, nj), at(DELTA, nj), at(FAULT_HAT, nj), at(Z_EQ, nj)
    r_fault, r_tau, r_sat = at(FAULT, nj), at(TAU, nj), at(SATURATED, nj)
    r_refs = (at(Q_REF, nj), at(QD_REF, nj), at(QDD_REF, nj))
    r_status, r_learning = at(STATUS, nj), at(LEARNING, nj)
    r_torque, r_astatus = at(TORQUE_FAULT_HAT, nj), at(ACTUATOR_STATUS, nj)
    for k in range(n):
        t = (k * tick_ns) * 1e-9  # ftc_common.timebase.seconds
        if refs.shape[0] > 0:
            ref = refs[k]
        else:
            ref = reference_into(cref, q0, amplitude, omega_ref, t)
        x2_hat = out[o_x2 : o_x2 + nj]
        delta_hat = out[o_delta : o_delta + nj]
        fault_hat = out[o_fault : o_fault + nj]
        computed_torque(
            tau, raw, sat, cm, ch, cv, ctrl_model, use_nn, use_fault, kp, kv, ctrl_limits, ref,
            y, x2_hat, delta_hat, fault_hat,
        )  # fmt: skip
        for i in range(nj):
            if sat[i]:
                sat_counts[i] += 1
        if armed and has_started(t, onset):
            fault_acceleration(
                fault, fault_model, shape, incipient, on, magnitude, frequency, phase, rates,
                t, onset, q, tau, fault_limits, fmass, ffactor, frhs,
            )  # fmt: skip
        else:
            fault[:] = 0.0
        _put(rec, k, r_q, q)
        _put(rec, k, r_qd, qd)
        _put(rec, k, r_y, y)
        _put(rec, k, r_x1, out[o_x1 : o_x1 + nj])
        _put(rec, k, r_x2, x2_hat)
        _put(rec, k, r_dh, delta_hat)
        _put(rec, k, r_fh, fault_hat)
        _put(rec, k, r_zeq, out[o_zeq : o_zeq + nj])
        _put(rec, k, r_status, out[o_status : o_status + nj])
        rec[k, r_learning] = out[o_learning]
        _put(rec, k, r_torque, out[o_torque : o_torque + nj])
        _put(rec, k, r_astatus, out[o_astatus : o_astatus + nj])
        _put(rec, k, r_fault, fault)
        _put(rec, k, r_tau, tau)
        for i in range(nj):
            rec[k, r_sat + i] = 1.0 if sat[i] else 0.0
        for r in range(3):  # q_d, qd_d, qdd_d
            _put(rec, k, r_refs[r], ref[r])
        if truth:
            _put(rec, k, r_delta, true_uncertainty(delta, model, q, qd, scale, pwork, pmwork))
        else:
            for i in range(nj):
                rec[k, r_delta + i] = np.nan
        if not diverged:
            diverged = plant_tick(
                model, q, qd, tau, fault, h, substeps, scale, plant_limits, max_speed, applied,
                clipped, pwork, pmwork, friction,
            )  # fmt: skip
        measurement(y, q, noise_std, noise[k], resolution)
        observer_step(
            cfg, ps, sto, eso, gains, V, W, inv_s, inv_k, rho, k_nn, xbar, sig, omega, dgs, rds,
            obs_model, obs_mw, obs_work, y, tau, ((k + 1) * tick_ns) * 1e-9, False, zero, out,
        )  # fmt: skip
    return q, qd, diverged


def run(
    plant, injector, observer, controller, y0, n: int, tick_ns: int, truth: bool = True
) -> np.ndarray:
    """Run :func:`run_loop` on the cores (``puma_sim.plant.PumaPlant``,
    ``fault_injector.injector.FaultInjector``, ``ftc_observers.pipeline.ObserverPipeline``
    after ``reset(y0)``, ``ftc_controller.law.FTCController``) and leave them in the state
    the per-tick loop would: the record (n x :func:`columns`; its ``delta`` NaN unless
    ``truth``)."""
    from fault_injector.faults import idle_kernel_args
    from fault_injector.injector import ACTIVE, ARMED

    nj = controller.n
    rec = np.empty((n, columns(nj)))
    noise = plant.noise_draws(n)
    armed = injector.state in (ARMED, ACTIVE)
    spec_args = injector.spec.kernel_args() if armed else idle_kernel_args(injector.n)
    onset = float(injector.onset) if armed else 0.0
    traj = controller.trajectory
    refs = reference_table(controller, n, tick_ns)
    counts = np.zeros(nj, dtype=np.int64)
    p = plant.params
    q, qd, diverged = run_loop(
        n, tick_ns, rec,
        plant.model, plant._q.copy(), plant._qd.copy(), plant._h, plant._n, plant._scale,
        plant._limits, float(p.max_speed), plant.noise_std, noise, plant._res, *plant_work(nj),
        plant.friction, armed, onset, *spec_args, injector.torque_limits, injector.model,
        *observer.kernel_args(), observer.out,
        controller.model, controller._use_nn, controller._use_fault, controller._kp,
        controller._kv, controller._limits, traj._q0, traj._a, traj._w,
        np.array(y0, dtype=float), counts, refs, truth,
    )  # fmt: skip
    # The cores' Python-side state, as the per-tick loop leaves it.
    plant.q, plant.qd, plant.diverged, plant.k = q, qd, diverged, plant.k + n
    if n:
        last = rec[-1]
        controller.saturation_counts = [c + int(x) for c, x in zip(controller.saturation_counts,
                                                                 counts, strict=True)]  # fmt: skip
        controller.reference = tuple(
            tuple(last[at(off, nj) : at(off, nj) + nj].tolist())
            for off in (Q_REF, QD_REF, QDD_REF)
        )
        o = at(SATURATED, nj)
        controller.saturated = tuple(bool(x) for x in last[o : o + nj])
        if armed and has_started(((n - 1) * tick_ns) * 1e-9, onset):
            injector.state = ACTIVE
    return rec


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


@njit(cache=True, error_model="numpy")
def observe_loop(
    cfg, ps, sto, eso, gains, V, W, inv_s, inv_k, rho, k_nn, xbar, sig, omega, dgs, rds,
    obs_model, obs_mw, obs_work, out, y, tau, t, fault_hat, x2_hat,
):  # fmt: skip
    """The observer alone over recorded series (open loop): from tick 1 on, y_k (rad), the
    torque tau_{k-1} (N*m) and t_k (s) as the observer node gets them; fills fault_hat and
    x2_hat (N x n, row 0 left as it is)."""
    nj = y.shape[1]
    o_fault, o_x2 = obs.at(obs.O_FAULT, nj), obs.at(obs.O_X2, nj)
    v_obs = np.zeros(nj)
    for k in range(1, t.shape[0]):
        observer_step(
            cfg, ps, sto, eso, gains, V, W, inv_s, inv_k, rho, k_nn, xbar, sig, omega, dgs, rds,
            obs_model, obs_mw, obs_work, y[k], tau[k - 1], t[k], False, v_obs, out,
        )  # fmt: skip
        for i in range(nj):
            fault_hat[k, i] = out[o_fault + i]
            x2_hat[k, i] = out[o_x2 + i]


def observe(observer, y, tau, t):
    """:func:`observe_loop` for an ``ObserverPipeline`` reset at (y[0], t[0]): the fault and
    velocity estimates (N x n, rad/s^2 and rad/s; row 0 zero)."""
    n = len(t)
    fh, x2 = np.zeros((n, observer.n)), np.zeros((n, observer.n))
    observe_loop(
        *observer.kernel_args(), observer.out, np.ascontiguousarray(y, dtype=float),
        np.ascontiguousarray(tau, dtype=float), np.ascontiguousarray(t, dtype=float), fh, x2,
    )  # fmt: skip
    return fh, x2


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
