"""Bad input everywhere it enters is refused, says why, and changes nothing.

Property-based (hypothesis, bounded examples) over the fault injector's core and its real
node's parameter and ~/inject services, the plant's and the controller's input callbacks
(real node objects, real publishers), plus the command-line tools and bag readers given
bad options, bad parameter files and damaged bags: a clear message, a non-zero exit, no
traceback.
"""

import math
import os
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from fault_injector.faults import FaultSpec, check_field
from fault_injector.injector import FAULT_PARAMETERS, FaultInjector
from fault_injector.injector_node import FaultInjectorNode
from ftc_bringup.processes import executable_path, ros_args
from ftc_controller.controller_node import ControllerNode
from ftc_ros import cdr, messages, topics, validation
from puma560_model.akb_model import JOINT_NAMES
from puma_sim.plant_node import PlantNode

from rosutil import spin_until

FIELDS = [p.name[len("fault.") :] for p in FAULT_PARAMETERS]
NODE_SETTINGS = settings(
    max_examples=40, deadline=None, database=None, suppress_health_check=list(HealthCheck)
)

# Anything a parameter can hold, valid or not: numbers incl. NaN/inf/huge, wrong types.
floats = st.floats(allow_nan=True, allow_infinity=True)
scalars = st.one_of(
    floats,
    st.integers(-(2**62), 2**62),
    st.booleans(),
    st.text(max_size=6),
    st.sampled_from(["paper", "constant", "incipient", "abrupt", "sinusoid", "none"]),
)
param_values = st.one_of(
    scalars,
    st.lists(floats, max_size=5),
    st.lists(st.integers(-3, 6), max_size=5),
    st.lists(st.booleans(), min_size=1, max_size=4),
    st.lists(st.text(max_size=3), min_size=1, max_size=4),
)


def _field_ok_or_named(name, value):
    try:
        check_field(name, value)
        return True
    except ValueError as err:
        assert f"fault.{name}" in str(err), (name, value, str(err))
        return False


@settings(max_examples=400, deadline=None, database=None)
@given(st.sampled_from(FIELDS), st.one_of(param_values, st.tuples(floats, floats, floats)))
def test_check_field_refuses_with_the_field_name_and_nothing_else(name, value):
    # Only ValueError naming the field may come out, never TypeError/OverflowError.
    _field_ok_or_named(name, value)


@settings(max_examples=300, deadline=None, database=None)
@given(st.dictionaries(st.sampled_from(FIELDS), param_values, max_size=4), st.floats(0.0, 100.0))
def test_core_arm_is_all_or_nothing(fields, now):
    inj = FaultInjector(max_fault=1000.0)
    inj.arm(FaultSpec(shape="constant", joints=(2,), magnitude=(0.0, 6.0, 0.0)), now=0.0)
    before = (inj.state, inj.spec, inj.onset, inj.cleared_at)
    try:
        spec = FaultSpec.from_values(fields)
        inj.arm(spec, now)
    except ValueError as err:
        assert "fault." in str(err) or "max_fault" in str(err) or "unknown" in str(err), err
        assert (inj.state, inj.spec, inj.onset, inj.cleared_at) == before
        return
    # accepted: every tick's fault is finite and, for the acceleration shapes, bounded
    for t in (now, now + 0.001, now + 1.0, now + 100.0):
        a = inj.acceleration(t, (0.1, -0.2, 0.3), (0.0, 0.5, -0.5), (10.0, -1e9, 1e9))
        assert all(math.isfinite(x) for x in a), (fields, a)
        if spec.shape in ("constant", "sinusoid"):
            assert max(map(abs, a)) <= 1000.0


def test_injector_node_services_refuse_bad_values_and_keep_the_fault(ros_context, executor):
    """The real node: SetParameters then ~/inject, over the services, bounded examples."""
    inj = FaultInjectorNode(context=ros_context)
    peer = rclpy_node(ros_context, "injector_fuzzer")
    executor.add_node(inj)
    executor.add_node(peer)
    set_params = peer.create_client(SetParameters, "/fault_injector/set_parameters")
    inject = peer.create_client(Trigger, "/fault_injector/inject")
    for c in (set_params, inject):
        assert c.wait_for_service(timeout_sec=10.0)

    def call(client, req):
        fut = client.call_async(req)
        spin_until(executor, fut.done, what=client.srv_name)
        return fut.result()

    inj.core.arm(FaultSpec(shape="constant", joints=(2,), magnitude=(0.0, 6.0, 0.0)), 0.0)
    seen = {"refused_set": 0, "refused_inject": 0, "accepted": 0}

    @NODE_SETTINGS
    @given(st.dictionaries(st.sampled_from(FIELDS), param_values, min_size=1, max_size=3))
    def one_request(fields):
        values = {"fault." + k: v for k, v in fields.items()}
        before_params = {p.name: inj.get_parameter(p.name).value for p in FAULT_PARAMETERS}
        before_core = (inj.core.state, inj.core.spec, inj.core.onset)
        results = call(
            set_params,
            SetParameters.Request(
                parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
            ),
        ).results
        for (name, value), r in zip(values.items(), results, strict=False):
            expect = _field_ok_or_named(name[len("fault.") :], value)
            assert r.successful == expect, (name, value, r.reason)
            if not r.successful:
                seen["refused_set"] += 1
                assert name in r.reason
                assert _same(inj.get_parameter(name).value, before_params[name])
        answer = call(inject, Trigger.Request())
        try:
            expected = inj.requested_spec().validate(inj.core.max_fault)
        except ValueError:
            expected = None
        if answer.success:
            seen["accepted"] += 1
            assert expected is not None and inj.core.spec == expected
        else:
            seen["refused_inject"] += 1
            assert "fault." in answer.message or "max_fault" in answer.message, answer.message
            assert (inj.core.state, inj.core.spec, inj.core.onset) == before_core
        # put back a known good description, so each example starts from an active fault
        for p in FAULT_PARAMETERS:
            inj.set_parameters([Parameter(p.name, value=p.default)])
        inj.core.arm(FaultSpec(shape="constant", joints=(2,), magnitude=(0.0, 6.0, 0.0)), 0.0)

    one_request()
    assert seen["refused_set"] > 0 and seen["refused_inject"] + seen["accepted"] > 0, seen


def rclpy_node(ctx, name):
    import rclpy

    return rclpy.create_node(name, context=ctx)


def _same(a, b):
    a, b = (
        list(a) if hasattr(a, "__len__") and not isinstance(a, str) else a,
        list(b) if hasattr(b, "__len__") and not isinstance(b, str) else b,
    )
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


# --- plant and controller inputs ----------------------------------------------------------
names = st.one_of(
    st.just(list(JOINT_NAMES)),
    st.just(list(reversed(JOINT_NAMES))),
    st.lists(st.sampled_from(list(JOINT_NAMES) + ["joint_4", "", "a"]), max_size=4),
)
values = st.lists(
    st.one_of(st.floats(-1e3, 1e3), floats, st.sampled_from([1e300, -1e7])), max_size=5
)


@st.composite
def joint_states(draw, field):
    msg = JointState(name=draw(names))
    setattr(msg, field, draw(values))
    msg.header.stamp = messages.stamp(draw(st.integers(0, 20)) * 1_000_000)
    return msg


def oracle(msg, field, limit=None):
    """What ros_io says: the values, or the refusal reason."""
    try:
        return validation.joint_vector(msg, field, limit), None
    except validation.BadMessage as err:
        return None, err.reason


def test_plant_inputs_refused_or_applied_never_crash(ros_context, executor):
    node = PlantNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("start_subscribers", value=0),
            Parameter("start_nodes", value=""),
        ],
    )
    executor.add_node(node)
    spin_until(executor, lambda: node.running, what="plant started")

    @NODE_SETTINGS
    @given(
        st.lists(
            st.one_of(joint_states("effort"), st.builds(Float64MultiArray, data=values)),
            max_size=6,
        )
    )
    def feed(msgs):
        for msg in msgs:
            before = (
                node.torque,
                node.torque_stamp_ns,
                node.fault,
                node.plant.k,
                node.plant.q,
                node.plant.qd,
            )
            if isinstance(msg, JointState):
                tau, reason = oracle(msg, "effort", node.max_torque)
                ns = messages.stamp_ns(msg.header.stamp)
                if reason is None and ns > node.plant.k * node.tick_ns:
                    reason = "future_stamp"  # answers a measurement not yet published
                n, old = node.refused_torque.counts.get(reason, 0), node.old_torque
                node.on_torque(msg)
                if reason or ns <= before[1]:
                    if reason:
                        assert node.refused_torque.counts[reason] == n + 1
                    else:
                        assert node.old_torque == old + 1
                    assert (
                        node.torque,
                        node.torque_stamp_ns,
                        node.fault,
                        node.plant.k,
                        node.plant.q,
                        node.plant.qd,
                    ) == before
                else:
                    assert node.torque == tau
            else:
                try:
                    validation.array_vector(msg, node.max_fault)
                    ok = True
                except validation.BadMessage:
                    ok = False
                total = node.refused_fault.total
                node.on_fault(msg)
                assert node.refused_fault.total == total + (not ok)
                if not ok:
                    assert node.fault == before[2] and node.plant.k == before[3]
            assert all(math.isfinite(x) for x in node.plant.q + node.plant.qd)

    feed()
    # still responsive: a valid command for the current step advances it
    k = node.plant.k
    node.on_torque(
        JointState(
            header=ros_io_header(k * node.tick_ns), name=list(JOINT_NAMES), effort=[0.0, 0.0, 0.0]
        )
    )
    assert node.plant.k == k + 1


def test_plant_refuses_bytes_that_are_not_a_message_and_keeps_stepping(ros_context, executor):
    """Raw bytes on /ftc_controller/torque (a typed publisher can send any): refused as
    ``malformed``, and a well-formed command still advances the lockstep plant."""
    import rclpy

    node = PlantNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("start_subscribers", value=0),
            Parameter("start_nodes", value=""),
            Parameter("wait_for_fault", value=False),
        ],
    )
    sender = rclpy.create_node("garbage_sender", context=ros_context)
    executor.add_node(node)
    executor.add_node(sender)
    pub = sender.create_publisher(JointState, topics.TORQUE, topics.DATA_QOS)
    spin_until(
        executor,
        lambda: node.running and pub.get_subscription_count() >= 1,
        what="plant started and matched",
    )
    garbage = [
        b"",
        b"\x00\x01\x00\x00",
        b"\x00\x01\x00\x00" + b"\xff" * 40,
        cdr.encode_joint_state(0, JOINT_NAMES, effort=(1.0, 2.0, 3.0))[:-3],
    ]
    for data in garbage:
        pub.publish(data)
    spin_until(
        executor,
        lambda: node.refused_torque.counts.get("malformed", 0) == len(garbage),
        what="every malformed command refused",
    )
    assert node.plant.k == 0 and node.torque == (0.0, 0.0, 0.0)
    pub.publish(cdr.encode_joint_state(0, JOINT_NAMES, effort=(1.0, 2.0, 3.0)))
    spin_until(executor, lambda: node.plant.k == 1, what="the valid command applied")
    assert node.torque == (1.0, 2.0, 3.0)


def ros_io_header(ns):
    m = JointState()
    m.header.stamp = messages.stamp(ns)
    return m.header


def test_plant_ignores_an_older_torque_command(ros_context, executor):
    """Contract: receivers ignore stamps not newer than the last used (real time: the newest)."""
    node = PlantNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("timing", value="realtime"),
            Parameter("autostart", value=False),
        ],
    )
    for _ in range(6):
        node.plant.step((0.0, 0.0, 0.0))
        node.publish_step()  # step 6: stamps up to 6 ms answer something
    future = JointState(header=ros_io_header(7_000_000), name=list(JOINT_NAMES), effort=[1.0] * 3)
    node.on_torque(future)
    assert node.refused_torque.counts == {"future_stamp": 1} and node.torque == (0.0,) * 3
    new = JointState(
        header=ros_io_header(5_000_000), name=list(JOINT_NAMES), effort=[1.0, 2.0, 3.0]
    )
    old = JointState(
        header=ros_io_header(4_000_000), name=list(JOINT_NAMES), effort=[9.0, 9.0, 9.0]
    )
    node.on_torque(new)
    node.on_torque(old)  # delayed, e.g. from a restarted controller
    assert node.torque == (1.0, 2.0, 3.0) and node.torque_stamp_ns == 5_000_000
    node.destroy_node()


def test_controller_inputs_refused_or_used_every_torque_finite(ros_context, executor):
    node = ControllerNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("stale_timeout", value=0.0),
            Parameter("stale_ticks", value=3),
        ],
    )
    torques = []
    real_publish = node.pub_tau.publish
    node.pub_tau.publish = lambda m: (
        torques.append(cdr.decode_joint_state(m).effort),
        real_publish(m),
    )
    limits = node.params.torque_limits
    arrays = st.builds(Float64MultiArray, data=values)
    inputs = st.one_of(
        st.tuples(st.just("y"), joint_states("position")),
        st.tuples(st.just("v"), joint_states("velocity")),
        st.tuples(st.just("d"), arrays),
        st.tuples(st.just("f"), arrays),
    )

    def snapshot():
        return (
            node.y,
            node.y_ns,
            node.x2,
            node.vel_ns,
            node.delta,
            node.fault,
            node.n_unc,
            node.n_fault,
            node.state,
        )

    @NODE_SETTINGS
    @given(st.lists(inputs, max_size=8))
    def feed(seq):
        for kind, msg in seq:
            before, old = snapshot(), node.old_stamps
            refused = {t: r.total for t, r in node.refused.items()}
            if kind == "y":
                _, reason = oracle(msg, "position")
                topic = topics.JOINT_STATES
                node.on_measurement(msg)
            elif kind == "v":
                _, reason = oracle(msg, "position", node.max_estimate)
                if reason is None:
                    _, reason = oracle(msg, "velocity", node.max_estimate)
                topic = topics.VELOCITY_ESTIMATE
                node.on_velocity(msg)
            else:
                topic = topics.UNCERTAINTY_ESTIMATE if kind == "d" else topics.FAULT_ESTIMATE
                try:
                    validation.array_vector(msg, node.max_estimate)
                    reason = None
                except validation.BadMessage as err:
                    reason = err.reason
                (node.on_uncertainty if kind == "d" else node.on_fault)(msg)
            if reason:
                assert node.refused[topic].total == refused[topic] + 1
                assert snapshot() == before, (kind, reason)
            elif kind in "yv" and messages.stamp_ns(msg.header.stamp) <= (
                before[1] if kind == "y" else before[3]
            ):
                assert node.old_stamps == old + 1  # out of order / duplicate: ignored
            for tau in torques:
                assert all(
                    math.isfinite(x) and abs(x) <= lim for x, lim in zip(tau, limits, strict=False)
                )

    feed()
    assert node.commands == len(torques)
    node.destroy_node()


# --- command-line tools -------------------------------------------------------------------
def _no_traceback(capsys, call):
    """Run ``call`` in-process; return (exit code, stderr + stdout).  Any exception but
    SystemExit is a traceback the user would have seen."""
    try:
        code = call()
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (1 if e.code else 0)
        if isinstance(e.code, str):
            print(e.code, file=sys.stderr)
    out = capsys.readouterr()
    return code, out.err + out.out


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--duration", "-1"], "--duration"),
        (["--duration", "nan"], "--duration"),
        (["--duration", "inf"], "--duration"),
        (["--duration", "abc"], "--duration"),
        (["--mode", "pid"], "--mode"),
        (["--timing", "fast"], "--timing"),
        (["--domain-id", "999"], "--domain-id"),
        (["--domain-id", "x"], "--domain-id"),
        (["--timeout", "0"], "--timeout"),
        (["--timeout", "nan"], "--timeout"),
        (["--fault-onset", "soon"], "--fault-onset"),
        (["--fault-onset", "inf"], "--fault-onset"),
        (["--scenario", "/no/such/file.yaml"], "no scenario file"),
        (["--bogus"], "unrecognized"),
    ],
)
def test_run_scenario_bad_options(capsys, argv, says):
    from ftc_bringup import run_scenario

    code, text = _no_traceback(capsys, lambda: run_scenario.main(argv))
    assert code not in (0, None) and says in text, text


@pytest.mark.parametrize(
    "content, says",
    [
        ("puma_sim: [1, 2\n", "not valid YAML"),
        ("- just\n- a list\n", "expected a mapping"),
        ("puma_sim: 3\n", "ros__parameters"),
        ("puma_sim:\n  ros__parameters:\n    duration: -5.0\n", "duration"),
    ],
)
def test_run_scenario_bad_scenario_file(capsys, tmp_path, content, says):
    from ftc_bringup import run_scenario

    f = tmp_path / "scenario.yaml"
    f.write_text(content)
    code, text = _no_traceback(
        capsys,
        lambda: run_scenario.main(
            ["--scenario", str(f), "--bags", str(tmp_path / "b"), "--results", str(tmp_path / "r")]
        ),
    )
    assert code == 2 and says in text, text


def test_run_scenario_refuses_an_existing_bag(capsys, tmp_path):
    from ftc_bringup import run_scenario

    (tmp_path / "bags" / "x").mkdir(parents=True)
    (tmp_path / "bags" / "x" / "old.mcap").write_text("keep me")
    code, text = _no_traceback(
        capsys, lambda: run_scenario.main(["--name", "x", "--bags", str(tmp_path / "bags")])
    )
    assert code == 2 and "exists and is not empty" in text
    assert (tmp_path / "bags" / "x" / "old.mcap").read_text() == "keep me"


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--timeout", "-1"], "--timeout"),
        (["--timeout", "nan"], "--timeout"),
        (["--joints", "two"], "--joints"),
        (["--shape", "square"], "--shape"),
        (["--magnitude"], "--magnitude"),
        (["--onset", "soon"], "--onset"),
    ],
)
def test_inject_fault_bad_options(capsys, argv, says):
    from fault_injector import cli

    code, text = _no_traceback(capsys, lambda: cli.requested_parameters(cli.parse_args(argv)))
    assert code not in (0, None) and says in text, text


@pytest.mark.parametrize(
    "executable",
    [("puma_sim", "plant"), ("ftc_bringup", "graph_container")],
    ids=["plant", "graph_container"],
)
@pytest.mark.parametrize(
    "content, says",
    [
        ("puma_sim:\n  ros__parameters:\n    rate: [1, 2\n", "params file"),
        ("puma_sim:\n  ros__parameters:\n    rate: fast\n", "rate"),
        ("puma_sim:\n  ros__parameters:\n    max_speed: -1.0\n", "max_speed"),
    ],
)
def test_node_bad_parameter_file_exits_with_reason(ros_env, tmp_path, content, says, executable):
    """In the container the plant is created last: the nodes made before it are torn down."""
    f = tmp_path / "params.yaml"
    f.write_text(content)
    cmd = [str(executable_path(*executable)), *ros_args(params_files=[f])]
    out = subprocess.run(
        cmd, env={**os.environ, **ros_env}, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 2 and says in out.stderr, out.stderr
    assert "Traceback" not in out.stderr


def test_graph_container_refuses_an_unknown_node(ros_env):
    cmd = [str(executable_path("ftc_bringup", "graph_container")), "--nodes", "plant", "planner"]
    out = subprocess.run(
        cmd, env={**os.environ, **ros_env}, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 2 and "invalid choice: 'planner'" in out.stderr, out.stderr
    assert "Traceback" not in out.stderr


# --- damaged bags -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def good_bag(tmp_path_factory):
    from test_recorder import write_bag

    path = tmp_path_factory.mktemp("bags") / "good"
    w = write_bag(path, 3000)
    w.close()
    return path


def _damaged(good_bag, tmp_path, how):
    import shutil

    bag = tmp_path / how
    shutil.copytree(good_bag, bag)
    mcap = bag / "good_0.mcap"
    size = mcap.stat().st_size
    if how == "truncated":
        with open(mcap, "r+b") as f:
            f.truncate(size // 2)
    elif how == "corrupted":
        with open(mcap, "r+b") as f:
            f.seek(size // 3)
            f.write(b"\xff" * 2000)
    elif how == "empty":
        mcap.write_bytes(b"")
    elif how == "no_metadata":
        (bag / "metadata.yaml").unlink()
    elif how == "bad_metadata":
        (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    elif how == "no_mcap":
        mcap.unlink()
    return bag


DAMAGE = ["truncated", "corrupted", "empty", "no_metadata", "bad_metadata", "no_mcap"]


@pytest.mark.parametrize("how", DAMAGE + ["not_this_graph", "missing"])
def test_analyze_says_what_is_wrong_with_a_bag(capsys, good_bag, tmp_path, how):
    from ftc_analysis import analyze

    bag = (
        good_bag
        if how == "not_this_graph"
        else (tmp_path / "nope" if how == "missing" else _damaged(good_bag, tmp_path, how))
    )
    code, text = _no_traceback(
        capsys, lambda: analyze.main([str(bag), "--out", str(tmp_path / "out"), "--no-figures"])
    )
    assert code == 2 and text.startswith("analyze_bag: ") and str(bag) in text, text


@pytest.mark.parametrize("how", DAMAGE)
def test_bag_tools_on_a_damaged_bag(capsys, good_bag, tmp_path, how):
    from ftc_recording import bag_tools

    bag = _damaged(good_bag, tmp_path, how)
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    code, text = _no_traceback(capsys, lambda: bag_tools.main(["info", str(bag)]))
    if how in ("no_metadata", "bad_metadata"):
        assert code == 2 and "bag_tools: " in text, text
    code, text = _no_traceback(capsys, lambda: bag_tools.main(["recover", str(bag)]))
    if how in ("empty", "no_mcap"):
        # nothing recoverable: said so, and the directory is left exactly as it was
        assert code == 2 and "bag_tools: " in text, text
        assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
    else:
        assert code == 0 and "recovered" in text, text
        n = int(text.split("recovered")[1].split(":")[1].split()[0])
        assert (n == 3000) == (how in ("no_metadata", "bad_metadata")), text
        if how in ("truncated", "corrupted"):
            assert "read up to byte" in text, text  # says that something was lost
