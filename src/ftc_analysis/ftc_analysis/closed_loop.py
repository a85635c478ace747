"""The graph's loop compiled: plant, fault injector, observer and controller for N ticks.

:func:`run_loop` is the loop of :mod:`ftc_analysis.headless` (docs/graph_contract.md, "The
same loop without ROS") as one numba-compiled function.  It calls the very functions the
nodes call once per tick, on the cores' own state arrays:

* plant: :func:`puma_sim.plant.plant_tick` and :func:`puma_sim.plant.measurement`;
* fault injector: :func:`fault_injector.faults.fault_acceleration`;
* observer: :func:`ftc_observers.pipeline.observer_step` (NN, super-twisting or
  extended-state observer, diagnosis);
* controller: :func:`ftc_controller.trajectory.reference` and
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
from ftc_controller.trajectory import reference
from ftc_observers import pipeline as obs
from ftc_observers.pipeline import observer_step
from puma560_model.jit import refresh
from puma_sim.plant import measurement, plant_tick, plant_work, uncertainty_acceleration_into

#: Columns of the record, 3 each (joint 1..3) unless noted.
Q, QD, Y, X1, X2, DELTA_HAT, DELTA, FAULT_HAT, Z_EQ, FAULT, TAU = range(0, 33, 3)
SATURATED, Q_REF, QD_REF, QDD_REF, STATUS = range(33, 48, 3)
LEARNING = 48  # one column
#: The actuator view: torque-space fault estimate (N*m; both methods) and the robust
#: method's per-actuator flags.
TORQUE_FAULT_HAT, ACTUATOR_STATUS = 49, 52
COLUMNS = 55
_PLANT_ROWS = plant_work(1)[0].shape[0]


@njit(cache=True)
def _put(rec, k, off, v):
    rec[k, off], rec[k, off + 1], rec[k, off + 2] = v[0], v[1], v[2]


@njit(cache=True)
def _get(a, off):
    return a[off], a[off + 1], a[off + 2]


@njit(cache=True)
def _copy_into(dst, src):
    """``src`` (a tuple or array of len(dst)) into the array ``dst``; returns ``dst``."""
    for i in range(dst.shape[0]):
        dst[i] = src[i]
    return dst


@njit(cache=True)
def true_uncertainty(out, model, q, qd, scale, work, mwork):
    """Delta(q, qd) = -M(q)^-1 Delta'(q, qd) of eq. 3 (rad/s^2), the plant's (its ``model``,
    :func:`puma_sim.plant.uncertainty_acceleration_into`), into ``out``: evaluation only."""
    return uncertainty_acceleration_into(out, model, q, qd, scale, work, mwork)


@njit(cache=True)
def run_loop(
    n, tick_ns, rec,
    model, q, qd, h, substeps, scale, plant_limits, max_speed, noise_std, noise, resolution,
    armed, onset, shape, incipient, on, magnitude, frequency, phase, rates, fault_limits,
    fault_model,
    cfg, ps, sto, eso, gains, V, W, inv_s, inv_k, rho, k_nn, xbar, sig, omega, dgs, rds,
    obs_model, obs_mw, obs_work, out,
    use_nn, use_fault, kp, kv, ctrl_limits, q0, amplitude, omega_ref, y, sat_counts, refs,
):  # fmt: skip
    """``n`` ticks of the loop from the plant state (q, qd: arrays, advanced in place), the
    measurement y (rad) and the observer state after ``ObserverPipeline.reset(y)``;
    ``model`` is the plant's (``arm_model.dynamics``), ``noise`` (n x joints) holds the
    standard normal draws of the n measurements.  ``refs``: the reference per tick (n x 9:
    q_d, qd_d, qdd_d) when the controller follows a trajectory, or 0 x 9 for the built-in
    cosine.  Returns (q, qd, diverged)."""
    diverged = False
    # The fault injector's arrays: its fault, q and tau, and work for M(q)^-1.
    fj = fault_limits.shape[0]
    fault = np.zeros(fj)
    fq, ftau, frhs = np.empty(fj), np.empty(fj), np.empty(fj)
    fmass, ffactor = np.empty((fj, fj)), np.empty((fj, fj))
    nj = omega.shape[0]  # the observer's joint count
    o_x1, o_x2, o_delta = obs.at(obs.O_X1, nj), obs.at(obs.O_X2, nj), obs.at(obs.O_DELTA, nj)
    o_fault, o_zeq, o_status = (
        obs.at(obs.O_FAULT, nj),
        obs.at(obs.O_ZEQ, nj),
        obs.at(obs.O_STATUS, nj),
    )
    o_learning, o_torque = obs.at(obs.O_LEARNING, nj), obs.at(obs.O_TORQUE, nj)
    o_astatus = obs.at(obs.O_ASTATUS, nj)
    y_obs, u_obs, v_obs = np.empty(nj), np.empty(nj), np.zeros(nj)  # the observer's inputs
    est = _get(out, o_x2), _get(out, o_delta), _get(out, o_fault)
    zero = (0.0, 0.0, 0.0)
    joints = q.shape[0]
    work, mwork = np.zeros((_PLANT_ROWS, joints)), np.zeros((2, joints, joints))
    applied, clipped = np.empty(joints), np.empty(joints, dtype=np.bool_)
    y_now, delta = np.empty(joints), np.empty(joints)
    for k in range(n):
        t = (k * tick_ns) * 1e-9  # ftc_common.timebase.seconds
        if refs.shape[0] > 0:
            ref = _get(refs[k], 0), _get(refs[k], 3), _get(refs[k], 6)
        else:
            ref = reference(q0, amplitude, omega_ref, t)
        tau, _, sat = computed_torque(
            use_nn, use_fault, kp, kv, ctrl_limits, ref, y, est[0], est[1], est[2]
        )
        for i in range(3):
            if sat[i]:
                sat_counts[i] += 1
        if armed and has_started(t, onset):
            for i in range(fj):
                fq[i], ftau[i] = q[i], tau[i]
            fault_acceleration(
                fault, fault_model, shape, incipient, on, magnitude, frequency, phase, rates,
                t, onset, fq, ftau, fault_limits, fmass, ffactor, frhs,
            )  # fmt: skip
        else:
            for i in range(fj):
                fault[i] = 0.0
        _put(rec, k, Q, q)
        _put(rec, k, QD, qd)
        _put(rec, k, Y, y)
        _put(rec, k, X1, _get(out, o_x1))
        _put(rec, k, X2, est[0])
        _put(rec, k, DELTA_HAT, est[1])
        _put(rec, k, FAULT_HAT, est[2])
        _put(rec, k, Z_EQ, _get(out, o_zeq))
        _put(rec, k, STATUS, _get(out, o_status))
        rec[k, LEARNING] = out[o_learning]
        _put(rec, k, TORQUE_FAULT_HAT, _get(out, o_torque))
        _put(rec, k, ACTUATOR_STATUS, _get(out, o_astatus))
        _put(rec, k, FAULT, fault)
        _put(rec, k, TAU, tau)
        _put(rec, k, SATURATED, (1.0 if sat[0] else 0.0, 1.0 if sat[1] else 0.0,
                                 1.0 if sat[2] else 0.0))  # fmt: skip
        _put(rec, k, Q_REF, ref[0])
        _put(rec, k, QD_REF, ref[1])
        _put(rec, k, QDD_REF, ref[2])
        _put(rec, k, DELTA, true_uncertainty(delta, model, q, qd, scale, work, mwork))
        if not diverged:
            diverged = plant_tick(
                model, q, qd, tau, fault, h, substeps, scale, plant_limits, max_speed, applied,
                clipped, work, mwork,
            )  # fmt: skip
        y = _get(measurement(y_now, q, noise_std, noise[k], resolution), 0)
        observer_step(
            cfg, ps, sto, eso, gains, V, W, inv_s, inv_k, rho, k_nn, xbar, sig, omega, dgs, rds,
            obs_model, obs_mw, obs_work, _copy_into(y_obs, y), _copy_into(u_obs, tau),
            ((k + 1) * tick_ns) * 1e-9, False, v_obs, out,
        )  # fmt: skip
        est = _get(out, o_x2), _get(out, o_delta), _get(out, o_fault)
    return q, qd, diverged


def run(plant, injector, observer, controller, y0, n: int, tick_ns: int) -> np.ndarray:
    """Run :func:`run_loop` on the cores (``puma_sim.plant.PumaPlant``,
    ``fault_injector.injector.FaultInjector``, ``ftc_observers.pipeline.ObserverPipeline``
    after ``reset(y0)``, ``ftc_controller.law.FTCController``) and leave them in the state
    the per-tick loop would: the record (n x COLUMNS)."""
    from fault_injector.faults import idle_kernel_args
    from fault_injector.injector import ACTIVE, ARMED

    rec = np.empty((n, COLUMNS))
    noise = plant.noise_draws(n)
    armed = injector.state in (ARMED, ACTIVE)
    spec_args = injector.spec.kernel_args() if armed else idle_kernel_args(injector.n)
    onset = float(injector.onset) if armed else 0.0
    traj = controller.trajectory
    refs = reference_table(controller, n, tick_ns)
    counts = np.zeros(3, dtype=np.int64)
    p = plant.params
    q, qd, diverged = run_loop(
        n, tick_ns, rec,
        plant.model, plant._q.copy(), plant._qd.copy(), plant._h, plant._n, plant._scale,
        plant._limits, float(p.max_speed), plant.noise_std, noise, plant._res,
        armed, onset, *spec_args, injector.torque_limits, injector.model,
        *observer.kernel_args(), observer.out,
        controller._use_nn, controller._use_fault, controller._kp, controller._kv,
        controller._limits, traj._q0, traj._a, traj._w, tuple(map(float, y0)), counts, refs,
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


def reference_table(controller, n: int, tick_ns: int) -> np.ndarray:
    """The controller's reference at ticks 0..n-1 (n x 9) when it follows a trajectory
    (``controller.source``, sampled as the node samples it, advancing it as the per-tick
    loop does), or an empty table for the built-in cosine, which :func:`run_loop` computes."""
    source = controller.source
    if source.builtin and not source.schedule:
        return np.empty((0, 9))
    refs = np.empty((n, 9))
    for k in range(n):
        ref = controller.reference_at((k * tick_ns) * 1e-9)
        for i in range(3):
            refs[k, i], refs[k, 3 + i], refs[k, 6 + i] = ref[0][i], ref[1][i], ref[2][i]
    return refs


@njit(cache=True)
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
