"""Figures answering the paper's Figs. 2-5, plus the velocity estimate (matplotlib, PNG).

Each function takes :class:`ftc_analysis.headless.Series` objects (anything with their
fields: plain arrays) and writes one PNG; :func:`write_all` writes them all.

* ``fig2_uncertainty.png``: the true uncertainty Delta (eq. 3) and the NN output Delta_hat
  (paper Fig. 2);
* ``fig3_joints_ctc_nn.png``: joint angles and tracking error under the fault without
  fault compensation, tau = tau0 + tau_u (Fig. 3);
* ``fig4_fault_estimate.png``: fault estimate phi_hat = filtered EOI against the true
  fault, with the diagnosis' onset estimate and, where the run has it, its flag time
  (Fig. 4);
* ``fig5_joints_ftc.png``: the same with fault compensation, tau0 + tau_u + tau_f (Fig. 5);
* ``fig_velocity.png``: velocity estimate x2_hat of the super-twisting observer;
* ``fig_tracking_error.png``: |q_d - q| of the three modes on a log scale;

Every per-joint figure has one subplot row per joint, as many as the arrays have columns
(N x n for an arm of n joints; the PUMA preset's 3): the figure grows with n so that seven
joints stay readable.
* ``fig_summary.png``: the result in one picture (README): tracking error of ``ctc_nn``
  and ``ftc`` on the faulty joints, and the fault estimate against the true fault.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

DPI = 110
#: Height (inches) of a figure of up to three joint rows, and of each row beyond.
HEIGHT, ROW_HEIGHT = 7.0, 1.9


def _n(x) -> int:
    """The number of joints of an (N, n) array."""
    return np.asarray(x).shape[1]


def _joint(i: int) -> str:
    return f"joint {i + 1}"


def _height(n: int) -> float:
    """Figure height for n joint rows: the 3-joint layout's up to 3, ROW_HEIGHT a row beyond."""
    return HEIGHT if n <= 3 else ROW_HEIGHT * n


def _rows(n: int, cols: int, width: float):
    """A figure of n joint rows (shared t axis); the axes as an (n, cols) array."""
    fig, axes = plt.subplots(n, cols, figsize=(width, _height(n)), sharex=True, squeeze=False)
    return fig, axes


def _onset(ax, s):
    if np.isfinite(s.fault_onset):
        ax.axvline(s.fault_onset, color="0.5", ls=":", lw=1)


def _save(fig, path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return Path(path)


def learning_span(s):
    """(first, end) of the NN learning phase (s): s.learning[k] is True when eq. 10-11 run
    over [t_k, t_{k+1}], so the span ends one tick after the last True sample; None if the
    run did not learn (weights loaded, or learning off)."""
    idx = np.flatnonzero(np.asarray(s.learning, dtype=bool))
    if not len(idx):
        return None
    dt = float(s.t[1] - s.t[0]) if len(s.t) > 1 else 0.0
    return float(s.t[idx[0]]), float(s.t[idx[-1]]) + dt


def uncertainty(s, path, note: str = "") -> Path:
    fig, axes = _rows(_n(s.delta), 1, 8)
    axes = axes[:, 0]
    span = learning_span(s)
    for i, ax in enumerate(axes):
        ax.plot(s.t, s.delta[:, i], "k", lw=1.2, label=f"uncertainty {i + 1} (true)")
        ax.plot(s.t, s.delta_hat[:, i], "r--", lw=1.0, label=f"NN output {i + 1}")
        ax.set_ylabel(f"{_joint(i)} (rad/s²)")
        if span:
            ax.axvspan(*span, color="tab:blue", alpha=0.07)
        _onset(ax, s)
        ax.legend(loc="upper right", fontsize=8)
    what = (
        f"shaded: NN learning {span[0]:g}–{span[1]:g} s, frozen after"
        if span
        else "NN frozen throughout"
    )
    axes[0].set_title(
        f"Fig. 2: uncertainty Δ and NN estimate Δ̂ ({s.mode}{note}; {what})", fontsize=9
    )
    axes[-1].set_xlabel("t (s)")
    return _save(fig, path)


def _with_error(s, path, ref, value, error, unit, labels, titles, title=None) -> Path:
    """n x 2 figure: per joint, ``ref`` (solid) and ``value`` (dashed) left, ``error`` right."""
    n = _n(ref)
    fig, axes = _rows(n, 2, 11)
    for i in range(n):
        a, b = axes[i]
        a.plot(s.t, ref[:, i], "k", lw=1.2, label=labels[0])
        a.plot(s.t, value[:, i], "r--", lw=1.0, label=labels[1])
        a.set_ylabel(f"{_joint(i)} ({unit})")
        b.plot(s.t, error[:, i], "b", lw=1.0)
        b.set_ylabel(f"error {i + 1} ({unit})")
        for ax in (a, b):
            _onset(ax, s)
        a.legend(loc="upper right", fontsize=8)
    axes[0, 0].set_title(titles[0])
    axes[0, 1].set_title(titles[1])
    axes[-1, 0].set_xlabel("t (s)")
    axes[-1, 1].set_xlabel("t (s)")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def joints(s, path, title) -> Path:
    """Joint angles against the reference, and the tracking error q_d - q."""
    return _with_error(
        s,
        path,
        s.q_ref,
        s.q,
        s.q_ref - s.q,
        "rad",
        ("reference q_d", "q"),
        ("joint angles", "tracking error q_d − q"),
        title,
    )


def fault_estimate(s, path) -> Path:
    """φ̂ against φ per joint, with the onset estimate and the flag time (when recorded)."""
    flags = (getattr(s, "info", None) or {}).get("flag_time")
    fig, axes = _rows(_n(s.fault), 1, 8)
    axes = axes[:, 0]
    for i, ax in enumerate(axes):
        ax.plot(s.t, s.fault[:, i], "k", lw=1.2, label="fault φ (true)")
        ax.plot(s.t, s.fault_hat[:, i], "r--", lw=1.0, label="estimate φ̂ (fault_hat)")
        det = s.detection_time[i]
        if np.isfinite(det):
            ax.axvline(det, color="tab:green", lw=1, label=f"onset estimate {det:.3f} s")
        flag = flags[i] if flags is not None else None
        if flag is not None and np.isfinite(flag):
            ax.axvline(flag, color="tab:purple", lw=1, ls="--", label=f"flag {flag:.3f} s")
        ax.set_ylabel(f"{_joint(i)} (rad/s²)")
        ax.legend(loc="upper left", fontsize=8)
    axes[0].set_title(f"Fig. 4: fault reconstruction from the EOI ({s.mode})")
    axes[-1].set_xlabel("t (s)")
    return _save(fig, path)


def velocity(s, path) -> Path:
    """The super-twisting velocity estimate against the true velocity, and its error."""
    return _with_error(
        s,
        path,
        s.qd,
        s.x2_hat,
        s.x2_hat - s.qd,
        "rad/s",
        ("velocity (true)", "estimate x̂2"),
        (f"super-twisting velocity estimate ({s.mode})", "x̂2 − q̇"),
    )


def tracking_error(runs: dict, path) -> Path:
    fig, axes = _rows(_n(next(iter(runs.values())).q), 1, 8)
    axes = axes[:, 0]
    colors = {"ctc": "tab:gray", "ctc_nn": "tab:orange", "ftc": "tab:blue"}
    for i, ax in enumerate(axes):
        for mode, s in runs.items():
            ax.semilogy(
                s.t,
                np.abs(s.q_ref[:, i] - s.q[:, i]) + 1e-12,
                lw=0.9,
                color=colors.get(mode),
                label=mode,
            )
            _onset(ax, s)
        ax.set_ylabel(f"|e{i + 1}| (rad)")
        ax.set_ylim(1e-8, 1.0)
        ax.legend(loc="lower right", fontsize=8, ncol=3)
    axes[0].set_title(f"tracking error |q_d − q| ({', '.join(runs)})")
    axes[-1].set_xlabel("t (s)")
    return _save(fig, path)


def summary_title(runs: dict) -> str:
    """Title of the tracking panels, naming the modes that are there and no other."""
    if "ctc_nn" in runs and "ftc" in runs:
        return "tracking error: without (ctc_nn) and with (ftc) fault compensation"
    return f"tracking error ({', '.join(runs)})"


def summary_joints(s) -> tuple:
    """The joints (0-based) the summary figure shows: those the true fault acts on (at most
    three), else the paper's faulty joints 2 and 3 (the last two of the first three)."""
    faulty = np.flatnonzero(np.abs(np.asarray(s.fault)).max(axis=0, initial=0.0) > 0.0)
    if len(faulty):
        return tuple(int(i) for i in faulty[:3])
    return tuple(range(min(_n(s.fault), 3)))[-2:]


def summary(runs: dict, path) -> Path:
    """The faulty joints (the paper's: 2 and 3): |q_d - q| without and with fault
    compensation, and phi_hat vs phi."""
    ref = runs.get("ftc") or next(iter(runs.values()))
    shown = summary_joints(ref)
    fig, axes = plt.subplots(
        len(shown), 2, figsize=(11, 2.75 * len(shown)), sharex=True, squeeze=False
    )
    for row, i in enumerate(shown):
        ax = axes[row, 0]
        for mode, s in runs.items():
            style = {"ctc": "C7", "ctc_nn": "C1", "ftc": "C0"}.get(mode, "C2")
            ax.semilogy(s.t, np.abs(s.q_ref[:, i] - s.q[:, i]) + 1e-12, style, lw=1, label=mode)
        ax.set_ylim(1e-7, 1.0)
        ax.set_ylabel(f"|e{i + 1}| (rad)")
        _onset(ax, ref)
        ax.legend(loc="upper left", fontsize=8)
        ax = axes[row, 1]
        ax.plot(ref.t, ref.fault[:, i], "k", lw=1.2, label="fault φ (true)")
        ax.plot(ref.t, ref.fault_hat[:, i], "r--", lw=1, label="estimate φ̂ (fault_hat)")
        ax.set_ylabel(f"joint {i + 1} (rad/s²)")
        _onset(ax, ref)
        ax.legend(loc="upper left", fontsize=8)
    axes[0, 0].set_title(summary_title(runs), fontsize=10)
    axes[0, 1].set_title(f"fault reconstruction ({ref.mode})", fontsize=10)
    for ax in axes[1]:
        ax.set_xlabel("t (s)")
    return _save(fig, path)


def write_all(runs: dict, outdir) -> list:
    """All figures for ``runs`` = {mode: Series}; returns the paths written."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    ref = runs.get("ftc") or next(iter(runs.values()))
    paths.append(uncertainty(runs.get("ctc_nn", ref), out / "fig2_uncertainty.png"))
    if "ctc_nn" in runs:
        paths.append(
            joints(
                runs["ctc_nn"],
                out / "fig3_joints_ctc_nn.png",
                "Fig. 3: fault without fault compensation (τ = τ0 + τu)",
            )
        )
    paths.append(fault_estimate(ref, out / "fig4_fault_estimate.png"))
    if "ftc" in runs:
        paths.append(
            joints(
                runs["ftc"],
                out / "fig5_joints_ftc.png",
                "Fig. 5: fault with fault compensation (τ = τ0 + τu + τf)",
            )
        )
    paths.append(velocity(ref, out / "fig_velocity.png"))
    paths.append(tracking_error(runs, out / "fig_tracking_error.png"))
    paths.append(summary(runs, out / "fig_summary.png"))
    return paths
