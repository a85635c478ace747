#!/usr/bin/env python3
"""Cost per 1 ms tick of each numerical core, and wall time of the headless paper scenario.

What is measured (all in one process, no ROS):

* per-tick cores, each timed on the inputs of the paper scenario itself: the script first
  runs the headless scenario once (``ftc_analysis.headless.run``) and replays its recorded
  inputs, so the plant integrates the real trajectory, the observer sees the real
  measurements and torques, the NN is in the phase being measured, and the fault is active
  where it should be:

  - ``plant.step``: PumaPlant.step(tau_k, fault_k) (RK4, 10 internal steps per tick);
  - ``observer.update``: ObserverPipeline.update(y_k, tau_{k-1}, t_k) for the default
    ``method: robust`` (pretrained NN, extended-state observer, both tests) and for the
    paper's method with the implicit and the explicit super-twisting scheme, with the NN
    learning (t in 1-3 s) and frozen (t in 7-9 s, diagnosis calibrating; 12-14 s, diagnosis
    armed, fault present);
  - ``controller.torque``: FTCController.torque(t_k, y_k, (x2_hat, delta_hat, fault_hat))
    per mode;
  - ``injector.acceleration``: FaultInjector.acceleration(t_k, q_k, qd_k, tau_k) with the
    paper fault armed (before onset) and active (after);
  - for scale, the node side of one message: ``validation.joint_vector`` of a JointState
    (``--no-ros`` skips it).

  Timing is timeit-style: a window of ``--ticks`` consecutive ticks is run ``--repeats``
  times from the same saved state (a deep copy), the per-tick cost of a repeat is its
  time / ticks, and the median (with min and max) over repeats is reported, in µs.

* the plant's RK4 internal step (``--no-step-study`` skips it): cost per tick and error
  against the default 1e-4 s, one tick from every recorded state and over the whole 20 s
  closed loop, for 1e-4, 2e-4, 5e-4 and 1e-3 s (the plant is the dearest core);

* the wall time of the whole headless 20 s scenario (``headless.run_mode``: the compiled
  loop of ``ftc_analysis.closed_loop``) per mode, ``--scenario-repeats`` times, interleaved;
  the loop time (``Series.wall_time``) and the total with building the Series; the
  real-time factor is 20 s / loop time.

Why: a 1 kHz lockstep graph gives each node well under a millisecond per tick, most of it
taken by the transport (bench/transport_floor.py); the cores must fit in what is left.

    python bench/core_costs.py
    python bench/core_costs.py --repeats 5 --ticks 1000 --scenario-repeats 1
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ftc_analysis import headless  # noqa: E402
from ftc_common.timebase import seconds, tick_ns  # noqa: E402
from ftc_controller import law  # noqa: E402
from ftc_observers import pipeline as obs  # noqa: E402

from benchinfo import machine_info, median, write_results  # noqa: E402

MODES = law.MODES


def as_tuples(a):
    """N x 3 numpy array -> list of 3-tuples of Python floats (what the nodes pass)."""
    return [tuple(float(x) for x in row) for row in a]


def time_window(make_state, body, ticks: int, repeats: int) -> dict:
    """Per-tick µs of ``body(state, k)`` over ``ticks`` ticks, ``repeats`` times, fresh state."""
    per_tick = []
    for _ in range(repeats):
        state = make_state()
        clock = time.perf_counter
        t0 = clock()
        for k in range(ticks):
            body(state, k)
        per_tick.append((clock() - t0) / ticks * 1e6)
    return {
        "median_us": median(per_tick),
        "min_us": min(per_tick),
        "max_us": max(per_tick),
        "repeats_us": per_tick,
    }


class Recording:
    """Inputs of every tick of one headless run, as the cores take them."""

    def __init__(self, sc: headless.Scenario, duration: float):
        s = headless.run(sc, duration)
        self.dt_ns = tick_ns(sc.plant["rate"])
        self.n = len(s.t)
        self.t = [seconds(k * self.dt_ns) for k in range(self.n + 1)]
        self.q, self.qd, self.y = as_tuples(s.q), as_tuples(s.qd), as_tuples(s.y)
        self.tau, self.fault = as_tuples(s.tau), as_tuples(s.fault)
        self.est = list(
            zip(as_tuples(s.x2_hat), as_tuples(s.delta_hat), as_tuples(s.fault_hat), strict=False)
        )
        self.wall = s.wall_time

    def index(self, t: float) -> int:
        return int(round(t * 1e9 / self.dt_ns))


def bench_plant(sc, rec, start, ticks, repeats):
    plant, _, _, _ = headless.build(sc)
    k0 = rec.index(start)

    def make():
        p = copy.deepcopy(plant)
        p.q, p.qd, p.k = rec.q[k0], rec.qd[k0], k0
        return p

    def body(p, i):
        p.step(rec.tau[k0 + i], rec.fault[k0 + i])

    r = time_window(make, body, ticks, repeats)
    p = make()
    for i in range(ticks):
        body(p, i)
    assert not p.diverged, "plant diverged in the timed window: the figure would be wrong"
    return r


#: The observer variants timed: name -> ftc_observers overrides.
OBSERVERS = {
    "robust": {"method": "robust"},
    "paper_implicit": {"method": "paper", "scheme": "implicit"},
    "paper_explicit": {"method": "paper", "scheme": "explicit"},
}


def observer_at(sc, rec, variant: str, k0: int):
    """An ObserverPipeline of ``variant`` (:data:`OBSERVERS`) replayed over the recording up
    to tick k0."""
    values = dict(sc.observer, **OBSERVERS[variant])
    pipe = obs.ObserverPipeline(obs.params_from_values(values))
    pipe.reset(rec.y[0])
    for k in range(k0):
        pipe.update(rec.y[k + 1], rec.tau[k], rec.t[k + 1])
    return pipe


def bench_observer(sc, rec, scheme, start, ticks, repeats):
    k0 = rec.index(start)
    snap = observer_at(sc, rec, scheme, k0)
    learning = snap.learning

    def body(p, i):
        k = k0 + i
        p.update(rec.y[k + 1], rec.tau[k], rec.t[k + 1])

    r = time_window(lambda: copy.deepcopy(snap), body, ticks, repeats)
    r.update(learning=learning, diagnosis_phase=snap.diag.phase)
    return r


def bench_controller(sc, rec, mode, start, ticks, repeats):
    values = dict(sc.controller, mode=mode)
    ctrl = law.FTCController(law.params_from_values(values))
    k0 = rec.index(start)

    def body(c, i):
        k = k0 + i
        c.torque(rec.t[k], rec.y[k], rec.est[k])

    return time_window(lambda: copy.deepcopy(ctrl), body, ticks, repeats)


def bench_injector(sc, rec, start, ticks, repeats):
    _, inj, _, _ = headless.build(sc)
    k0 = rec.index(start)

    def body(j, i):
        k = k0 + i
        j.acceleration(rec.t[k], rec.q[k], rec.qd[k], rec.tau[k])

    r = time_window(lambda: copy.deepcopy(inj), body, ticks, repeats)
    j = copy.deepcopy(inj)
    body(j, 0)
    r["state"] = j.state
    return r


def bench_joint_vector(rec, ticks, repeats):
    from sensor_msgs.msg import JointState

    from ftc_ros.validation import joint_vector
    from puma560_model.akb_model import JOINT_NAMES

    msgs = [JointState(name=list(JOINT_NAMES), position=list(rec.y[k])) for k in range(ticks)]
    return time_window(
        lambda: None, lambda _, i: joint_vector(msgs[i], "position"), ticks, repeats
    )


def bench_scenario(repeats: int) -> dict:
    out = {m: {"loop_s": [], "total_s": []} for m in MODES}
    for _ in range(repeats):
        for mode in MODES:
            t0 = time.perf_counter()
            s = headless.run_mode(mode)
            out[mode]["total_s"].append(time.perf_counter() - t0)
            out[mode]["loop_s"].append(s.wall_time)
            out[mode]["ticks"] = s.info["ticks"]
            out[mode]["sim_s"] = s.info["ticks"] * float(s.t[1] - s.t[0])
    for r in out.values():
        r["loop_median_s"] = median(r["loop_s"])
        r["total_median_s"] = median(r["total_s"])
        r["per_tick_us"] = r["loop_median_s"] / r["ticks"] * 1e6
        r["real_time_factor"] = r["sim_s"] / r["loop_median_s"]
    return out


def bench_internal_step(steps, rec, ticks, repeats) -> dict:
    """Plant cost and accuracy per RK4 internal step: the plant is the dearest core.

    Accuracy, two ways, against the finest step in ``steps``: the largest one-tick error
    (every recorded tick of the scenario: same state, same tau and fault, one step) and
    the closed-loop difference of the whole 20 s ftc scenario (max over the run and the joints
    of |q with this step - q with the finest step|, and the same for tau).
    """
    from puma_sim.plant import PumaPlant, params_from_values

    sc = headless.Scenario.load()
    ref_step = min(steps)
    out = {}

    def one_tick(step):
        p = PumaPlant(params_from_values(dict(sc.plant, internal_step=step)))
        res = []
        for k in range(rec.n):
            p.q, p.qd, p.diverged = rec.q[k], rec.qd[k], False
            p.step(rec.tau[k], rec.fault[k])
            res.append(p.q + p.qd)
        return p, res

    ref = one_tick(ref_step)[1]
    closed = {}
    for step in steps:
        sc_step = headless.Scenario.load(overrides={"puma_sim": {"internal_step": step}})
        run = headless.run(sc_step)
        closed[step] = (run.q, run.tau)
    for step in steps:
        p, res = one_tick(step)
        k0 = rec.index(1.0)
        cost = time_window(
            lambda: _at(copy.deepcopy(p), rec, k0),
            lambda pl, i: pl.step(rec.tau[k0 + i], rec.fault[k0 + i]),
            ticks,
            repeats,
        )
        err_q = max(abs(a[i] - b[i]) for a, b in zip(res, ref, strict=False) for i in range(3))
        err_qd = max(abs(a[i] - b[i]) for a, b in zip(res, ref, strict=False) for i in range(3, 6))
        loop = float(abs(closed[step][0] - closed[ref_step][0]).max())
        loop_tau = float(abs(closed[step][1] - closed[ref_step][1]).max())
        out[f"{step:g}"] = {
            "substeps": int(round(1e-3 / step)),
            "cost_us": cost["median_us"],
            "one_tick_max_err_q_rad": err_q,
            "one_tick_max_err_qd_rad_s": err_qd,
            "closed_loop_20s_max_dq_rad": loop,
            "closed_loop_20s_max_dtau_Nm": loop_tau,
        }
    return out


def _at(p, rec, k0):
    p.q, p.qd, p.k, p.diverged = rec.q[k0], rec.qd[k0], k0, False
    return p


def repo_relative(path) -> str:
    """``path`` relative to the repository when it is inside it (a results file names no
    directory of this machine), else as it is."""
    root = Path(__file__).resolve().parents[1]
    try:
        return str(Path(path).resolve().relative_to(root))
    except ValueError:
        return str(path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--ticks", type=int, default=2000, help="ticks per timed window (default %(default)s)"
    )
    ap.add_argument(
        "--repeats", type=int, default=7, help="timed windows per core (default %(default)s)"
    )
    ap.add_argument("--rounds", type=int, dest="repeats", help="alias of --repeats")
    ap.add_argument(
        "--scenario-repeats",
        type=int,
        default=3,
        help="headless 20 s runs per mode, interleaved; 0 skips them (default %(default)s)",
    )
    ap.add_argument("--no-ros", action="store_true", help="skip the message-conversion figure")
    ap.add_argument(
        "--no-step-study",
        action="store_true",
        help="skip the plant internal-step cost/accuracy study",
    )
    ap.add_argument("--out", type=Path, help="JSON output (default bench/results/core_costs.json)")
    args = ap.parse_args(argv)
    machine = machine_info()

    sc = headless.Scenario.load()
    w = args.ticks * 1e-3  # window length, s of simulation time at 1 kHz
    print(
        f"core costs: paper scenario {sc.path}, window {args.ticks} ticks, "
        f"{args.repeats} repeats, median per tick in us",
        flush=True,
    )
    rec = Recording(sc, 14.0 + w + 0.01)
    cases = [
        (
            "plant.step (RK4, 10 substeps)",
            "plant",
            lambda: bench_plant(sc, rec, 1.0, args.ticks, args.repeats),
        ),
    ]
    for scheme in OBSERVERS:
        for label, start in (
            ("NN learning, t=1s", 1.0),
            ("NN frozen, t=7s", 7.0),
            ("NN frozen + fault, t=12s", 12.0),
        ):
            if scheme == "robust":  # pretrained: frozen from the start, armed from 0.5 s
                label = {1.0: "t=1s", 7.0: "t=7s", 12.0: "fault, t=12s"}[start]
            cases.append(
                (
                    f"observer.update {scheme.replace('_', ' ')}, {label}",
                    f"observer_{scheme}_{start:g}s",
                    lambda s=scheme, t=start: bench_observer(
                        sc, rec, s, t, args.ticks, args.repeats
                    ),
                )
            )
    for mode in MODES:
        cases.append(
            (
                f"controller.torque {mode}",
                f"controller_{mode}",
                lambda m=mode: bench_controller(sc, rec, m, 12.0, args.ticks, args.repeats),
            )
        )
    cases.append(
        (
            "injector.acceleration, armed (t=1s)",
            "injector_armed",
            lambda: bench_injector(sc, rec, 1.0, args.ticks, args.repeats),
        )
    )
    cases.append(
        (
            "injector.acceleration, active (t=12s)",
            "injector_active",
            lambda: bench_injector(sc, rec, 12.0, args.ticks, args.repeats),
        )
    )
    if not args.no_ros:
        cases.append(
            (
                "validation.joint_vector (node side, 1 msg)",
                "ros_io_joint_vector",
                lambda: bench_joint_vector(rec, args.ticks, args.repeats),
            )
        )

    cores = {}
    print(f"{'core (us per tick)':<52} {'median':>8} {'min':>8} {'max':>8}")
    for label, key, fn in cases:
        r = fn()
        r["label"] = label
        cores[key] = r
        print(
            f"{label:<52} {r['median_us']:>8.1f} {r['min_us']:>8.1f} {r['max_us']:>8.1f}",
            flush=True,
        )
    tick = (
        cores["plant"]["median_us"]
        + cores["observer_robust_12s"]["median_us"]
        + cores["controller_ftc"]["median_us"]
        + cores["injector_active"]["median_us"]
    )
    print(f"{'sum, one ftc tick (plant+observer+controller+inj.)':<52} {tick:>8.1f}")

    study = {}
    if not args.no_step_study:
        print("plant internal step (paper default 1e-4 s): cost and error against 1e-4 s")
        study = bench_internal_step((1e-4, 2e-4, 5e-4, 1e-3), rec, args.ticks, args.repeats)
        print(
            f"{'step s':>8} {'substeps':>8} {'us/tick':>8} {'1-tick max |dq| rad':>20} "
            f"{'1-tick max |dqd| rad/s':>22} {'20 s loop max |dq| rad':>22} "
            f"{'max |dtau| N*m':>14}"
        )
        for step, r in study.items():
            print(
                f"{step:>8} {r['substeps']:>8} {r['cost_us']:>8.1f} "
                f"{r['one_tick_max_err_q_rad']:>20.2e} {r['one_tick_max_err_qd_rad_s']:>22.2e} "
                f"{r['closed_loop_20s_max_dq_rad']:>22.2e} "
                f"{r['closed_loop_20s_max_dtau_Nm']:>14.2e}",
                flush=True,
            )

    scenario = {}
    if args.scenario_repeats > 0:
        print(f"headless paper scenario, {args.scenario_repeats} run(s) per mode, interleaved:")
        scenario = bench_scenario(args.scenario_repeats)
        print(
            f"{'mode':<8} {'ticks':>6} {'loop s':>8} {'total s':>8} {'us/tick':>8} "
            f"{'x real time':>11}  loop s per run"
        )
        for mode, r in scenario.items():
            print(
                f"{mode:<8} {r['ticks']:>6} {r['loop_median_s']:>8.3f} "
                f"{r['total_median_s']:>8.3f} {r['per_tick_us']:>8.1f} "
                f"{r['real_time_factor']:>11.1f}  " + ", ".join(f"{x:.3f}" for x in r["loop_s"])
            )
    path = write_results(
        "core_costs",
        {
            "command": "python bench/core_costs.py " + " ".join(argv or sys.argv[1:]),
            "settings": {
                "ticks": args.ticks,
                "repeats": args.repeats,
                "scenario_repeats": args.scenario_repeats,
                "scenario": repo_relative(sc.path),
            },
            "cores_us_per_tick": cores,
            "sum_ftc_tick_us": tick,
            "plant_internal_step": study,
            "headless_scenario": scenario,
        },
        machine,
        args.out,
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
