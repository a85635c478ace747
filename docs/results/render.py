#!/usr/bin/env python3
"""Write docs/results/*.md (and the README's results table) from docs/results/data/*.json.

Every measured figure the docs show beyond BENCHMARKS.md is rendered here from a stored
result file, with the command that produced it beside each table, so that a document never
says more than a file holds and never drifts from it:

* ``data/campaign_<set>.json``: the summary of ``python -m ftc_campaign run <set>``
  (``results/campaign/<set>/summary.json``, without the confusion matrices and with the
  per-sensor rows of the groups left out), with the set's description;
* ``data/paper_<name>.json``: the ``metrics.json`` of ``python -m ftc_analysis.paper``
  (what ``make report`` writes to ``results/paper/``), one per configuration;
* ``data/diagnosis_eval.json``: what ``python bench/diagnosis_eval.py --cases
  sensors,actuator,large,oracle --json PATH`` wrote.

Usage::

    python docs/results/render.py            # write docs/results/*.md and README.md's table
    python docs/results/render.py --check    # exit 1 if a rendered file is out of date
    python docs/results/render.py --store-campaign standard [SUMMARY]   # default: results/...
    python docs/results/render.py --store-paper robust results/paper/metrics.json
    python docs/results/render.py --store-diagnosis diagnosis_eval.json   # bench/diagnosis_eval.py

``--store-*`` copies a new result into ``data/`` (then render).  It reads JSON (and, for
``--store-campaign``, the set's YAML) only: no ROS, no numpy.
"""

from __future__ import annotations

import argparse
import json
import re
import shlex
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
DATA = HERE / "data"
README = ROOT / "README.md"

#: Campaign sets in the order of docs/results/campaigns.md, each with what its stored
#: summary was produced with (the local cluster of a 2-core machine).
CAMPAIGN_SETS = (
    "standard",
    "fault_free",
    "families",
    "trajectories",
    "arms",
    "arms_tiny",
    "smoke",
    "paper",
    "model_error",
    "model_error_fault_free",
    "model_error_identified",
    "plants",
)
WORKERS = 2

#: Paper-scenario configurations: name, title, command (as run, without ``--out``).
PAPER_RUNS = {
    "robust": (
        "The paper's scenario with the default diagnosis (`method: robust`)",
        "python -m ftc_analysis.paper --no-figures",
    ),
    "paper": (
        "The paper's scenario with the paper's method (`method: paper`)",
        "python -m ftc_analysis.paper --no-figures --set ftc_observers.method=paper",
    ),
}
ARMS = ("puma560", "ur5", "panda")
for _arm in ARMS:
    for _m in ("paper", "robust"):
        PAPER_RUNS[f"{_arm}_{_m}"] = (
            f"{_arm}, `method: {_m}`",
            f"python -m ftc_analysis.paper --scenario src/ftc_analysis/scenarios/"
            f"{_arm}_scenario.yaml --modes ftc --no-figures --set ftc_observers.method={_m}",
        )

#: The metrics of a paper run that the tables show (the rest of metrics.json is dropped).
PAPER_KEYS = (
    "observer_method",
    "onset_s",
    "rms_error_pre",
    "rms_error_post",
    "rms_velocity_error",
    "rms_uncertainty_error_pre",
    "rms_uncertainty_pre",
    "rel_uncertainty_error_learning",
    "rel_uncertainty_error_frozen",
    "rms_fault_error_post",
    "onset_error",
    "flag_delay",
    "faulty_joints",
    "flagged_joints",
    "false_alarm_joints",
    "isolation_correct",
)

MARK_BEGIN = "<!-- results/render.py: begin (python docs/results/render.py) -->"
MARK_END = "<!-- results/render.py: end -->"


# ---------------------------------------------------------------- formatting


def g3(x) -> str:
    """Three significant digits, '–' for none."""
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return f"{x:,}"
    return f"{x:.3g}"


def ms(x) -> str:
    return "–" if x is None else f"{1000 * x:.3g}"


def joints(values, fmt=g3) -> str:
    return " / ".join(fmt(v) for v in values)


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(r) + " |" for r in rows]


def load(name: str) -> dict | None:
    path = DATA / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


#: The methods in the order of every table: the default first, then the paper's.
METHOD_ORDER = ("robust", "paper_explicit", "paper_implicit", "momentum_tuned", "momentum")


def ordered(methods: dict) -> dict:
    keys = [m for m in METHOD_ORDER if m in methods] + [
        m for m in methods if m not in METHOD_ORDER
    ]
    return {m: methods[m] for m in keys}


def campaign_command(set_name: str) -> str:
    return f"python -m ftc_campaign run {set_name} --workers {WORKERS}"


# ---------------------------------------------------------------- campaigns


def fa_cell(s: dict) -> str:
    """False alarms per fault-free hour (95 % upper bound; hours at risk)."""
    return (
        f"{g3(s['false_alarms_per_hour'])} "
        f"({g3(s['false_alarms_per_hour_upper95'])}; {g3(s['fault_free_hours'])})"
    )


def delay_cell(d: dict) -> str:
    return f"{ms(d.get('p50'))} / {ms(d.get('p95'))}"


def method_rows(methods: dict, sensors=True) -> list[list[str]]:
    rows = []
    for m, per in ordered(methods).items():
        for sc, s in per.items():
            if sc != "all" and not sensors:
                continue
            big = s.get("abrupt_faults_of_2_rad_s2_or_more", {})
            rows.append(
                [
                    f"`{m}`",
                    sc,
                    f"{s['runs']:,}",
                    g3(s["detection_rate"]),
                    g3(s["isolation_accuracy"]),
                    fa_cell(s),
                    delay_cell(s["flag_delay_s"]),
                    f"{g3(big.get('detection_rate'))} / {g3(big.get('isolation_accuracy'))}"
                    f" ({big.get('runs', 0):,})",
                ]
            )
    return rows


METHOD_HEADER = [
    "method",
    "sensor",
    "runs",
    "detection rate",
    "isolation accuracy",
    "false alarms / h (95 % upper bound; fault-free h)",
    "flag delay p50 / p95 (ms)",
    "faults ≥ 2 rad/s²: detected / isolated (runs)",
]


def size_table(methods: dict) -> list[str]:
    meths = list(ordered(methods))
    bins = methods[meths[0]]["all"]["by_fault_size"]
    rows = []
    for i, b in enumerate(bins):
        lo, hi = b["peak_rad_s2"]
        label = f"≥ {g3(lo)}" if hi is None else f"[{g3(lo)}, {g3(hi)})"
        cells = [label]
        for m in meths:
            x = methods[m]["all"]["by_fault_size"][i]
            cells.append(
                f"{g3(x['detection_rate'])} / {g3(x['isolation_accuracy'])} ({x['runs']:,})"
            )
        rows.append(cells)
    abrupt = ["≥ 2, abrupt: flag delay p50 / p95 (ms)"]
    for m in meths:
        x = methods[m]["all"]["abrupt_faults_of_2_rad_s2_or_more"]
        abrupt.append(delay_cell(x["abrupt_flag_delay_s"]))
    rows.append(abrupt)
    return table(["fault peak (rad/s²)"] + [f"`{m}`" for m in meths], rows)


def class_table(methods: dict) -> list[str]:
    meths = list(ordered(methods))
    classes = list(methods[meths[0]]["all"]["per_class"])
    rows = []
    for c in classes:
        cells = [c]
        for m in meths:
            x = methods[m]["all"]["per_class"].get(c)
            cells.append(
                "–"
                if x is None
                else f"{g3(x['detection_rate'])} / {g3(x['isolation_accuracy'])} ({x['runs']:,})"
            )
        rows.append(cells)
    return table(["fault class"] + [f"`{m}`" for m in meths], rows)


GROUP_KEYS = {"model_errors": "model error", "plants": "plant", "robots": "arm"}


def campaign_section(name: str, doc: dict) -> list[str]:
    s = doc["summary"]
    lines = [
        f"## `{name}`",
        "",
        doc.get("description", "").strip(),
        "",
        f"`{doc['command']}` ({s['runs']:,} runs; stored:"
        f" `docs/results/data/campaign_{name}.json`,"
        f" from `{doc['source']}`).  Runs with saturated torque: {s['saturated_runs']};"
        f" diverged: {s['diverged_runs']}.",
        "",
    ]
    lines += table(METHOD_HEADER, method_rows(s["methods"]))
    lines += [
        "",
        "Detection rate / isolation accuracy (runs) by the true fault's peak acceleration"
        " (all sensors):",
        "",
    ]
    lines += size_table(s["methods"])
    lines += ["", "Detection rate / isolation accuracy (runs) per fault class (all sensors):", ""]
    lines += class_table(s["methods"])
    for key, label in GROUP_KEYS.items():
        groups = s.get(key)
        if not groups:
            continue
        lines += ["", f"Per {label} (all sensors):", ""]
        rows = []
        for gname, methods in groups.items():
            for r in method_rows(methods, sensors=False):
                rows.append([f"`{gname}`"] + [r[0]] + r[2:])
        hdr = [label] + [METHOD_HEADER[0]] + METHOD_HEADER[2:]
        lines += table(hdr, rows)
    lines.append("")
    return lines


def not_the_model_table(docs: dict) -> list[str] | None:
    """The plants that are not the model, across the model_error, model_error_identified
    and plants sets: faults of 2 rad/s² or more, false alarms over every fault-free run."""
    me, mi, pl = (docs.get(k) for k in ("model_error", "model_error_identified", "plants"))
    if not (me and mi and pl):
        return None
    picks = [
        ("nominal", "nominal", "robust", "model_error", me["summary"]["model_errors"]["ideal"]),
        ("typical, a draw per run", "the preset's population", "robust", "model_error",
         me["summary"]["model_errors"]["typical"]),
        ("typical, eight arms", "each arm's own", "robust", "model_error_identified",
         mi["summary"]["methods"]),
        ("typical, a draw per run", "the preset's population", "momentum_tuned", "model_error",
         me["summary"]["model_errors"]["typical"]),
        ("typical, eight arms", "each arm's own", "momentum_tuned", "model_error_identified",
         mi["summary"]["methods"]),
        ("typical, a draw per run", "(none)", "momentum", "model_error",
         me["summary"]["model_errors"]["typical"]),
        ("MuJoCo", "identified on it", "robust", "plants", pl["summary"]["plants"]["mujoco"]),
    ]  # fmt: skip
    rows = []
    for plant, design, m, set_name, methods in picks:
        s = methods[m]["all"]
        big = s["abrupt_faults_of_2_rad_s2_or_more"]
        rows.append(
            [
                plant,
                design,
                f"`{m}`",
                f"`{set_name}`",
                f"{g3(big['detection_rate'])} / {g3(big['isolation_accuracy'])} ({big['runs']:,})",
                fa_cell(s),
                delay_cell(big["abrupt_flag_delay_s"]),
            ]
        )
    hdr = [
        "plant",
        "robust design",
        "method",
        "set",
        "faults ≥ 2 rad/s²: detected / isolated (runs)",
        "false alarms / h (95 % upper bound; h)",
        "abrupt, ≥ 2 rad/s²: flag delay p50 / p95 (ms)",
    ]
    return table(hdr, rows)


def render_campaigns() -> str:
    docs = {k: load(f"campaign_{k}") for k in CAMPAIGN_SETS}
    present = [k for k in CAMPAIGN_SETS if docs[k]]
    lines = [
        "# Campaign results",
        "",
        "Rendered by `python docs/results/render.py` from `docs/results/data/campaign_<set>.json`"
        " (do not edit by hand).  Each set's figures are what the command beside it wrote to"
        " `results/campaign/<set>/summary.json`; its `report.md` holds the same and more."
        "  Methods: [src/ftc_campaign/README.md](../../src/ftc_campaign/README.md).",
        "",
        "Sets stored: " + ", ".join(f"[`{k}`](#{k})" for k in present) + ".",
        "",
    ]
    nm = not_the_model_table(docs)
    if nm:
        lines += [
            "## Plants that are not the model",
            "",
            "From the `model_error`, `model_error_identified` and `plants` sets below.",
            "",
        ]
        lines += nm + [""]
    for k in present:
        lines += campaign_section(k, docs[k])
    return "\n".join(lines).rstrip() + "\n"


# ---------------------------------------------------------------- paper scenario


def isolation(m: dict) -> str:
    verdict = "correct" if m["isolation_correct"] else "wrong"
    return (
        f"flagged {m['flagged_joints']}, faulty {m['faulty_joints']}, "
        f"false alarms {m['false_alarm_joints']}: {verdict}"
    )


PAPER_ROWS = (
    ("tracking RMS error before the fault (rad)", "rms_error_pre"),
    ("tracking RMS error, fault active (rad)", "rms_error_post"),
    ("velocity estimate RMS error (rad/s)", "rms_velocity_error"),
    ("NN uncertainty RMS error, before the fault (rad/s²)", "rms_uncertainty_error_pre"),
    ("NN error / RMS Δ while learning", "rel_uncertainty_error_learning"),
    ("NN error / RMS Δ frozen, until the fault", "rel_uncertainty_error_frozen"),
    ("fault estimate RMS error, fault active (rad/s²)", "rms_fault_error_post"),
    ("onset estimate after T_f (s)", "onset_error"),
    ("flag delay after T_f (s)", "flag_delay"),
)


def mode_table(doc: dict) -> list[str]:
    modes = [m for m in ("ctc", "ctc_nn", "ftc") if m in doc["modes"]]
    rows = []
    for label, key in PAPER_ROWS:
        vals = [doc["modes"][m].get(key) for m in modes]
        if all(v is None or all(x is None for x in v) for v in vals):
            continue
        rows.append([label] + [joints(v) for v in vals])
    rows.append(["isolation"] + [isolation(doc["modes"][m]) for m in modes])
    names = {"ctc": "`ctc` (τ0)", "ctc_nn": "`ctc_nn` (τ0 + τu)", "ftc": "`ftc` (τ0 + τu + τf)"}
    return table(["joints 1 / 2 / 3"] + [names[m] for m in modes], rows)


def ratio_line(doc: dict) -> str:
    a, b = doc["modes"]["ftc"]["rms_error_post"], doc["modes"]["ctc_nn"]["rms_error_post"]
    return (
        f"With the fault active, `ftc`'s tracking error is {100 * a[1] / b[1]:.2g} % (joint 2)"
        f" and {100 * a[2] / b[2]:.2g} % (joint 3) of `ctc_nn`'s."
    )


def arms_table(docs: dict) -> list[str]:
    rows = []
    for arm in ARMS:
        for meth in ("paper", "robust"):
            d = docs.get(f"{arm}_{meth}")
            if not d:
                continue
            m = d["modes"]["ftc"]
            n = len(m["rms_error_pre"])
            fd = [
                "before the fault" if d is not None and d < 0 else ms(d) for d in m["flag_delay"]
            ]
            rows.append(
                [
                    f"{arm} ({n})",
                    f"`{meth}`",
                    g3(max(m["rms_error_pre"])),
                    f"{fd[1]} / {fd[2]}",
                    ", ".join(map(str, m["false_alarm_joints"])) or "none",
                ]
            )
    hdr = [
        "arm (joints)",
        "method",
        "tracking RMS before the fault, worst joint (rad)",
        "flag delay joint 2 / 3 (ms)",
        "false alarms (joints)",
    ]
    return table(hdr, rows) if rows else []


def render_paper() -> str:
    docs = {k: load(f"paper_{k}") for k in PAPER_RUNS}
    lines = [
        "# The paper's scenario",
        "",
        "Rendered by `python docs/results/render.py` from `docs/results/data/paper_<name>.json`"
        " (do not edit by hand): the `metrics.json` that `python -m ftc_analysis.paper` writes"
        " (`make report` runs it, into `results/paper/`).  Fault φ = [0, 6, 4 sin t] rad/s² on"
        " joints 2 and 3 from T_f = 10 s; \"before\" is [1 s, 10 s), \"fault active\""
        " [11 s, 20 s].  Where the default departs from the paper's method and why:"
        " [src/ftc_observers/README.md](../../src/ftc_observers/README.md).",
        "",
    ]
    for key in ("robust", "paper"):
        d = docs.get(key)
        if not d:
            continue
        title, cmd = PAPER_RUNS[key]
        lines += [f"## {title}", "", f"`{cmd}` (stored: `docs/results/data/paper_{key}.json`)", ""]
        lines += mode_table(d)
        lines += ["", ratio_line(d), ""]
    at = arms_table(docs)
    if at:
        lines += [
            "## Other arms",
            "",
            "Each shipped arm's paper-like scenario, mode `ftc`: `python -m ftc_analysis.paper"
            " --scenario src/ftc_analysis/scenarios/<robot>_scenario.yaml --modes ftc"
            " --no-figures --set ftc_observers.method=<method>` (stored:"
            " `docs/results/data/paper_<robot>_<method>.json`).",
            "",
        ]
        lines += at + [""]
    return "\n".join(lines).rstrip() + "\n"


# ---------------------------------------------------------------- diagnosis under real sensors

#: The cases of bench/diagnosis_eval.py stored in data/diagnosis_eval.json.
DIAG_COMMAND = "python bench/diagnosis_eval.py --cases sensors,actuator,large,oracle --json PATH"
SENSORS = {
    "none": "noise-free",
    "quant": "quantization 2.5e-5 rad",
    "noise": "noise 1e-5 rad",
    "puma560": "`puma560_encoder`",
}


def flags(r: dict) -> str:
    """The flag delays of joints 2 and 3 (ms), and joint 1 if it was flagged."""
    f = r["flag"]
    text = f"{ms(f[1])} / {ms(f[2])}"
    return text + (f" (joint 1: {ms(f[0])})" if f[0] is not None else "")


def act_flags(r: dict) -> str:
    got = [f"{i + 1} at {ms(v)} ms" for i, v in enumerate(r["act_flag"]) if v is not None]
    return ", ".join(got) or "none"


def render_diagnosis() -> str | None:
    doc = load("diagnosis_eval")
    if not doc:
        return None
    rows = doc["rows"]
    lines = [
        "# Diagnosis under real sensors and faults",
        "",
        "Rendered by `python docs/results/render.py` from `docs/results/data/diagnosis_eval.json`"
        f" (do not edit by hand), which `{doc['command']}` wrote: headless runs of the cores"
        " with the paper scenario file, the paper's fault (φ = [0, 6, 4 sin t] rad/s² on"
        " joints 2 and 3) at T_f = 10 s unless stated.  The flag delay is when the alarm was"
        " raised after T_f, the onset estimate the diagnosis' date of the fault minus T_f;"
        " the fault estimate error is the RMS of φ̂ − φ from T_f + 1 s; tracking is the RMS of"
        " q_d − q over [1 s, T_f) (before) and from T_f + 1 s (after).  The cases:"
        " `bench/diagnosis_eval.py`'s docstring; the methods:"
        " [docs/observers.md](../observers.md).",
        "",
        "## Sensors (`sensors` case)",
        "",
    ]
    body = []
    for _case, sensor, method, mode, r in (x for x in rows if x[0] == "sensors"):
        body.append(
            [
                SENSORS.get(sensor, sensor),
                f"`{method}`",
                f"`{mode}`",
                flags(r),
                f"{ms(r['onset'][1])} / {ms(r['onset'][2])}",
                joints(r["phi_err"]),
                joints(r["trk_pre"]),
                joints(r["trk_post"]),
                g3(r["alarm_before_Tf"]),
            ]
        )
    hdr = [
        "sensor",
        "method",
        "mode",
        "flag delay j2 / j3 (ms)",
        "onset estimate j2 / j3 (ms)",
        "fault estimate error (rad/s²)",
        "tracking before (rad)",
        "tracking after (rad)",
        "alarm before T_f",
    ]
    lines += table(hdr, body)
    lines += ["", "## Actuator faults on actuator 2 (`actuator` case, quantization)", ""]
    body = [
        [str(sensor), f"`{method}`", flags(r), act_flags(r)]
        for case, sensor, method, mode, r in (x for x in rows if x[0] == "actuator")
    ]
    lines += table(
        ["fault", "method", "joint view: flag delay j2 / j3 (ms)", "actuator view"], body
    )
    lines += ["", "## Large constant faults on joint 2 (`large` case, quantization)", ""]
    body = [
        [
            f"{g3(size)} rad/s²",
            f"`{method}`",
            ms(r["flag"][1]),
            g3(r["max_trk"]),
            g3(r["diverged"]),
        ]
        for case, size, method, mode, r in (x for x in rows if x[0] == "large")
    ]
    lines += table(
        ["fault", "method", "flag delay j2 (ms)", "largest tracking error (rad)", "diverged"], body
    )
    lines += [
        "",
        "## The baselines with an exact observer (`oracle` case, noise-free)",
        "",
        "`oracle`: the controller fed the simulator's velocity and Δ (evaluation only).",
        "",
    ]
    body = [
        [
            f"`{mode}`",
            f"`{method}`",
            joints(r["trk_pre"], lambda v: f"{v:.5g}"),
            joints(r["trk_post"], lambda v: f"{v:.5g}"),
            joints(r["max"], lambda v: f"{v:.5g}"),
        ]
        for case, mode, method, r in (x for x in rows if x[0] == "oracle")
    ]
    lines += table(
        ["mode", "observer", "tracking before (rad)", "with the fault (rad)", "largest (rad)"],
        body,
    )
    return "\n".join(lines).rstrip() + "\n"


def store_diagnosis(source: Path) -> Path:
    """bench/diagnosis_eval.py's --json output (NaN: none) as data/diagnosis_eval.json."""
    rows = json.loads(source.read_text())
    cases = sorted({r[0] for r in rows})
    if cases != ["actuator", "large", "oracle", "sensors"]:
        raise SystemExit(f"--store-diagnosis: cases {cases}; run `{DIAG_COMMAND}`")

    def clean(x):
        if isinstance(x, float) and x != x:
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list):
            return [clean(v) for v in x]
        return x

    doc = {"command": DIAG_COMMAND, "rows": clean(rows)}
    out = DATA / "diagnosis_eval.json"
    out.write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n")
    return out


# ---------------------------------------------------------------- the README's table


def render_glance() -> str | None:
    doc = load("campaign_standard")
    if not doc:
        return None
    s = doc["summary"]
    rows = []
    for m, per in ordered(s["methods"]).items():
        a = per["all"]
        big = a["abrupt_faults_of_2_rad_s2_or_more"]
        rows.append(
            [
                f"`{m}`",
                g3(a["detection_rate"]),
                g3(a["isolation_accuracy"]),
                g3(big["detection_rate"]),
                f"{g3(a['false_alarms_per_hour'])} ({g3(a['fault_free_hours'])} h)",
                delay_cell(big["abrupt_flag_delay_s"]),
            ]
        )
    hdr = [
        "method",
        "detection rate",
        "isolation accuracy",
        "detected, faults ≥ 2 rad/s²",
        "false alarms / h (fault-free h)",
        "flag delay, abrupt ≥ 2 rad/s², p50 / p95 (ms)",
    ]
    lines = [
        MARK_BEGIN,
        f"`{doc['command']}`: {s['runs']:,} runs of every fault class under noise-free,"
        " quantized and noisy sensors"
        " ([docs/results/campaigns.md](docs/results/campaigns.md#standard)):",
        "",
    ]
    return "\n".join(lines + table(hdr, rows) + [MARK_END])


def readme_text(current: str) -> str:
    block = render_glance()
    if block is None or MARK_BEGIN not in current:
        return current
    pattern = re.compile(re.escape(MARK_BEGIN) + r".*?" + re.escape(MARK_END), re.DOTALL)
    return pattern.sub(lambda _: block, current, count=1)


# ---------------------------------------------------------------- storing results


def trim(x):
    """A summary without what no table shows (confusion matrices)."""
    if isinstance(x, dict):
        return {k: trim(v) for k, v in x.items() if k != "confusion"}
    if isinstance(x, list):
        return [trim(v) for v in x]
    return x


def store_campaign(set_name: str, source: Path) -> Path:
    summary = trim(json.loads(source.read_text()))
    for key in GROUP_KEYS:  # the groups' per-sensor rows: report.md has them
        for methods in summary.get(key, {}).values():
            for m in methods:
                methods[m] = {"all": methods[m]["all"]}
    description = ""
    set_file = ROOT / "src" / "ftc_campaign" / "sets" / f"{set_name}.yaml"
    if set_file.exists():
        m = re.search(r"^description:\s*(.*(?:\n[ \t]+.*)*)", set_file.read_text(), re.M)
        if m:
            description = " ".join(m.group(1).split()).strip("\"'>| ")
    doc = {
        "command": campaign_command(set_name),
        "source": f"results/campaign/{set_name}/summary.json",
        "description": description,
        "summary": summary,
    }
    out = DATA / f"campaign_{set_name}.json"
    out.write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n")
    return out


def store_paper(name: str, source: Path) -> Path:
    if name not in PAPER_RUNS:
        raise SystemExit(f"--store-paper: unknown name {name!r}; known: {', '.join(PAPER_RUNS)}")
    data = json.loads(source.read_text())
    words = shlex.split(data["command"])
    cmd = PAPER_RUNS[name][1]
    # The run must be the configuration it is stored as (output directory aside).
    want = [w for w in shlex.split(cmd)]
    got = []
    skip = False
    for w in words:
        if skip:
            skip = False
        elif w == "--out":
            skip = True
        else:
            got.append(Path(w).relative_to(ROOT).as_posix() if w.startswith(str(ROOT)) else w)
    if got != want:
        raise SystemExit(f"--store-paper {name}: the run was `{' '.join(got)}`, not `{cmd}`")
    modes = {m: {k: v.get(k) for k in PAPER_KEYS} for m, v in data["modes"].items()}
    doc = {"command": cmd, "modes": modes}
    out = DATA / f"paper_{name}.json"
    out.write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n")
    return out


# ---------------------------------------------------------------- main


def outputs(out_dir: Path, readme: Path) -> dict[Path, str]:
    files = {
        out_dir / "campaigns.md": render_campaigns(),
        out_dir / "paper.md": render_paper(),
    }
    diagnosis = render_diagnosis()
    if diagnosis:
        files[out_dir / "diagnosis.md"] = diagnosis
    if readme.exists():
        files[readme] = readme_text(readme.read_text())
    return files


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a file is out of date")
    ap.add_argument("--out-dir", type=Path, default=HERE, help="where the .md files go")
    ap.add_argument("--readme", type=Path, default=README, help="README with the marked table")
    ap.add_argument("--store-campaign", nargs="+", metavar=("SET", "SUMMARY"))
    ap.add_argument("--store-paper", nargs=2, metavar=("NAME", "METRICS"))
    ap.add_argument("--store-diagnosis", metavar="JSON", type=Path)
    args = ap.parse_args(argv)
    if args.store_campaign:
        set_name = args.store_campaign[0]
        src = Path(
            args.store_campaign[1]
            if len(args.store_campaign) > 1
            else f"results/campaign/{set_name}/summary.json"
        )
        print(f"wrote {store_campaign(set_name, src)}")
        return 0
    if args.store_diagnosis:
        print(f"wrote {store_diagnosis(args.store_diagnosis)}")
        return 0
    if args.store_paper:
        print(f"wrote {store_paper(args.store_paper[0], Path(args.store_paper[1]))}")
        return 0
    stale = []
    for path, text in outputs(args.out_dir, args.readme).items():
        old = path.read_text() if path.exists() else None
        if old == text:
            continue
        if args.check:
            stale.append(path)
        else:
            path.write_text(text)
            print(f"wrote {path}")
    if stale:
        names = ", ".join(str(p) for p in stale)
        print(f"stale: {names}; run python docs/results/render.py", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
