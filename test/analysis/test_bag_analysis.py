"""The analysis of a recorded bag cannot be silently wrong, and recording says what went wrong.

One short lockstep run of the graph (module-scoped: the slow part) with a scenario that
overrides the paper's (no modelling uncertainty, fault at 2.6 s), the file given to the
recorder as ``scenario_file``; then copies of its bag without one message, or with one
garbage message, analysed against the bag itself.  Disk errors of ``bag_tools recover`` and
of the recorder's writer process are simulated (ENOSPC, EROFS) and must be reported in one
line, with nothing left behind.
"""

import errno
import json
import os
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from ftc_analysis import analyze, bag_series
from ftc_analysis.bag_series import series_from_bag
from ftc_analysis.headless import scenario_file
from ftc_common.exit_codes import EXIT_DISK
from ftc_recording import bag as bagmod
from ftc_recording import bag_pipe, bag_tools
from ftc_recording.bag import BagWriter

from rosutil import record_run

DURATION, ONSET = 3.0, 2.6
#: Series fields compared tick by tick between a bag and its copy with a gap.
FIELDS = (
    "t",
    "q",
    "qd",
    "y",
    "x1_hat",
    "x2_hat",
    "delta_hat",
    "delta",
    "fault_hat",
    "fault",
    "tau",
    "q_ref",
    "status",
)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 3 s lockstep run, NN learning off, uncertainty_scale 0 (not the paper's 1)."""
    tmp = tmp_path_factory.mktemp("analysis")
    args = ("--mode", "ftc", "--timeout", "120", "--no-analysis")
    record_run(tmp, "run", DURATION, ONSET, args, timeout=280, uncertainty_scale=0.0)
    # The runner gives every node, and the recorder as its scenario_file, the resolved file.
    resolved = tmp / "results" / "run" / "scenario.yaml"
    return {"bag": tmp / "bags" / "run", "scenario": resolved, "tmp": tmp}


def copy_bag(src: Path, dst: Path, change, retime=None) -> list:
    """Copy the bag ``src`` to ``dst`` message by message, times, sequence numbers and
    attachments kept; ``change(topic, index, data)`` returns the bytes to write instead, or
    None to leave the message out; ``retime(topic, index, log_time)`` (optional) the
    receive time to write instead, the send time too (a bag recorded under the
    EventsExecutor has no other).  Returns [(topic, index)] of the changed messages."""
    (mcap_file,) = src.glob("*.mcap")
    w = BagWriter(dst)
    changed, seen = [], {}
    with open(mcap_file, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for a in reader.iter_attachments():
            w.attach(a.name, a.media_type, a.data, a.log_time)
        for ch in summary.channels.values():
            qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "[]")) or []
            w.add_topic(ch.topic, summary.schemas[ch.schema_id].name, qos)
        for _, ch, m in reader.iter_messages(log_time_order=False):
            i = seen[ch.topic] = seen.get(ch.topic, -1) + 1
            data = change(ch.topic, i, m.data)
            if data is not m.data:
                changed.append((ch.topic, i))
            log, sent = m.log_time, m.publish_time
            if retime is not None and retime(ch.topic, i, log) != log:
                log = sent = retime(ch.topic, i, log)
                changed.append((ch.topic, i))
            if data is not None:
                w.write(ch.topic, log, data, sent, m.sequence)
    w.close()
    return changed


def stamp_of(bag: Path, topic: str, index: int) -> float:
    """Header stamp (s) of the ``index``-th message of a stamped topic."""
    msgs = bag_series.read_bag(bag).messages[topic]
    st = msgs[index].msg.header.stamp
    return st.sec + st.nanosec * 1e-9


def without_tick(s, t_missing: float):
    """The arrays of FIELDS of ``s`` with the tick at ``t_missing`` removed."""
    keep = ~np.isclose(s.t, t_missing, rtol=0, atol=1e-7)
    assert keep.sum() == len(s.t) - 1
    return {f: np.asarray(getattr(s, f))[keep] for f in FIELDS}


def assert_same_metrics_except_that_tick(full, gapped):
    """Onset, diagnosis and isolation identical; RMS figures within 1 % (one sample fewer)."""
    for key in (
        "onset_s",
        "onset_estimate",
        "onset_error",
        "flag_time",
        "flag_delay",
        "flagged_joints",
        "isolation_view",
    ):
        assert gapped[key] == full[key], key
    assert gapped["false_alarm_joints"] == full["false_alarm_joints"]
    assert gapped["isolation_correct"] == full["isolation_correct"]
    for key in ("rms_error_pre", "rms_error_post", "rms_fault_error_post", "rms_velocity_error"):
        np.testing.assert_allclose(gapped[key], full[key], rtol=1e-2, err_msg=key)


# --- the scenario the run used --------------------------------------------------------------
@pytest.mark.graph
def test_the_scenario_is_in_the_bag_and_the_analysis_uses_it(recorded, capsys, tmp_path):
    bag = recorded["bag"]
    text = recorded["scenario"].read_text()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"]["scenario.yaml"] == text
    (mcap_file,) = bag.glob("*.mcap")
    with open(mcap_file, "rb") as f:
        (att,) = [a for a in make_reader(f).iter_attachments() if a.name == "scenario.yaml"]
    assert att.media_type == "application/yaml" and att.data.decode() == text
    assert bag_series.recorded_scenario(bag) == (text, "attachment scenario.yaml")

    # No --scenario: the recorded one (uncertainty_scale 0: the true Δ is zero) ...
    code = analyze.main([str(bag), "--out", str(tmp_path / "a"), "--no-figures"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "scenario: recorded in the bag (attachment scenario.yaml)" in out
    assert "| saturated ticks per joint | [0, 0, 0] |" in out  # counted from the torque
    assert "wall time" not in out  # a headless loop's figure, not a recorded run's
    m = json.loads((tmp_path / "a" / "bag_metrics.json").read_text())
    assert m["scenario"].startswith("recorded in the bag")
    assert m["metrics"]["rms_uncertainty_pre"] == [0.0, 0.0, 0.0]
    assert (tmp_path / "a" / "scenario.yaml").read_text() == text
    s = series_from_bag(bag)
    assert not s.delta.any()
    # ... and the headless rerun of the recorded scenario is the graph's run, bit for bit.
    diff = analyze.compare_headless(s, recorded["scenario"])
    assert {k: v for k, v in diff.items() if k != "ticks_compared"} == dict.fromkeys(
        analyze.COMPARED, 0.0
    )

    # --scenario overrides it, and the summary says so (the paper's: Δ is not zero).
    code = analyze.main(
        [
            str(bag),
            "--out",
            str(tmp_path / "b"),
            "--no-figures",
            "--scenario",
            str(scenario_file()),
        ]
    )
    out = capsys.readouterr().out
    assert code == 0 and f"scenario: {scenario_file()} (given with --scenario)" in out
    m = json.loads((tmp_path / "b" / "bag_metrics.json").read_text())
    assert min(m["metrics"]["rms_uncertainty_pre"]) > 0.0
    # ... and that the run's nodes declared otherwise (/parameter_events in the bag).
    assert "WARNING: the run's nodes declared other values than this scenario's: " in out
    assert "puma_sim.uncertainty_scale 0.0 (scenario 1.0)" in out
    assert {"node": "puma_sim", "name": "uncertainty_scale", "declared": 0.0, "scenario": 1.0} in (
        m["parameter_mismatches"]
    )
    assert series_from_bag(bag).info["parameter_mismatches"] == []  # the recorded one agrees


# --- a missing tick -------------------------------------------------------------------------
@pytest.mark.graph
@pytest.mark.parametrize(
    "topic, at",
    [
        ("/ftc_controller/torque", 1.0),  # stamped, before the onset: the fault's pairing
        ("/fault_injector/fault", 2.8),  # unstamped, fault active
        ("/ftc_observers/uncertainty", 2.0),  # unstamped, the observer's
    ],
)
def test_a_missing_tick_is_reported_and_shifts_nothing(recorded, capsys, tmp_path, topic, at):
    bag = recorded["bag"]
    index = int(round(at * 1000))  # one message per tick from step 0
    if topic == "/ftc_controller/torque":
        assert stamp_of(bag, topic, index) == pytest.approx(at)
    gapped = tmp_path / "gapped"
    changed = copy_bag(bag, gapped, lambda t, i, d: None if (t, i) == (topic, index) else d)
    assert changed == [(topic, index)]

    full, part = series_from_bag(bag), series_from_bag(gapped)
    assert full.info["gaps"] == {}
    gap = part.info["gaps"][topic]
    assert gap["missing"] == 1 and gap["first_missing_s"] == [pytest.approx(at)]
    assert part.info["ticks"] == full.info["ticks"] - 1
    expected = without_tick(full, at)
    for f in FIELDS:
        np.testing.assert_array_equal(np.asarray(getattr(part, f)), expected[f], err_msg=f)
    assert part.fault_onset == full.fault_onset == pytest.approx(ONSET)

    from ftc_analysis import metrics

    assert_same_metrics_except_that_tick(metrics.of_series(full), metrics.of_series(part))
    code = analyze.main([str(gapped), "--out", str(tmp_path / "out"), "--no-figures"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"gaps: {topic}: 1 ticks missing (at {at:.3f} s)" in out, out
    js = json.loads((tmp_path / "out" / "bag_metrics.json").read_text())
    assert js["gaps"][topic]["missing"] == 1
    assert js["gaps"][topic]["first_missing_s"] == [pytest.approx(at)]


# --- the receive order of the processes layout ----------------------------------------------
@pytest.mark.graph
def test_a_fault_received_before_its_ground_truth_stays_at_its_tick(recorded, capsys, tmp_path):
    """One process per node: the plant's delivery of a ground truth to the recorder races the
    injector, which answers the same ground truth and now and then reaches the recorder
    first (under the EventsExecutor the bag has only receive times).  A copy of the bag with
    every 7th fault, and a run of 12 in a row, received 1 µs before its tick's ground truth
    is the same series, every tick kept."""
    bag = recorded["bag"]
    truth = [r.log_ns for r in bag_series.read_bag(bag).messages["/puma_sim/ground_truth"]]
    early = {i for i in range(len(truth)) if i % 7 == 0 or 2700 <= i < 2712}

    def retime(topic, i, log):  # one fault per tick from step 0, as the ground truth
        return truth[i] - 1000 if topic == "/fault_injector/fault" and i in early else log

    reordered = tmp_path / "reordered"
    assert len(copy_bag(bag, reordered, lambda t, i, d: d, retime)) == len(early)
    full, s = series_from_bag(bag), series_from_bag(reordered)
    assert s.info["gaps"] == {} and s.info["ticks"] == full.info["ticks"]
    for f in FIELDS:
        np.testing.assert_array_equal(np.asarray(getattr(s, f)), getattr(full, f), err_msg=f)
    assert s.fault_onset == full.fault_onset == pytest.approx(ONSET)
    code = analyze.main([str(reordered), "--out", str(tmp_path / "out"), "--no-figures"])
    out = capsys.readouterr().out
    assert code == 0 and "gaps:" not in out, out


# --- a bag from before the flag-time topic --------------------------------------------------
@pytest.mark.graph
def test_a_bag_without_flag_times_says_they_are_not_recorded(recorded, capsys, tmp_path):
    """The onset estimate is reported, the flag delay is not invented."""
    bag = recorded["bag"]
    full = json.loads(json.dumps(analyze_metrics(bag)))
    assert full["flag_time_recorded"] is True
    assert [d is not None for d in full["flag_delay"]] == [False, True, True]
    old = tmp_path / "old"
    copy_bag(bag, old, lambda t, i, d: None if t == "/ftc_observers/fault_flag_time" else d)
    code = analyze.main([str(old), "--out", str(tmp_path / "out"), "--no-figures"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "| flag delay after T_f (s) | not recorded |" in out
    assert "| onset estimate after T_f (s) | – / " in out
    m = json.loads((tmp_path / "out" / "bag_metrics.json").read_text())["metrics"]
    assert m["flag_time_recorded"] is False and m["flag_delay"] is None
    assert m["onset_error"] == full["onset_error"]
    assert m["isolation_correct"] is True  # the paper fault on joints 2, 3: joint flags


def analyze_metrics(bag):
    from ftc_analysis import metrics

    return metrics.of_series(series_from_bag(bag))


# --- a torque fault, the robust method: isolation on the recorded actuator view -------------
@pytest.mark.graph
def test_a_torque_fault_is_judged_on_the_recorded_actuator_view(tmp_path, capsys):
    """``method: robust``, 20 N·m on actuator 2: the bag holds the actuator view, and the
    analysis judges isolation on it (actuator 2 alone: correct) rather than on the joint
    flags (joints 2 and 3)."""
    sets = (
        "ftc_observers.method=robust",
        "fault_injector.fault.shape=torque_bias",
        "fault_injector.fault.joints=[2]",
        "fault_injector.fault.magnitude=[0.0,20.0,0.0]",
    )
    args = ("--mode", "ftc", "--timeout", "120", "--no-analysis", "--set", *sets)
    record_run(tmp_path, "robust", 1.0, 0.7, args, timeout=280)
    bag = tmp_path / "bags" / "robust"
    s = series_from_bag(bag)
    assert s.info["fault_shape"] == "torque_bias" and s.info["fault_joints"] == [2]
    flag, onset = s.info["actuator_flag_time"], s.info["actuator_onset"]
    assert np.isnan(flag[0]) and np.isnan(flag[2]) and 0.7 <= onset[1] < flag[1] < 0.72
    counts = s.info["counts"]
    assert counts["/ftc_observers/torque_fault"] == 1001
    code = analyze.main([str(bag), "--out", str(tmp_path / "out"), "--no-figures"])
    out = capsys.readouterr().out
    assert code == 0, out
    m = json.loads((tmp_path / "out" / "bag_metrics.json").read_text())["metrics"]
    assert m["flagged_joints"] == [2, 3] and m["flagged_actuators"] == [2]
    assert m["isolation_view"] == "actuator" and m["isolation_correct"] is True
    assert m["isolation_truth"] == {"kind": "actuators", "set": [2]}
    assert (
        "| isolation | actuator flags [2], faulty actuators [2], false alarms []: correct |" in out
    )
    assert "| actuator flag delay after T_f (s) | – / 0.0" in out


# --- a garbage message ----------------------------------------------------------------------
@pytest.mark.graph
def test_a_garbage_message_is_skipped_and_counted(recorded, capsys, tmp_path):
    bag, at = recorded["bag"], 1.5
    garbage = {("/joint_states", int(at * 1000)), ("/diagnostics", 3)}
    damaged = tmp_path / "damaged"
    junk = b"\x00\x01\x00\x00" + b"\xff" * 13  # a CDR header, then a string length of 4 GB
    changed = copy_bag(bag, damaged, lambda t, i, d: junk if (t, i) in garbage else d)
    assert set(changed) == garbage

    s = series_from_bag(damaged)
    assert s.info["unreadable"]["/joint_states"]["count"] == 1
    assert s.info["unreadable"]["/diagnostics"]["count"] == 1
    assert "cannot decode" in s.info["unreadable"]["/joint_states"]["first"]["reason"]
    assert s.info["gaps"]["/joint_states"]["missing"] == 1
    expected = without_tick(series_from_bag(bag), at)
    for f in FIELDS:
        np.testing.assert_array_equal(np.asarray(getattr(s, f)), expected[f], err_msg=f)
    code = analyze.main([str(damaged), "--out", str(tmp_path / "out"), "--no-figures"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "unreadable: /joint_states: 1 messages skipped" in out
    assert "unreadable: /diagnostics: 1 messages skipped" in out
    js = json.loads((tmp_path / "out" / "bag_metrics.json").read_text())
    assert js["unreadable"]["/joint_states"]["count"] == 1


# --- a bad --replay -------------------------------------------------------------------------
@pytest.mark.graph
@pytest.mark.parametrize("item", ["alpha=-1", "no_such_parameter=3", "scheme=sideways", "alpha"])
def test_a_bad_replay_is_refused_before_the_bag_is_read(recorded, capsys, monkeypatch, item):
    def must_not_read(*args, **kwargs):
        raise AssertionError("the bag was read before --replay was checked")

    monkeypatch.setattr(bag_series, "read_bag", must_not_read)
    code = analyze.main([str(recorded["bag"]), "--no-figures", "--replay", item])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == ""
    name = item.partition("=")[0]
    assert captured.err.startswith("analyze_bag: ") and name in captured.err, captured.err


# --- disk errors ----------------------------------------------------------------------------
def failing_write(monkeypatch, code: int, after: int = 10):
    """Make BagWriter.write raise OSError(code) after ``after`` messages."""
    real = BagWriter.write
    calls = {"n": 0}

    def write(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > after:
            raise OSError(code, os.strerror(code))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(BagWriter, "write", write)


@pytest.mark.graph
@pytest.mark.parametrize(
    "code, words",
    [(errno.ENOSPC, "no space left on device (ENOSPC)"), (errno.EROFS, "read-only file system")],
)
def test_recover_on_a_full_or_read_only_disk_cleans_up(
    recorded, capsys, monkeypatch, tmp_path, code, words
):
    killed = tmp_path / "killed"
    copy_bag(recorded["bag"], killed, lambda t, i, d: d)
    (killed / "metadata.yaml").unlink()  # as a hard kill leaves it
    before = {p.name: p.read_bytes() for p in killed.iterdir()}
    failing_write(monkeypatch, code)
    assert bag_tools.main(["recover", str(killed)]) == EXIT_DISK == 5
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and str(killed) in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["killed"]  # no .recovering
    assert {p.name: p.read_bytes() for p in killed.iterdir()} == before
    # and with space again, the same bag recovers, its scenario attachment included
    monkeypatch.undo()
    assert bag_tools.main(["recover", str(killed)]) == 0
    assert bag_series.recorded_scenario(killed)[0] == recorded["scenario"].read_text()


def test_the_writer_process_reports_a_disk_error_in_one_line(monkeypatch, capsys, tmp_path):
    """The writer (bag_pipe.serve) on a full disk: one line naming the cause, exit code 5."""
    import io
    import struct

    from test_recorder import QOS, joint_state_cdr

    stream = io.BytesIO()
    blob = json.dumps(["/joint_states", "sensor_msgs/msg/JointState", QOS, None]).encode()
    stream.write(struct.pack("=cI", b"T", len(blob)) + blob)
    for k in range(100):
        data = joint_state_cdr(k)
        stream.write(struct.pack("=cHQQQI", b"M", 0, 10**9 + k, 0, 0, len(data)) + data)
    stream.seek(0)
    failing_write(monkeypatch, errno.ENOSPC, after=50)
    assert bag_pipe.serve(stream, tmp_path / "bag", "none") == EXIT_DISK
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"bag_pipe: {tmp_path / 'bag'}: disk error, recording stopped: ")
    assert "no space left on device (ENOSPC)" in line


def test_the_recorder_end_shows_why_its_writer_died(tmp_path):
    """A writer that cannot create its bag: BagPipe.hand_over raises WriterFailed with the
    writer's own line (what the recorder prints on stderr and puts on /diagnostics)."""
    (tmp_path / "file").write_text("")  # a file where the bag's parent directory should be
    pipe = bag_pipe.BagPipe(tmp_path / "file" / "bag")
    pipe.proc.wait(60)
    with pytest.raises(bag_pipe.WriterFailed) as err:
        pipe.hand_over()
    text = str(err.value)
    assert "exited with 5" in text and "disk error, recording stopped: " in text, text
    assert "not a directory (ENOTDIR)" in text, text
    assert pipe.close() == EXIT_DISK


def test_disk_error_cause_names_the_error():
    assert bagmod.disk_error_cause(OSError(errno.ENOSPC, "x", "f.mcap")) == (
        "no space left on device (ENOSPC): f.mcap"
    )
    assert bagmod.disk_error_cause(OSError(errno.EROFS, "x")) == "read-only file system (EROFS)"


def test_the_recorder_says_why_its_writer_failed_and_exits_5(executor, tmp_path, capfd):
    """A recorder node whose writer process fails: one line on stderr naming the cause,
    ERROR on /diagnostics, and SystemExit(5) out of the executor (the process's exit code)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.parameter import Parameter

    from ftc_recording.recorder_node import Recorder
    from ftc_ros import topics

    from rosutil import spin_until

    (tmp_path / "file").write_text("")
    rec = Recorder(
        context=executor.context,
        parameter_overrides=[Parameter("output", value=str(tmp_path / "file" / "bag"))],
    )
    probe = rclpy.create_node("probe", context=executor.context)
    reports = []
    probe.create_subscription(
        DiagnosticArray,
        topics.DIAGNOSTICS,
        lambda m: reports.extend(s for s in m.status if s.name == "recorder"),
        topics.DATA_QOS,
    )
    executor.add_node(probe)
    executor.add_node(rec)
    rec.bag.proc.wait(60)
    with pytest.raises(SystemExit) as stop:
        spin_until(executor, lambda: False, timeout=30, what="the recorder to give up")
    assert stop.value.code == EXIT_DISK == 5
    error = DiagnosticStatus.ERROR
    spin_until(executor, lambda: any(r.level == error for r in reports), what="an ERROR status")
    err = [r for r in reports if r.level == error][0]
    assert "bag writer failed" in err.message and "ENOTDIR" in err.message
    rec.close()
    lines = [ln for ln in capfd.readouterr().err.splitlines() if "recorder: " in ln]
    (line,) = [ln for ln in lines if "bag writer failed" in ln]
    assert (
        line.startswith("recorder: bag writer failed: the writer of ") and "exited with 5" in line
    )
    assert "disk error, recording stopped: not a directory (ENOTDIR)" in line


def test_figure_titles_name_the_modes_that_are_there():
    from ftc_analysis import figures

    assert figures.summary_title({"ftc": None}) == "tracking error (ftc)"
    assert figures.summary_title({"ctc": None}) == "tracking error (ctc)"
    both = figures.summary_title({"ctc_nn": None, "ftc": None})
    assert "ctc_nn" in both and "ftc" in both


@pytest.mark.graph
def test_a_message_with_a_garbage_stamp_is_skipped_not_a_tick(recorded, tmp_path):
    """A decodable measurement whose stamp is garbage (far off, or off the tick's phase)
    neither stretches the tick grid nor aborts the analysis: skipped and counted."""
    from ftc_recording.bag import typestore

    store = typestore()

    def restamp(data, sec, nanosec):
        msg = store.deserialize_cdr(bytes(data), "sensor_msgs/msg/JointState")
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        return bytes(store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))

    bad = {1200: (2_000_000_000, 0), 2200: (2, 200_000_123)}  # far future; off the phase
    damaged = tmp_path / "restamped"
    copy_bag(
        recorded["bag"],
        damaged,
        lambda t, i, d: restamp(d, *bad[i]) if t == "/joint_states" and i in bad else d,
    )
    s = series_from_bag(damaged)
    assert s.info["unreadable"]["/joint_states"]["count"] == 2
    assert "off the run's tick grid" in s.info["unreadable"]["/joint_states"]["first"]["reason"]
    assert s.info["grid_ticks"] == series_from_bag(recorded["bag"]).info["grid_ticks"]
    gap = s.info["gaps"]["/joint_states"]
    assert gap["missing"] == 2 and gap["first_missing_s"] == [
        pytest.approx(1.2),
        pytest.approx(2.2),
    ]
