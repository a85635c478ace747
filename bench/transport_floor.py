#!/usr/bin/env python3
"""Transport floor: JointState round trip between two rclpy processes, per executor.

What is measured: a ``ping`` process publishes a sensor_msgs/JointState (3 names, 3
positions, like ``/joint_states``) on ``/bench/ping``; a ``pong`` process republishes each
message it receives on ``/bench/pong``; ``ping`` takes the time from its publish to the
callback that receives the answer (``time.perf_counter_ns`` in one process, no clock
comparison) and publishes the next ping from that callback.  Both use the graph's
DATA_QOS (reliable, keep last 100, volatile) and the same executor, which is the only
thing varied: ``SingleThreadedExecutor`` and ``rclpy.experimental.EventsExecutor``.

Why: every lockstep tick of the graph is a chain of such hops, each a callback that
receives and publishes (plant -> observer -> controller -> plant: 3 hops; the fault
injector is a parallel 2-hop branch torque -> injector -> plant), so with one-way
latency L ~ RTT/2 no lockstep ring of k hops can tick faster than 1 / (k L), whatever the
nodes compute.  The script prints that ceiling for k = 3 and 4 so the graph's lockstep
rate can be read as a fraction of it.  It also prints the CPU time the ping process
spends per round trip (one receive plus one publish, DDS threads included): on a 2-core
machine k such processes also bound the ring at 2 / (k x CPU per hop).

Isolation: its own ROS_DOMAIN_ID (--domain-id, default derived from the pid) and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; readiness is polled (matched publishers and
subscriptions, then a primed first round trip with resends), never a fixed sleep.  Each
child process has a hard deadline and is killed after it; whether pong exits on SIGINT is
reported.  The parent never imports rclpy.

EventsExecutor with these wheels (rclpy 7.1.6): ``spin()`` and
``spin_until_future_complete(f)`` without a timeout dispatch no callback at all and do not
return on SIGINT (docs/decisions.md); ``spin_once(timeout_sec=...)`` and
``spin_until_future_complete(f, timeout_sec=...)`` work and return on SIGINT.  So pong
spins EventsExecutor with ``spin_until_future_complete(never, timeout_sec=3600)`` in a loop
(``--pong-spin spin`` shows the failure).

    python bench/transport_floor.py                      # 5000 round trips x 3 repeats
    python bench/transport_floor.py --rounds 2000 --repeats 1 --executors single
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchinfo import machine_info, median, percentile, write_results  # noqa: E402

PING, PONG = "/bench/ping", "/bench/pong"
EXECUTORS = ("single", "events")
HOPS = (3, 4)


# --- child processes (import rclpy) -------------------------------------------------------
def _make_executor(kind: str):
    if kind == "single":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


def _qos():
    from ftc_ros.topics import DATA_QOS

    return DATA_QOS


def run_pong(args) -> int:
    """Echo every /bench/ping message on /bench/pong until SIGINT (or the parent's kill)."""
    import rclpy
    from rclpy.node import Node
    from rclpy.task import Future
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = Node("bench_pong")
    pub = node.create_publisher(JointState, PONG, _qos())
    node.create_subscription(JointState, PING, pub.publish, _qos())
    ex = _make_executor(args.executor)
    ex.add_node(node)
    style = args.pong_spin
    if style == "auto":
        style = "spin" if args.executor == "single" else "until_future"
    try:
        if style == "spin":
            ex.spin()
        elif style == "spin_once":
            while rclpy.ok():
                ex.spin_once(timeout_sec=1.0)
        else:  # the executor's own loop; EventsExecutor needs a timeout (see --pong-spin)
            never = Future()
            while rclpy.ok():
                ex.spin_until_future_complete(never, timeout_sec=3600.0)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def run_ping(args) -> int:
    """Prime, warm up, then time ``rounds`` round trips; write the samples to --result-file."""
    import rclpy
    from rclpy.node import Node
    from rclpy.task import Future
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = Node("bench_ping")
    pub = node.create_publisher(JointState, PING, _qos())
    msg = JointState(name=["joint_1", "joint_2", "joint_3"], position=[0.1, 0.2, 0.3])
    st = {"seq": 0, "t0": 0, "counting": False, "n": 0, "stale": 0}
    rtt: list[int] = []
    primed, done = Future(), Future()
    total = args.warmup + args.rounds
    clock = time.perf_counter_ns

    def send():
        st["seq"] += 1
        msg.header.stamp.sec = st["seq"]
        st["t0"] = clock()
        pub.publish(msg)

    def on_pong(reply):
        t = clock()
        if reply.header.stamp.sec != st["seq"]:
            st["stale"] += 1  # an answer to a resent priming ping
            return
        if not st["counting"]:
            primed.set_result(True)
            return
        st["n"] += 1
        if st["n"] > args.warmup:
            rtt.append(t - st["t0"])
        if st["n"] >= total:
            done.set_result(True)
        else:
            send()

    node.create_subscription(JointState, PONG, on_pong, _qos())
    ex = _make_executor(args.executor)
    ex.add_node(node)
    deadline = time.monotonic() + args.discovery_timeout
    # Readiness 1: both directions matched (DDS discovery; no spinning needed).
    while not (pub.get_subscription_count() >= 1 and node.count_publishers(PONG) >= 1):
        if time.monotonic() > deadline:
            print("ping: pong not discovered", file=sys.stderr)
            return 2
        time.sleep(0.005)
    t_matched = time.monotonic()
    # Readiness 2: one answered ping (pong's side of the match may lag ours); resend until.
    while not primed.done():
        if time.monotonic() > deadline:
            print("ping: no answer from pong", file=sys.stderr)
            return 3
        send()
        ex.spin_until_future_complete(primed, timeout_sec=0.1)
    resends = st["seq"] - 1
    st["counting"] = True
    ru0, c0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    send()
    ex.spin_until_future_complete(done, timeout_sec=args.run_timeout)
    wall = time.perf_counter() - c0
    ru1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    result = {
        "executor": args.executor,
        "rtt_ns": rtt,
        "complete": done.done(),
        "priming_resends": resends,
        "stale_answers": st["stale"],
        "matched_after_s": t_matched - (deadline - args.discovery_timeout),
        "timed_wall_s": wall,
        "cpu_s": cpu,
        "round_trips_timed": st["n"],
    }
    Path(args.result_file).write_text(json.dumps(result))
    # Results are safe on disk before any teardown that might hang.
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0 if done.done() else 4


# --- parent: orchestrate, bound, summarise ----------------------------------------------
def _child(role: str, executor: str, env: dict, extra=()):
    cmd = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--role",
        role,
        "--executor",
        executor,
        *extra,
    ]
    return subprocess.Popen(
        cmd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )


def _stop(proc, sigint_wait: float) -> bool:
    """SIGINT, wait, then SIGKILL; True if the process ended on SIGINT alone."""
    if proc.poll() is not None:
        return True
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(sigint_wait)
        return True
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return False


def one_run(executor: str, args, env: dict) -> dict:
    """One pong + one ping process with ``executor``; the ping's samples and pong's exit."""
    with tempfile.TemporaryDirectory(prefix="bench_tf_") as tmp:
        result_file = Path(tmp) / "ping.json"
        pong = _child("pong", executor, env, ["--pong-spin", args.pong_spin])
        ping = _child(
            "ping",
            executor,
            env,
            [
                "--result-file",
                str(result_file),
                "--rounds",
                str(args.rounds),
                "--warmup",
                str(args.warmup),
                "--discovery-timeout",
                str(args.discovery_timeout),
                "--run-timeout",
                str(args.run_timeout),
            ],
        )
        limit = args.discovery_timeout + args.run_timeout + 10.0
        ping_killed = False
        try:
            ping.wait(limit)
        except subprocess.TimeoutExpired:  # teardown hang: results may still be on disk
            ping.kill()
            ping.wait()
            ping_killed = True
        pong_clean = _stop(pong, args.sigint_wait)
        err = ping.stderr.read().decode(errors="replace").strip()
        pong.stderr.close()
        ping.stderr.close()
        if not result_file.exists():
            raise RuntimeError(
                f"{executor}: ping produced no result (exit {ping.returncode}, "
                f"killed={ping_killed}): {err[-500:]}"
            )
        res = json.loads(result_file.read_text())
    res.update(
        ping_exit=ping.returncode, ping_killed=ping_killed, pong_exited_on_sigint=pong_clean
    )
    return res


def summarise(runs: list) -> dict:
    rtt_us = [x / 1e3 for r in runs for x in r["rtt_ns"]]
    med, p99 = median(rtt_us), percentile(rtt_us, 99)
    one_way = med / 2.0
    timed = sum(r["round_trips_timed"] for r in runs)
    cpu_per_rt = 1e6 * sum(r["cpu_s"] for r in runs) / timed
    return {
        "samples": len(rtt_us),
        "rtt_median_us": med,
        "rtt_p99_us": p99,
        "rtt_p50_per_repeat_us": [median([x / 1e3 for x in r["rtt_ns"]]) for r in runs],
        "one_way_us": one_way,
        "ring_ceiling_ticks_per_s": {str(k): 1e6 / (k * one_way) for k in HOPS},
        "ping_cpu_per_round_trip_us": cpu_per_rt,
        "cpu_bound_ring_ticks_per_s": {
            str(k): (os.cpu_count() or 1) * 1e6 / (k * cpu_per_rt) for k in HOPS
        },
        "priming_resends": [r["priming_resends"] for r in runs],
        "discovery_s": [round(r["matched_after_s"], 3) for r in runs],
        "pong_exited_on_sigint": [r["pong_exited_on_sigint"] for r in runs],
        "ping_killed_in_teardown": [r["ping_killed"] for r in runs],
    }


def print_table(summary: dict) -> None:
    print(
        f"{'executor':<8} {'n':>6} {'RTT p50 us':>10} {'RTT p99 us':>10} {'one-way us':>10} "
        + " ".join(f"{f'ceil k={k} /s':>12}" for k in HOPS)
        + f" {'CPU/RT us':>9} "
        + " ".join(f"{f'cpu k={k} /s':>11}" for k in HOPS)
    )
    for ex, s in summary.items():
        print(
            f"{ex:<8} {s['samples']:>6} {s['rtt_median_us']:>10.1f} {s['rtt_p99_us']:>10.1f} "
            f"{s['one_way_us']:>10.1f} "
            + " ".join(f"{s['ring_ceiling_ticks_per_s'][str(k)]:>12.0f}" for k in HOPS)
            + f" {s['ping_cpu_per_round_trip_us']:>9.1f} "
            + " ".join(f"{s['cpu_bound_ring_ticks_per_s'][str(k)]:>11.0f}" for k in HOPS)
        )
    for ex, s in summary.items():
        print(
            f"  {ex}: per-repeat RTT p50 (us) "
            f"{', '.join(f'{x:.1f}' for x in s['rtt_p50_per_repeat_us'])}; discovery (s) "
            f"{s['discovery_s']}; priming resends {s['priming_resends']}; pong exited on "
            f"SIGINT {s['pong_exited_on_sigint']}; ping killed in teardown "
            f"{s['ping_killed_in_teardown']}"
        )
    if "single" in summary and "events" in summary:
        a, b = summary["single"], summary["events"]
        print(
            f"  ratio single/events: RTT p50 {a['rtt_median_us'] / b['rtt_median_us']:.2f}, "
            f"p99 {a['rtt_p99_us'] / b['rtt_p99_us']:.2f}, CPU per round trip "
            f"{a['ping_cpu_per_round_trip_us'] / b['ping_cpu_per_round_trip_us']:.2f}"
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--rounds",
        type=int,
        default=5000,
        help="timed round trips per repeat (default %(default)s)",
    )
    ap.add_argument(
        "--warmup", type=int, default=500, help="untimed round trips first (default %(default)s)"
    )
    ap.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="runs per executor, interleaved (default %(default)s)",
    )
    ap.add_argument("--executors", nargs="+", choices=EXECUTORS, default=list(EXECUTORS))
    ap.add_argument(
        "--domain-id",
        type=int,
        default=150 + os.getpid() % 80,
        help="ROS_DOMAIN_ID of the children (default 150 + pid %% 80)",
    )
    ap.add_argument(
        "--out", type=Path, help="JSON output (default bench/results/transport_floor.json)"
    )
    ap.add_argument("--discovery-timeout", type=float, default=15.0, help=argparse.SUPPRESS)
    ap.add_argument("--run-timeout", type=float, default=120.0, help=argparse.SUPPRESS)
    ap.add_argument("--sigint-wait", type=float, default=5.0, help=argparse.SUPPRESS)
    # Child roles (the script starts itself); not for direct use.
    ap.add_argument(
        "--role", choices=("main", "ping", "pong"), default="main", help=argparse.SUPPRESS
    )
    ap.add_argument("--executor", choices=EXECUTORS, default="single", help=argparse.SUPPRESS)
    ap.add_argument(
        "--pong-spin",
        choices=("auto", "spin", "spin_once", "until_future"),
        default="auto",
        help="how pong spins: auto = spin() for single, "
        "spin_until_future_complete(never, timeout_sec=3600) for events (with "
        "these wheels EventsExecutor.spin() dispatches nothing and ignores SIGINT; "
        "'spin' reproduces that: ping then reports no answer)",
    )
    ap.add_argument("--result-file", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.role != "main":
        # A child started from a background shell inherits SIGINT ignored; the stop protocol
        # (SIGINT, then SIGKILL) needs the default handler whatever started us.
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if args.role == "pong":
        return run_pong(args)
    if args.role == "ping":
        return run_ping(args)

    machine = machine_info()
    env = {
        **os.environ,
        "ROS_DOMAIN_ID": str(args.domain_id),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    }
    print(
        f"transport floor: JointState ping-pong between 2 processes, DATA_QOS, domain "
        f"{args.domain_id}, {args.rounds} round trips after {args.warmup} warm-up, "
        f"{args.repeats} repeat(s) per executor, interleaved",
        flush=True,
    )
    runs = {ex: [] for ex in args.executors}
    failures: dict[str, list] = {}
    for rep in range(args.repeats):
        for ex in args.executors:
            try:
                r = one_run(ex, args, env)
                if not r["complete"]:
                    raise RuntimeError(
                        f"{ex}: only {r['round_trips_timed']} round trips completed"
                    )
            except RuntimeError as err:
                print(f"  repeat {rep + 1} {ex}: FAILED: {err}", flush=True)
                failures.setdefault(ex, []).append(str(err))
                continue
            runs[ex].append(r)
            print(
                f"  repeat {rep + 1} {ex}: RTT p50 {median(r['rtt_ns']) / 1e3:.1f} us", flush=True
            )
    summary = {ex: summarise(rs) for ex, rs in runs.items() if rs}
    print_table(summary)
    path = write_results(
        "transport_floor",
        {
            "command": "python bench/transport_floor.py " + " ".join(argv or sys.argv[1:]),
            "settings": {
                "rounds": args.rounds,
                "warmup": args.warmup,
                "repeats": args.repeats,
                "domain_id": args.domain_id,
                "qos": "DATA_QOS (reliable, keep_last 100, volatile)",
                "message": "sensor_msgs/JointState, 3 names, 3 positions",
                "pong_spin": args.pong_spin,
            },
            "results": summary,
            "failures": failures,
        },
        machine,
        args.out,
    )
    print(f"wrote {path}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
