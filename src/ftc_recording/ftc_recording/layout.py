"""The Foxglove layout of an arm: the shipped PUMA layout with its per-joint panels for n joints.

    python -m ftc_recording.layout --robot panda [--fault-joints 2 3] [--out FILE] [--check]

The layout ``docs/foxglove/ftc_puma560_3dof.json`` (the paper preset) is the template: a 3D
panel with the true, reference and measured arms drawn from ``/robot_description`` and
``/tf`` (``puma560_description.state_publisher``, any arm), the tracking error per joint, the
fault estimate against the truth on the fault's joints, the diagnosis flags and the command
torque.  For another arm the per-joint panels get one path per joint of the robot, the fault
panels the joints ``--fault-joints`` (default the scenario's paper fault, 2 and 3) and the
camera the arm's reach.  Writes ``docs/foxglove/ftc_<robot>.json`` (``--out``); ``--check``
exits 1 if that file differs from what it would write (a test runs it for every shipped
arm, so the layouts cannot drift from the template).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from pathlib import Path

from ftc_common.exit_codes import EXIT_FAILED, EXIT_OK, EXIT_USAGE

LAYOUTS = Path(__file__).resolve().parents[3] / "docs" / "foxglove"
TEMPLATE = "ftc_puma560_3dof.json"


def _joint_paths(template: list, n: int) -> list:
    """``template``'s per-joint paths (``...[0]``, label ``... 1``) for joints 1..n."""
    first = template[0]
    out = []
    for i in range(n):
        p = dict(first)
        p["value"] = first["value"].replace("[0]", f"[{i}]")
        p["label"] = first["label"].replace("1", str(i + 1))
        out.append(p)
    return out


def layout_for(template: dict, robot, fault_joints=(2, 3)) -> dict:
    """The layout of ``robot`` (an ``arm_model.robot.Robot``) from the PUMA ``template``."""
    import numpy as np

    from arm_model import kernels as kn

    n = robot.n
    d = copy.deepcopy(template)
    cfg = d["configById"]
    three_d = cfg.pop("3D!puma560")
    reach = float(np.linalg.norm(kn.forward_kinematics(robot.model, np.zeros(n))[-1][:3, 3]))
    three_d["cameraState"]["distance"] = round(max(2.0, 3.0 * reach), 1)
    three_d["cameraState"]["target"] = [0, 0, round(0.5 * reach, 2)]
    for key in ("Plot!trackingerror", "Plot!torque"):
        cfg[key]["paths"] = _joint_paths(cfg[key]["paths"], n)
    diag = cfg["StateTransitions!diagnosis"]["paths"]
    diag[:] = _joint_paths([p for p in diag if "[0]" in p["value"]], n) + [
        p for p in diag if "[" not in p["value"]
    ]
    fault = [cfg.pop("Plot!fault2"), cfg.pop("Plot!fault3")][0]
    cfg[f"3D!{robot.name}"] = three_d
    panels = []
    for j in fault_joints:
        if not 1 <= j <= n:
            raise ValueError(f"--fault-joints: joint {j} is not a joint of {robot.name} (1..{n})")
        p = copy.deepcopy(fault)
        for path in p["paths"]:
            path["value"] = path["value"].replace("[1]", f"[{j - 1}]")
            path["label"] = path["label"].replace("2", str(j))
        p["foxglovePanelTitle"] = p["foxglovePanelTitle"].replace("joint 2", f"joint {j}")
        cfg[f"Plot!fault{j}"] = p
        panels.append(f"Plot!fault{j}")
    tree = d["layout"]
    tree["first"] = f"3D!{robot.name}"
    row = panels[0] if len(panels) == 1 else _row(panels)
    tree["second"]["first"]["second"] = row
    return d


def _row(panels: list):
    if len(panels) == 1:
        return panels[0]
    return {
        "direction": "row",
        "first": panels[0],
        "second": _row(panels[1:]),
        "splitPercentage": round(100.0 / len(panels)),
    }


def render(layout: dict) -> str:
    return json.dumps(layout, indent=2, ensure_ascii=False) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="layout", description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", required=True, help="arm_model robot (shipped name or path)")
    ap.add_argument("--fault-joints", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--out", default=None, help="default docs/foxglove/ftc_<robot>.json")
    ap.add_argument("--check", action="store_true", help="exit 1 if --out is not up to date")
    a = ap.parse_args(argv)
    from arm_model.robot import load_robot

    try:
        robot = load_robot(a.robot)
        template = (LAYOUTS / TEMPLATE).read_text()
        if f"ftc_{robot.name}.json" == TEMPLATE:  # the preset's layout is the template
            text = template
        else:
            text = render(layout_for(json.loads(template), robot, a.fault_joints))
    except (ValueError, OSError) as err:
        print(f"layout: {err}", file=sys.stderr)
        return EXIT_USAGE
    out = Path(a.out) if a.out else LAYOUTS / f"ftc_{robot.name}.json"
    if a.check:
        same = out.is_file() and out.read_text() == text
        print(f"{out}: {'up to date' if same else 'stale (run without --check)'}")
        return EXIT_OK if same else EXIT_FAILED
    out.write_text(text)
    print(f"wrote {out} ({robot.name}, {robot.n} joints)")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
