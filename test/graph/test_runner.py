"""The scenario runner against bad input, kills and failures: it refuses before anything
starts, stops a stalled graph with the reason, reports refusals, disk errors and Ctrl-C with
one line and an exit code of their own, and its message count is the bag's."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from ftc_analysis.headless import scenario_file
from ftc_bringup import run_scenario as rs
from ftc_bringup.graph import NODES, TICK_ORDER, node_processes
from ftc_bringup.processes import pids_with
from ftc_bringup.report import disk_error
from ftc_bringup.scenario_files import resolve_scenario
from ftc_bringup.watcher import Watcher, refusal_summary, stall_reason
from ftc_common import exit_codes
from ftc_ros import runtime


def _main(capsys, argv):
    """``run_scenario.main(argv)`` in-process: (exit code, stderr, stdout); an exception
    other than SystemExit fails the test (a traceback the user would see)."""
    try:
        code = rs.main(argv)
    except SystemExit as e:
        code = e.code
    out = capsys.readouterr()
    return code, out.err, out.out


def _scenario(tmp_path, edit=None) -> Path:
    sc = yaml.safe_load(scenario_file().read_text())
    if edit:
        edit(sc)
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(sc))
    return path


def _rename(sc, old, new):
    sc[new] = sc.pop(old)


# --- validation before anything starts -----------------------------------------------------
@pytest.mark.parametrize(
    "edit, sets, says",
    [
        (lambda sc: _rename(sc, "ftc_controller", "ftc_controler"), [], "did you mean"),
        (
            lambda sc: sc["ftc_controller"]["ros__parameters"].update(kpp=[1.0, 1.0, 1.0]),
            [],
            "ftc_controller.kpp: unknown parameter of ftc_controller; did you mean kp?",
        ),
        (lambda sc: sc["puma_sim"]["ros__parameters"].update(rate="fast"), [], "rate"),
        (lambda sc: sc["puma_sim"]["ros__parameters"].update(rate=-5.0), [], "minimum"),
        (lambda sc: sc["recorder"]["ros__parameters"].update(compression="gzip"), [], "gzip"),
        (None, ["puma_sim.nosuch=1"], "puma_sim.nosuch: unknown parameter"),
        (None, ["ftc_observers.alpha=fast"], "alpha"),
        (None, ["ftc_observers.rate=500"], "rate"),  # the plant's is 1000 Hz
        (None, ["ftc_controler.kp=[1,1,1]"], "did you mean ftc_controller?"),
    ],
    ids=[
        "misspelt-section",
        "unknown-parameter",
        "wrong-type",
        "out-of-range",
        "recorder-choice",
        "set-unknown",
        "set-wrong-type",
        "set-rates-disagree",
        "set-misspelt-node",
    ],
)
def test_bad_scenario_refused_before_anything_starts_and_the_name_stays_free(
    capsys, tmp_path, edit, sets, says
):
    def edit_all(sc):
        sc.setdefault("recorder", {"ros__parameters": {}})
        if edit:
            edit(sc)

    path = _scenario(tmp_path, edit_all)
    bags, results = tmp_path / "bags", tmp_path / "results"
    argv = ["--scenario", str(path), "--name", "r1", "--bags", str(bags)]
    argv += ["--results", str(results), "--no-analysis"] + (["--set", *sets] if sets else [])
    code, err, out = _main(capsys, argv)
    assert code == exit_codes.EXIT_USAGE, err + out
    lines = [ln for ln in err.splitlines() if ln.startswith("run_scenario")]
    assert len(lines) == 1 and says in lines[0], err
    assert "Traceback" not in err + out and "run r1:" not in out  # nothing started
    assert not bags.exists() and not results.exists()  # the run name r1 is still free


def test_resolved_scenario_is_typed_as_the_nodes_declare(tmp_path):
    """A whole number for a float parameter, a list of them for a float list: floats."""
    params = resolve_scenario(
        scenario_file(),
        {"puma_sim": {"noise_std": 0}, "ftc_controller": {"kp": [50, 50, 50]}},
    )
    plant = params["puma_sim"]["ros__parameters"]
    ctl = params["ftc_controller"]["ros__parameters"]
    assert plant["noise_std"] == 0.0 and isinstance(plant["noise_std"], float)
    assert ctl["kp"] == [50.0, 50.0, 50.0] and all(isinstance(v, float) for v in ctl["kp"])
    # the file's own values are kept; every parameter of the node is written, with the
    # table's default where the file gives none (the file is every node's parameters as run)
    from puma_sim.plant import NODE_PARAMETERS

    assert plant["rate"] == 1000.0 and set(plant) == {p.name for p in NODE_PARAMETERS}
    assert plant["max_speed"] == next(p.default for p in NODE_PARAMETERS if p.name == "max_speed")


# --- small parsers -------------------------------------------------------------------------
def test_stall_reason_names_the_first_topic_behind():
    counts = {t: 100 for t, _ in TICK_ORDER}
    assert stall_reason(counts).startswith("puma_sim did not publish the next /joint_states")
    counts["/ftc_controller/torque"] = counts["/ftc_controller/reference"] = 99
    counts["/fault_injector/fault"] = 99
    assert stall_reason(counts).startswith(
        "ftc_controller stopped publishing /ftc_controller/torque"
    )
    assert stall_reason({}) == "no count from the recorder at all"


def test_disk_error_is_read_from_a_writer_log():
    log = (
        "[INFO] recording /clock\nTraceback (most recent call last):\n  File ...\n"
        "OSError: [Errno 28] No space left on device\nrecorder: the writer exited with 1\n"
    )
    assert disk_error(log) == "[Errno 28] No space left on device"
    assert disk_error("FileNotFoundError: [Errno 2] No such file") is None
    writer = (
        "recorder: bag writer failed: the writer of b exited with 5: bag_pipe: b: disk error, "
        "recording stopped: no space left on device (ENOSPC): b/b_0.mcap; what was flushed..."
    )
    assert disk_error(writer) == "no space left on device (ENOSPC): b/b_0.mcap"


def test_process_settings_options_before_environment(monkeypatch):
    s = runtime.parse_process_settings(
        ["--nodes", "plant", "--executor", "events", "--rt-priority", "7", "--cpu-latency", "off"]
    )
    assert (s.executor, s.rt_priority, s.cpu_latency_us, s.cpu_latency_off) == (
        "events",
        7,
        None,
        True,
    )
    assert runtime.parse_process_settings(["--cpu-latency", "20"]).cpu_latency_us == 20
    assert runtime.parse_process_settings([]) == runtime.ProcessSettings()  # env decides
    with pytest.raises(ValueError):
        runtime.parse_process_settings(["--rt-priority", "120"])
    with pytest.raises(ValueError):
        runtime.parse_process_settings(["--cpu-latency", "soon"])
    # the runner passes the settings as options to every process, never through the env
    argv = runtime.process_argv("single", 7, "off")
    procs = node_processes("processes", Path("s.yaml"), argv, Path("logs"))
    assert [p.cmd[1:7] for p in procs[1:]] == [argv] * (len(NODES) - 1)
    assert procs[0].cmd[1:7] == runtime.process_argv("single", 0, "off")  # the recorder
    (container,) = node_processes("container", Path("s.yaml"), argv, Path("logs"))
    assert container.cmd[1 + container.cmd.index("plant") :][:6] == argv
    for p in (*procs, container):
        for k in (runtime.EXECUTOR_ENV, runtime.RT_PRIORITY_ENV, runtime.CPU_LATENCY_ENV):
            assert p.env.get(k) == os.environ.get(k)


def test_process_options_take_precedence_over_the_environment(ros_context, ros_env, tmp_path):
    """A plant given --executor, --rt-priority and --cpu-latency spins with them although
    its environment holds values it would refuse (exit 2 at start, test_runtime_timing)."""
    import rclpy
    from sensor_msgs.msg import JointState

    from ftc_bringup.processes import NodeProcess, ros_args
    from ftc_ros import topics

    bad = {runtime.EXECUTOR_ENV: "bogus", runtime.RT_PRIORITY_ENV: "urgent"}
    params = {
        "timing": "realtime",
        "autostart": True,
        "start_subscribers": 1,
        "start_nodes": "none",
    }
    plant = NodeProcess(
        "puma_sim",
        "plant",
        [*runtime.process_argv("single", 0, "off"), *ros_args(params, [scenario_file()])],
        env={**ros_env, **bad},
        log_path=tmp_path / "plant.log",
    )
    node = rclpy.create_node("probe", context=ros_context)
    got = []
    node.create_subscription(JointState, topics.JOINT_STATES, got.append, topics.DATA_QOS)
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    try:
        plant.start()
        deadline = time.monotonic() + 60
        while len(got) < 10:  # it ticks: its executor spins
            assert plant.alive(), plant.output()
            assert time.monotonic() < deadline, plant.output()
            ex.spin_once(timeout_sec=0.05)
        assert plant.stop() == 0, plant.output()
    finally:
        plant.stop()
        ex.shutdown()
        node.destroy_node()


def test_refusal_statuses_parsed_from_diagnostics(ros_context):
    """The runner's Watcher reads "<node>: refused input" statuses another node publishes."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from ftc_ros import topics

    watcher = Watcher(ros_context)
    node = rclpy.create_node("refusing_node", context=ros_context)
    pub = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DATA_QOS)

    def status(n):
        return DiagnosticStatus(
            name="puma_sim: refused input",
            values=[
                KeyValue(key="/ftc_controller/torque: non_finite", value=str(n)),
                KeyValue(key="/fault_injector/fault: wrong_length", value="1"),
                KeyValue(key="no reason here", value="5"),  # not "<topic>: <reason>"
                KeyValue(key="/joint_states: wrong_names", value="many"),  # not a count
            ],
        )

    try:
        deadline = time.monotonic() + 10
        while "puma_sim" not in watcher.refusals:
            assert time.monotonic() < deadline, "no refusal status received"
            pub.publish(DiagnosticArray(status=[status(3)]))
            watcher.spin(0.05)
        pub.publish(DiagnosticArray(status=[status(2)]))  # an older report: counts only grow
        watcher.spin(0.2)
        assert watcher.refusals == {
            "puma_sim": {
                ("/ftc_controller/torque", "non_finite"): 3,
                ("/fault_injector/fault", "wrong_length"): 1,
            }
        }
        assert refusal_summary(watcher.refusals) == [
            "puma_sim: /fault_injector/fault: wrong_length 1",
            "puma_sim: /ftc_controller/torque: non_finite 3",
        ]
    finally:
        node.destroy_node()
        watcher.node.destroy_node()


# --- whole runs ----------------------------------------------------------------------------
class Runner:
    """``run_scenario`` as a child process started with ``start_new_session`` (its own
    process group, as a terminal would have it); its output read line by line as it comes."""

    def __init__(self, tmp_path, *args, name="run"):
        self.bags, self.results = tmp_path / "bags", tmp_path / "results"
        self.bag = self.bags / name
        cmd = [sys.executable, "-m", "ftc_bringup.run_scenario", "--name", name]
        cmd += ["--bags", str(self.bags), "--results", str(self.results), *map(str, args)]
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen(
            cmd,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        self.out, self.err = [], []
        self._threads = [
            threading.Thread(target=self._read, args=(s, acc), daemon=True)
            for s, acc in ((self.proc.stdout, self.out), (self.proc.stderr, self.err))
        ]
        for t in self._threads:
            t.start()

    @staticmethod
    def _read(stream, acc):
        for line in stream:
            acc.append(line)

    def wait_for(self, text, timeout=120.0):
        """Until a line of the output holds ``text`` (None: a progress line after t = 0)."""
        deadline = time.monotonic() + timeout

        def seen(ln):
            if text is None:
                return ln.startswith("  t = ") and "t =   0.00" not in ln
            return text in ln

        while not any(seen(ln) for ln in self.out):
            assert self.proc.poll() is None, self.text()
            assert time.monotonic() < deadline, f"no {text!r} in time: {self.text()}"
            time.sleep(0.05)

    def finish(self, timeout=180.0) -> int:
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            raise
        for t in self._threads:
            t.join(10)
        return code

    def text(self):
        return "".join(self.out) + "".join(self.err)

    def kill(self):
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)


def _domain():
    from conftest import DOMAIN_ID

    return DOMAIN_ID


def test_stalled_graph_detected_and_named(ros_env, tmp_path):
    """SIGSTOP the plant's process: the runner stops the run with the reason, exit 3."""
    r = Runner(
        tmp_path, "--layout", "processes", "--duration", "30", "--stall-timeout", "5",
        "--no-analysis", "--domain-id", _domain(), "--fault-onset", "none",
    )  # fmt: skip
    try:
        r.wait_for(None)
        (pid,) = pids_with("lib/puma_sim/plant", str(r.results))
        os.kill(pid, signal.SIGSTOP)
        code = r.finish()
        err = "".join(r.err)
        assert code == exit_codes.EXIT_STALLED, r.text()
        assert "stalled: simulated time has not advanced" in err, err
        assert "puma_sim" in err and "SIGSTOP" in err, err
        assert "Traceback" not in r.text()
        assert not pids_with(str(r.results)), "node processes left behind"
    finally:
        r.kill()


def test_refusals_summarised_with_their_own_exit_code(ros_env, tmp_path):
    """A node publishing a refusal status during a real-time run: summary and exit 4.  The
    same run takes whole numbers for float parameters (``=0``, ``[100,100,100]``), prints
    its late ticks, and its message count is what ``bag_tools info`` counts."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from ftc_ros import topics

    domain = _domain()
    r = Runner(
        tmp_path, "--timing", "realtime", "--duration", "4", "--rt-priority", "0",
        "--cpu-latency", "off", "--idle-spin", "off", "--no-analysis", "--fault-onset",
        "none", "--domain-id", domain, "--set", "puma_sim.noise_std=0",
        "ftc_controller.kp=[100,100,100]",
    )  # fmt: skip
    ctx = rclpy.Context()
    try:
        r.wait_for("graph connected")
        rclpy.init(context=ctx, domain_id=domain)
        node = rclpy.create_node("refusing_node", context=ctx)
        pub = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DATA_QOS)
        status = DiagnosticStatus(
            name="fault_injector: refused input",
            values=[KeyValue(key="/ftc_controller/torque: wrong_names", value="3")],
        )
        while r.proc.poll() is None:
            pub.publish(DiagnosticArray(status=[status]))
            time.sleep(0.1)
        code = r.finish()
        node.destroy_node()
    finally:
        ctx.try_shutdown()
        r.kill()
    out = "".join(r.out)
    assert code == exit_codes.EXIT_REFUSED, r.text()
    assert "    fault_injector: /ftc_controller/torque: wrong_names 3" in out, out
    assert "late ticks: " in out, out
    info = subprocess.run(
        [sys.executable, "-m", "ftc_recording.bag_tools", "info", str(r.bag)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    (total,) = [ln.split()[1] for ln in info.splitlines() if ln.startswith("Messages:")]
    assert f"  bag: {r.bag} ({total} messages: " in out, (out, info)


@pytest.fixture
def small_mount(tmp_path):
    """Mount a tmpfs at tmp_path/<name> with mount options; unmounted after the test."""
    mounted = []

    def mount(name, options):
        path = tmp_path / name
        path.mkdir()
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)])
        if done.returncode != 0:
            pytest.skip("cannot mount a tmpfs here (needs CAP_SYS_ADMIN)")
        mounted.append(path)
        return path

    yield mount
    for path in mounted:
        subprocess.run(["umount", "-l", str(path)])


def test_read_only_bag_directory_reported_with_its_cause(capsys, tmp_path, small_mount):
    ro = small_mount("ro", "ro,size=1m")
    code, err, out = _main(
        capsys,
        ["--bags", str(ro), "--results", str(tmp_path / "results"), "--name", "x",
         "--no-analysis"],
    )  # fmt: skip
    assert code == exit_codes.EXIT_DISK, err + out
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Read-only file system" in lines[0] and str(ro) in lines[0], err
    assert "run x:" not in out  # nothing started


def test_full_disk_during_the_run_reported_with_its_cause(ros_env, tmp_path, small_mount):
    """The bag's file system fills up during the run: the writer's error, exit 5."""
    full = small_mount("full", "size=256k")
    # the bag on the small file system (the later --bags wins), the results and logs elsewhere
    r = Runner(
        tmp_path, "--duration", "20", "--no-analysis", "--domain-id", _domain(),
        "--fault-onset", "none", "--bags", full,
    )  # fmt: skip
    try:
        code = r.finish()
    finally:
        r.kill()
    err = "".join(r.err)
    assert code == exit_codes.EXIT_DISK, r.text()
    assert "no space left on device" in err.splitlines()[0].lower(), err
    assert "Traceback" not in err


def test_ctrl_c_stops_every_node_without_a_traceback(ros_env, tmp_path):
    r = Runner(
        tmp_path, "--duration", "60", "--no-analysis", "--domain-id", _domain(),
        "--fault-onset", "none",
    )  # fmt: skip
    try:
        r.wait_for(None)
        os.killpg(r.proc.pid, signal.SIGINT)  # Ctrl-C: the terminal signals the whole group
        code = r.finish(timeout=60)
    finally:
        r.kill()
    assert code == exit_codes.EXIT_INTERRUPTED, r.text()
    assert "Traceback" not in r.text(), r.text()
    assert "run_scenario: interrupted" in "".join(r.err)
    assert not pids_with(str(r.results)), "node processes left behind"
