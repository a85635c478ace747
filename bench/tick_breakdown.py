#!/usr/bin/env python3
"""Per-tick cost of each node's callbacks, broken down by what the time goes to.

What is measured: the graph's real nodes (recorder, injector, observer, controller, state
publisher, plant: the classes their executables and the runner's ``graph_container`` run)
in this one process on one executor, as the default container layout runs them, for
``--ticks`` ticks of the paper's scenario (fault from ``--onset``), lockstep by default.
Nothing in the node sources changes: before the nodes are built, the functions they call
are wrapped at run time with a timing shim (``time.perf_counter_ns``), by module
attribute, class attribute or the decoder table, so the breakdown can be rerun after any
change.  Every shim charges its own time less that of the shims it calls, to its node
and to one component:

* ``receive``: rmw's take of the serialized message (``Subscription.take_message``,
  called by the executor before the callback; the EventsExecutor takes in C++, out of the
  shims' sight, so there it is ``n/a`` and part of what is outside the callbacks);
* ``decode``: the CDR decoders of the raw subscriptions (``ftc_ros.messages.DECODERS``);
* ``validate``: ``ftc_ros.validation.joint_vector`` / ``array_vector``;
* ``lockstep``: ``ftc_common.lockstep`` (``StampGate.admit``, ``Horizon.see``,
  ``TickMatcher.put`` / ``start_after``) and the controller's ``Supervisor`` events;
* ``core``: the numerical cores (``PumaPlant.step`` / ``measure``,
  ``ObserverPipeline.update`` / ``reset``, ``FTCController.torque``, ``SafeHold``,
  ``FaultInjector.acceleration``);
* ``encode``: building the hot messages (``ftc_ros.cdr.encode_*``);
* ``publish``: ``Publisher.publish`` (rclpy and rmw; in one process it includes the
  middleware's delivery to the local subscriptions);
* ``diag``: /diagnostics and instrumentation: each node's status building and publishing
  (with what they call), the observer's ``publish_diagnosis`` (its latched diagnosis
  topics included), ``MatchReport`` / ``RefusalReport`` / ``WaitReport`` polls,
  ``LatencyHistogram.add`` and the ``CallbackTime`` wrapper around every callback;
* ``node``: what is left inside the node's callbacks (its own Python);
* the state publisher's and the recorder's callbacks and timers, everything they call
  included, are their node's ``node`` column.

Per node and per tick (a tick: from the plant's publishing step k to step k+1, callbacks
counted at their end), mean, p50 and p99 (µs) of each component and of the node's total
callback time; for the whole graph the sum over nodes, the wall time per tick and what is
outside every callback (the executor, the middleware's threads, waiting).  The shims cost
time themselves (0.6-1 µs per call on a 2-core VM, calibrated at the start and taken off
their callers; the count per tick is printed), so a baseline run without them
(``--no-baseline`` skips it) gives the wall time per tick and the nodes' own
``callback_us_per_tick`` figure to hold the breakdown against, and the garbage collector's
figures of the graph as it runs (the shims' per-tick records add collections of their own).

Beside it: one tick of every numerical core alone (``bench/core_costs.py``'s functions,
on the same scenario and fault phase), and the garbage collector's activity during each run
(``gc.callbacks``: collections and pause time per generation; like the nodes' processes,
the run freezes what start-up built first).

    python bench/tick_breakdown.py                       # 4000 lockstep ticks, events executor
    python bench/tick_breakdown.py --timing realtime --ticks 3000
    python bench/tick_breakdown.py --executor single --no-recorder
"""

from __future__ import annotations

import argparse
import functools
import gc
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchinfo import machine_info, percentile, write_results  # noqa: E402

#: Components, in table order; STICKY ones take whatever their shims call.
COMPONENTS = (
    "receive",
    "decode",
    "validate",
    "lockstep",
    "core",
    "encode",
    "publish",
    "diag",
    "node",
)
RECEIVE, DECODE, VALIDATE, LOCKSTEP, CORE, ENCODE, PUBLISH, DIAG, NODE = range(len(COMPONENTS))
#: The CallbackTime layer: counted as diag, but what it wraps is the node's again.
INSTR = len(COMPONENTS)
#: A node whose callbacks are charged whole to its own column (nothing inside split off).
WHOLE = INSTR + 1
NC = WHOLE + 1
STICKY = {DIAG, WHOLE}

#: Node names (rclpy) in row order, and their labels.
NODES = (
    ("puma_sim", "plant"),
    ("fault_injector", "injector"),
    ("ftc_observers", "observer"),
    ("ftc_controller", "controller"),
    ("puma560_state_publisher", "state_publisher"),
    ("recorder", "recorder"),
    ("", "(no node)"),
)
NODE_INDEX = {name: i for i, (name, _) in enumerate(NODES)}
NN = len(NODES)
#: Nodes charged whole: the ones that are not the loop's.
WHOLE_NODES = {NODE_INDEX["puma560_state_publisher"], NODE_INDEX["recorder"]}


class Profiler:
    """Exclusive time per (node, component), per tick; call counts per shim."""

    def __init__(self):
        self.clock = time.perf_counter_ns
        self.depth = 0
        self.frame_node = [0] * 256
        self.frame_comp = [0] * 256
        self.child = [0] * 256
        self.acc = [0] * (NN * NC)
        self.calls = [0] * (NN * NC)
        self.rows: list = []  # per tick: acc
        self.call_rows: list = []
        self.wall: list = []  # clock at each tick's end
        self.pending = False  # the plant published a step: the tick ends with this callback
        self.started = False
        self.functions: list = []  # (label, [exclusive ns per node..., calls per node...])
        self.handle_node: dict = {}  # id(subscription handle) -> node index
        self.overhead_ns = 0  # what a shim adds to its caller (calibrate)

    def tick_boundary(self) -> None:
        self.pending = True

    def flush(self) -> None:
        self.pending = False
        if self.started:
            self.rows.append(self.acc)
            self.call_rows.append(self.calls)
        self.started = True
        self.wall.append(self.clock())
        self.acc = [0] * (NN * NC)
        self.calls = [0] * (NN * NC)

    def shim(self, fn, comp: int, label: str, node: int | None = None):
        """``fn`` timed: its exclusive time charged to (its caller's node, or ``node``,
        ``comp``, or the caller's component if that is sticky).  What the shim itself adds
        to its caller's time (:attr:`overhead_ns`, calibrated) is taken off the caller."""
        prof = self
        clock = self.clock
        per_node = [0] * (2 * NN)  # exclusive ns, calls
        self.functions.append((label, per_node))

        @functools.wraps(fn)
        def timed(*args, **kwargs):
            d = prof.depth
            if node is not None:
                n, c = node, comp
            elif d:
                n, pc = prof.frame_node[d - 1], prof.frame_comp[d - 1]
                c = pc if pc in STICKY else comp
            elif comp == RECEIVE and args:
                n, c = prof.handle_node.get(id(args[0]), NN - 1), comp
            else:
                n, c = NN - 1, comp
            prof.frame_node[d], prof.frame_comp[d], prof.child[d] = n, c, 0
            prof.depth = d + 1
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = clock() - t0
                prof.depth = d
                own = dt - prof.child[d]
                i = n * NC + c
                prof.acc[i] += own
                prof.calls[i] += 1
                per_node[n] += own
                per_node[NN + n] += 1
                if d:
                    prof.child[d - 1] += dt + prof.overhead_ns
                elif prof.pending:
                    prof.flush()

        return timed

    def calibrate(self, repeats: int = 100_000) -> float:
        """What one shim adds to its caller's time (ns): a call of a no-op through it,
        against the no-op alone, from inside another shim (median of 5)."""
        saved = self.functions[:]

        def noop():
            return None

        timed = self.shim(noop, NODE, "noop", node=0)
        self.functions = saved
        self.overhead_ns = 0
        self.depth = 1  # as inside a callback: no tick bookkeeping
        clock = time.perf_counter_ns
        extra = []
        for _ in range(5):
            per = []
            for fn in (noop, timed):
                t0 = clock()
                for _ in range(repeats):
                    fn()
                per.append((clock() - t0) / repeats)
            extra.append(per[1] - per[0])
        self.depth = 0
        self.acc = [0] * (NN * NC)
        self.calls = [0] * (NN * NC)
        self.overhead_ns = int(sorted(extra)[2])
        return self.overhead_ns


def install_shims(prof: Profiler) -> list:
    """Wrap what the nodes call; returns [(owner, name, original)] to undo it."""
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.node import Node
    from rclpy.publisher import Publisher

    from fault_injector.injector import FaultInjector
    from fault_injector.injector_node import FaultInjectorNode
    from ftc_common import lockstep
    from ftc_controller.controller_node import ControllerNode
    from ftc_controller.law import FTCController, SafeHold
    from ftc_controller.supervisor import Supervisor
    from ftc_observers.observer_node import ObserverNode
    from ftc_observers.pipeline import ObserverPipeline
    from ftc_ros import cdr, instrumentation, messages, validation
    from puma_sim.plant import PumaPlant
    from puma_sim.plant_node import PlantNode

    undo = []

    def patch(owner, name, comp, label=None, node=None):
        original = owner.__dict__[name] if isinstance(owner, type) else getattr(owner, name)
        undo.append((owner, name, original))
        label = label or f"{getattr(owner, '__name__', owner)}.{name}"
        setattr(owner, name, prof.shim(original, comp, label, node))

    patch(_rclpy.Subscription, "take_message", RECEIVE, "Subscription.take_message")
    decoders = dict(messages.DECODERS)
    undo.append((messages, "DECODERS", messages.DECODERS))
    messages.DECODERS = {t: prof.shim(f, DECODE, f"cdr.{f.__name__}") for t, f in decoders.items()}
    for name in ("joint_vector", "array_vector"):
        patch(validation, name, VALIDATE, f"validation.{name}")
    patch(lockstep.StampGate, "admit", LOCKSTEP)
    patch(lockstep.Horizon, "see", LOCKSTEP)
    patch(lockstep.TickMatcher, "put", LOCKSTEP)
    patch(lockstep.TickMatcher, "start_after", LOCKSTEP)
    for name in ("measurement", "velocity", "uncertainty", "fault", "timer"):
        patch(Supervisor, name, LOCKSTEP)
    patch(PumaPlant, "step", CORE)
    patch(PumaPlant, "measure", CORE)
    patch(ObserverPipeline, "update", CORE)
    patch(ObserverPipeline, "reset", CORE)
    patch(FTCController, "torque", CORE)
    patch(SafeHold, "update", CORE)
    patch(SafeHold, "torque", CORE)
    patch(FaultInjector, "acceleration", CORE)
    for name in ("encode_joint_state", "encode_float64_multi_array", "encode_clock"):
        patch(cdr, name, ENCODE, f"cdr.{name}")
    patch(Publisher, "publish", PUBLISH)
    patch(PlantNode, "publish_diagnostics", DIAG)
    patch(FaultInjectorNode, "publish_diagnostics", DIAG)
    patch(FaultInjectorNode, "publish_state", DIAG)
    patch(FaultInjectorNode, "make_status", DIAG)
    patch(ObserverNode, "publish_diagnosis", DIAG)
    patch(ControllerNode, "publish_diagnostics", DIAG)
    patch(instrumentation.MatchReport, "poll", DIAG)
    patch(instrumentation.RefusalReport, "poll", DIAG)
    patch(instrumentation.WaitReport, "poll", DIAG)
    patch(instrumentation.LatencyHistogram, "add", DIAG)

    # The tick: from the plant's publishing step k to step k+1.
    publish_step = PlantNode.__dict__["publish_step"]
    undo.append((PlantNode, "publish_step", publish_step))

    def step_boundary(self):
        publish_step(self)
        prof.tick_boundary()

    PlantNode.publish_step = step_boundary

    # CallbackTime.wrap: its layer is instrumentation, what it wraps the node's own code.
    wrap = instrumentation.CallbackTime.__dict__["wrap"]
    undo.append((instrumentation.CallbackTime, "wrap", wrap))

    def timed_wrap(self, callback):
        inner = prof.shim(callback, NODE, f"callback {getattr(callback, '__name__', '?')}")
        return prof.shim(wrap(self, inner), INSTR, "CallbackTime.wrap")

    instrumentation.CallbackTime.wrap = timed_wrap

    # Every subscription and timer callback: a frame of its node.
    create_subscription = Node.__dict__["create_subscription"]
    create_timer = Node.__dict__["create_timer"]
    undo += [(Node, "create_subscription", create_subscription)]
    undo += [(Node, "create_timer", create_timer)]

    def node_of(node):
        n = NODE_INDEX.get(node.get_name(), NN - 1)
        return n, (WHOLE if n in WHOLE_NODES else NODE)

    def sub(self, msg_type, topic, callback, *args, **kwargs):
        n, comp = node_of(self)
        s = create_subscription(
            self,
            msg_type,
            topic,
            prof.shim(callback, comp, f"subscription {topic}", node=n),
            *args,
            **kwargs,
        )
        prof.handle_node[id(s.handle)] = n
        return s

    def timer(self, period, callback, *args, **kwargs):
        n, comp = node_of(self)
        label = f"timer {getattr(callback, '__qualname__', '?')}"
        return create_timer(
            self, period, prof.shim(callback, comp, label, node=n), *args, **kwargs
        )

    Node.create_subscription = sub
    Node.create_timer = timer
    return undo


def remove_shims(undo: list) -> None:
    for owner, name, original in reversed(undo):
        setattr(owner, name, original)


class GcWatch:
    """Collections and pause time per generation, from ``gc.callbacks``."""

    def __init__(self):
        self.t0 = 0
        self.by_gen = {0: [0, 0, 0, 0], 1: [0, 0, 0, 0], 2: [0, 0, 0, 0]}  # n, ns, max, freed

    def __call__(self, phase, info):
        if phase == "start":
            self.t0 = time.perf_counter_ns()
            return
        dt = time.perf_counter_ns() - self.t0
        g = self.by_gen[info["generation"]]
        g[0] += 1
        g[1] += dt
        g[2] = max(g[2], dt)
        g[3] += info.get("collected", 0)

    def figures(self, ticks: int) -> dict:
        return {
            f"gen{g}": {
                "collections": v[0],
                "pause_ms_total": v[1] / 1e6,
                "pause_us_max": v[2] / 1e3,
                "pause_us_mean": v[1] / 1e3 / v[0] if v[0] else 0.0,
                "collections_per_1000_ticks": v[0] * 1000 / max(ticks, 1),
                "objects_freed": v[3],
            }
            for g, v in self.by_gen.items()
        }


def scenario_file(args, tmp: Path, run: str) -> Path:
    """The paper's scenario resolved as the runner does, with the bench's run control."""
    from ftc_bringup.processes import share_path
    from ftc_bringup.scenario_files import resolve_scenario
    from ftc_common.parameters import write_scenario

    rate = 1000.0
    overrides = {
        "recorder": {"output": str(tmp / f"bag_{run}")},
        "fault_injector": {"arm_on_start": True, "fault.onset": args.onset},
        "ftc_observers": {"timing": args.timing},
        "ftc_controller": {"mode": args.mode},
        "puma_sim": {
            "timing": args.timing,
            "duration": args.ticks / rate,
            "autostart": True,
            "wait_for_fault": True,
            "start_subscribers": 3,  # observer, controller, state publisher (and recorder)
        },
    }
    params = resolve_scenario(
        share_path("ftc_analysis", "scenarios", "paper_scenario.yaml"), overrides
    )
    path = tmp / f"scenario_{run}.yaml"
    write_scenario({n: body["ros__parameters"] for n, body in params.items()}, path)
    return path


def run_graph(args, tmp: Path, run: str, domain: int, prof: Profiler | None) -> dict:
    """Build the nodes in this process, spin them until the plant has run ``--ticks``."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from rclpy.task import Future

    from ftc_bringup.container import NODES as HOSTED
    from ftc_bringup.container import factories
    from puma_sim.plant_node import PlantNode

    params = scenario_file(args, tmp, run)
    os.environ["FTC_EXECUTOR"] = args.executor  # the recorder asks (message info or not)
    # The wall clock at each step the plant publishes (one list append per tick, no shim).
    steps: list = []
    publish_step = PlantNode.__dict__["publish_step"]
    clock = time.perf_counter_ns

    def stamped_step(self):
        steps.append(clock())
        publish_step(self)

    PlantNode.publish_step = stamped_step
    ctx = rclpy.Context()
    rclpy.init(
        args=[
            "tick_breakdown",
            "--ros-args",
            "--params-file",
            str(params),
            "--log-level",
            "warn",
        ],
        context=ctx,
        domain_id=domain,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    hosted = [n for n in HOSTED if args.recorder or n != "recorder"]
    nodes = [(make(context=ctx), on_exit) for make, on_exit in factories(hosted)]
    plant = next(n for n, _ in nodes if n.get_name() == "puma_sim")
    never = Future()  # spun in short slices: the loop looks at the plant in between
    if args.executor == "single":
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor(context=ctx)
    else:
        from rclpy.experimental import EventsExecutor

        executor = EventsExecutor(context=ctx)
    for node, _ in nodes:
        executor.add_node(node)
    # As ftc_ros.runtime.spin: what start-up built stays out of the collector's way.
    gc.collect()
    gc.freeze()
    watch = GcWatch()
    gc.callbacks.append(watch)
    t0 = time.monotonic()
    try:
        while not plant.finished and time.monotonic() - t0 < args.timeout:
            executor.spin_until_future_complete(never, timeout_sec=0.05)
    finally:
        PlantNode.publish_step = publish_step
        gc.callbacks.remove(watch)
        wall = time.monotonic() - t0
        ticks = plant.plant.k
        after = steps[args.warmup :]
        dt = [(b - a) / 1e3 for a, b in zip(after, after[1:], strict=False)]
        node_cb = {
            label: n.callback_time.total_ns / 1e3 / max(ticks, 1)
            for n, _ in nodes
            for name, label in NODES
            if n.get_name() == name and hasattr(n, "callback_time")
        }
        for node, on_exit in nodes:
            executor.remove_node(node)
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        executor.shutdown()
        ctx.try_shutdown()
        gc.unfreeze()
    if ticks < args.ticks:
        raise SystemExit(f"{run}: the plant reached tick {ticks} of {args.ticks} in {wall:.0f} s")
    return {
        "ticks": ticks,
        "wall_s": wall,
        "wall_us_per_tick_after_warmup": stats(dt),
        "node_callback_us_per_tick": node_cb,
        "gc": watch,
    }


def stats(values) -> dict:
    v = list(values)
    return {
        "mean": sum(v) / len(v) if v else float("nan"),
        "p50": percentile(v, 50),
        "p99": percentile(v, 99),
    }


def fmt(s: dict) -> str:
    return f"mean {s['mean']:.0f}, p50 {s['p50']:.0f}, p99 {s['p99']:.0f}"


def breakdown(prof: Profiler, warmup: int) -> dict:
    """Per node: per component and total, mean/p50/p99 µs per tick, and calls per tick."""
    import numpy as np

    rows = np.array(prof.rows[warmup:], dtype=np.int64).reshape(-1, NN, NC) / 1e3
    calls = np.array(prof.call_rows[warmup:], dtype=np.int64).reshape(-1, NN, NC)
    rows[:, :, DIAG] += rows[:, :, INSTR]
    calls[:, :, DIAG] += calls[:, :, INSTR]
    rows[:, :, NODE] += rows[:, :, WHOLE]
    calls[:, :, NODE] += calls[:, :, WHOLE]
    wall = np.diff(np.array(prof.wall[warmup:], dtype=np.int64)) / 1e3
    n = min(len(rows), len(wall))
    rows, calls, wall = rows[:n], calls[:n], wall[:n]
    out = {"ticks": n, "nodes": {}}
    for i, (_, label) in enumerate(NODES):
        total = rows[:, i, :INSTR].sum(axis=1)
        if not total.any():
            continue
        out["nodes"][label] = {
            "components": {
                c: {**stats(rows[:, i, j]), "calls_per_tick": float(calls[:, i, j].mean())}
                for j, c in enumerate(COMPONENTS)
            },
            "total": stats(total),
        }
    graph = rows[:, :, :INSTR].sum(axis=(1, 2))
    out["graph"] = {
        "callbacks": stats(graph),
        "wall_per_tick": stats(wall),
        "outside_callbacks": stats(wall - graph),
        "components": {c: stats(rows[:, :, j].sum(axis=1)) for j, c in enumerate(COMPONENTS)},
        "shim_calls_per_tick": float(calls.sum(axis=(1, 2)).mean()),
    }
    return out


def by_function(prof: Profiler, ticks: int) -> list:
    """The shims' exclusive time per tick, dearest first."""
    rows = [
        {
            "node": NODES[n][1],
            "function": label,
            "us_per_tick": per_node[n] / 1e3 / max(ticks, 1),
            "calls_per_tick": per_node[NN + n] / max(ticks, 1),
        }
        for label, per_node in prof.functions
        for n in range(NN)
        if per_node[NN + n]
    ]
    return sorted(rows, key=lambda r: -r["us_per_tick"])


def cores_alone(args) -> dict:
    """One tick of each numerical core, on the scenario's inputs in the same fault phase
    (bench/core_costs.py's timing: median of repeated windows)."""
    import core_costs

    from ftc_analysis import headless

    sc = headless.Scenario.load(overrides={"fault_injector": {"fault.onset": args.onset}})
    start = args.onset + 0.2
    window = 1000
    rec = core_costs.Recording(sc, start + window * 1e-3 + 0.01)
    method = sc.observer.get("method", "robust")
    variant = "robust" if method == "robust" else f"paper_{sc.observer.get('scheme')}"
    r = {
        "plant.step": core_costs.bench_plant(sc, rec, start, window, args.core_repeats),
        f"observer.update ({variant})": core_costs.bench_observer(
            sc, rec, variant, start, window, args.core_repeats
        ),
        f"controller.torque ({args.mode})": core_costs.bench_controller(
            sc, rec, args.mode, start, window, args.core_repeats
        ),
        "injector.acceleration (active)": core_costs.bench_injector(
            sc, rec, start, window, args.core_repeats
        ),
    }
    out = {k: v["median_us"] for k, v in r.items()}
    out["sum"] = sum(out.values())
    return {"t_start_s": start, "ticks": window, "repeats": args.core_repeats, "us": out}


def print_breakdown(fig: dict) -> None:
    cols = COMPONENTS + ("total",)
    print(f"\nmean µs per tick over {fig['ticks']} ticks (p50 / p99 below each node):")
    print(f"{'node':<16}" + "".join(f"{c:>9}" for c in cols))
    taken = any(r["components"]["receive"]["calls_per_tick"] for r in fig["nodes"].values())

    def cell(c, x):  # receive: n/a where the executor takes messages out of the shims' sight
        return f"{x:>9.1f}" if c != "receive" or taken else f"{'n/a':>9}"

    for label, r in fig["nodes"].items():
        comps = r["components"]
        for stat in ("mean", "p50", "p99"):
            cells = [cell(c, comps[c][stat]) for c in COMPONENTS] + [cell("", r["total"][stat])]
            name = label if stat == "mean" else f"  {stat}"
            print(f"{name:<16}" + "".join(cells))
    g = fig["graph"]
    cells = [cell(c, g["components"][c]["mean"]) for c in COMPONENTS]
    print(f"{'graph (mean)':<16}" + "".join(cells) + cell("", g["callbacks"]["mean"]))
    print("calls per tick:")
    for label, r in fig["nodes"].items():
        comps = r["components"]
        print(f"{label:<16}" + "".join(f"{comps[c]['calls_per_tick']:>9.2f}" for c in COMPONENTS))
    for key, what in (
        ("callbacks", "every callback, all nodes"),
        ("wall_per_tick", "wall time per tick"),
        ("outside_callbacks", "outside callbacks (executor, middleware, waiting)"),
    ):
        s = g[key]
        print(f"  {what:<52} mean {s['mean']:7.1f}  p50 {s['p50']:7.1f}  p99 {s['p99']:7.1f} µs")


def print_gc(label: str, gcfig: dict, ticks: int) -> None:
    print(
        f"gc during the {label} run ({ticks} ticks): "
        + "; ".join(
            f"{g}: {v['collections']} collections ({v['collections_per_1000_ticks']:.1f} per "
            f"1000 ticks), {v['pause_ms_total']:.2f} ms in all, mean {v['pause_us_mean']:.0f} "
            f"µs, max {v['pause_us_max']:.0f} µs"
            for g, v in gcfig.items()
        )
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ticks", type=int, default=4000, help="plant ticks (default %(default)s)")
    ap.add_argument("--warmup", type=int, default=200, help="first ticks left out of the stats")
    ap.add_argument("--timing", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--executor", choices=("events", "single"), default="events")
    ap.add_argument("--mode", choices=("ctc", "ctc_nn", "ftc"), default="ftc")
    ap.add_argument("--onset", type=float, default=2.0, help="fault onset, s (default 2)")
    ap.add_argument("--no-recorder", dest="recorder", action="store_false")
    ap.add_argument("--no-baseline", dest="baseline", action="store_false")
    ap.add_argument("--no-cores", dest="cores", action="store_false")
    ap.add_argument("--core-repeats", type=int, default=5)
    ap.add_argument("--timeout", type=float, default=300.0, help="wall s per run")
    ap.add_argument(
        "--domain-id",
        type=int,
        default=150 + os.getpid() % 80,
        help="ROS_DOMAIN_ID of the first run, +1 for the second (default 150 + pid %% 80)",
    )
    ap.add_argument("--out", type=Path, help="JSON output (default bench/results/<script>.json)")
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    machine = machine_info()
    print(
        f"tick breakdown: {args.ticks} ticks {args.timing}, executor {args.executor}, mode "
        f"{args.mode}, fault from {args.onset:g} s, recorder {'on' if args.recorder else 'off'}"
        ", one process",
        flush=True,
    )
    figures: dict = {"settings": {k: v for k, v in vars(args).items() if k != "out"}}
    figures["settings"].pop("domain_id")
    with tempfile.TemporaryDirectory(prefix="bench_tick_") as tmp:
        if args.baseline:
            base = run_graph(args, Path(tmp), "baseline", args.domain_id, None)
            figures["baseline"] = {
                "ticks": base["ticks"],
                "wall_s": base["wall_s"],
                "wall_us_per_tick_after_warmup": base["wall_us_per_tick_after_warmup"],
                "node_callback_us_per_tick": base["node_callback_us_per_tick"],
                "gc": base["gc"].figures(base["ticks"]),
            }
            b = figures["baseline"]
            print(
                f"baseline (no shims): {b['ticks']} ticks, {b['wall_s']:.2f} s with start-up; "
                f"wall per tick after the warm-up {fmt(b['wall_us_per_tick_after_warmup'])} µs; "
                "the nodes' own callback_us_per_tick: "
                + ", ".join(f"{k} {v:.1f}" for k, v in b["node_callback_us_per_tick"].items())
            )
            print_gc("baseline", b["gc"], b["ticks"])
        prof = Profiler()
        overhead = prof.calibrate()
        undo = install_shims(prof)
        try:
            run = run_graph(args, Path(tmp), "profiled", args.domain_id + 1, prof)
        finally:
            remove_shims(undo)
    fig = breakdown(prof, args.warmup)
    fig["graph"]["shim_overhead_ns_per_call"] = overhead
    fig["graph"]["shim_overhead_us_per_tick"] = (
        overhead * fig["graph"]["shim_calls_per_tick"] / 1e3
    )
    figures["profiled"] = {
        "ticks": run["ticks"],
        "wall_s": run["wall_s"],
        "wall_us_per_tick_after_warmup": run["wall_us_per_tick_after_warmup"],
        "node_callback_us_per_tick": run["node_callback_us_per_tick"],
        "gc": run["gc"].figures(run["ticks"]),
        "breakdown": fig,
        "by_function": by_function(prof, len(prof.rows)),
    }
    p = figures["profiled"]
    print(
        f"profiled: {p['ticks']} ticks, {p['wall_s']:.2f} s with start-up; "
        f"wall per tick after the warm-up {fmt(p['wall_us_per_tick_after_warmup'])} µs; "
        "the nodes' own callback_us_per_tick: "
        + ", ".join(f"{k} {v:.1f}" for k, v in p["node_callback_us_per_tick"].items())
    )
    print_breakdown(fig)
    print(
        f"  shims: {fig['graph']['shim_calls_per_tick']:.0f} calls per tick, {overhead} ns each "
        f"(calibrated) = {fig['graph']['shim_overhead_us_per_tick']:.0f} µs per tick, taken off "
        "the callers' figures above (outermost frames': in 'outside callbacks')"
    )
    if args.executor == "events":
        print(
            "  receive: the EventsExecutor takes each message in C++, before the callback, "
            "where no shim sees it: in 'outside callbacks'"
        )
    print("dearest functions (exclusive µs per tick, calls per tick):")
    for r in p["by_function"][:15]:
        print(
            f"  {r['node']:<16} {r['function']:<52} {r['us_per_tick']:7.1f} "
            f"{r['calls_per_tick']:6.2f}"
        )
    print_gc("profiled", p["gc"], p["ticks"])
    if args.cores:
        cores = cores_alone(args)
        figures["cores_alone"] = cores
        print(
            f"numerical cores alone, one tick (bench/core_costs.py, median of "
            f"{cores['repeats']} windows of {cores['ticks']} ticks from t = "
            f"{cores['t_start_s']:g} s): "
            + ", ".join(f"{k} {v:.1f}" for k, v in cores["us"].items())
            + " µs"
        )
    path = write_results(
        "tick_breakdown",
        {"command": "python bench/tick_breakdown.py " + " ".join(argv or sys.argv[1:]), **figures},
        machine,
        args.out,
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
