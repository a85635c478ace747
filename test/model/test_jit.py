"""numba-compiled cores give the same floats, bit for bit, as their source interpreted.

The interpreted run is a subprocess with ``NUMBA_DISABLE_JIT=1`` (numba then returns the plain
Python functions), so what is compared is exactly the source in puma560_model.akb_model and
puma_sim.plant, and every core of the headless loop (ftc_analysis.closed_loop), compiled
and not.
"""

import json
import os
import shutil
import subprocess
import sys

import numpy as np

# Prints JSON: the model's tuple functions on random states, and a short closed loop with the
# fault active (onset 0.3 s), headless as the nodes compute it.
PROBE = r"""
import json, random
import numpy as np
from puma560_model import akb_model as akb
from arm_model import dynamics as dyn
from puma_sim.plant import plant_work, rk4_tick, true_acceleration
from ftc_analysis import headless

random.seed(7)
model, work = dyn.load("puma560_3dof"), plant_work(3)
out = {"model": [], "tick": []}
for _ in range(200):
    q = tuple(random.uniform(-3.0, 3.0) for _ in range(3))
    qd = tuple(random.uniform(-5.0, 5.0) for _ in range(3))
    tau = tuple(random.uniform(-80.0, 80.0) for _ in range(3))
    f = tuple(random.uniform(-6.0, 6.0) for _ in range(3))
    m, h = akb.mass_and_bias(q, qd)
    out["model"].append(list(m) + list(h) + list(akb.nominal_acceleration(q, qd, tau))
                        + list(true_acceleration(np.empty(3), model, np.array(q), np.array(qd),
                                                 np.array(tau), np.array(f), 1.0, *work)))
    q1, qd1 = np.array(q), np.array(qd)
    rk4_tick(model, q1, qd1, np.array(tau), np.array(f), 1e-4, 10, 1.0, *work)
    out["tick"].append(list(q1) + list(qd1))
s = headless.run_mode("ftc", duration=0.6, overrides={"fault_injector": {"fault.onset": 0.3}})
out["loop"] = np.hstack([s.q, s.qd, s.tau, s.x2_hat, s.fault_hat, s.delta_hat]).tolist()
# the robust method on a noisy, quantized sensor with a loss of effectiveness
s = headless.run_mode("ftc", duration=0.6, overrides={
    "puma_sim": {"noise_std": 2e-5, "quantization": 2.5e-5},
    "ftc_observers": {"method": "robust", "sensor_noise_std": 2e-5},
    "fault_injector": {"fault.shape": "loss_of_effectiveness", "fault.joints": [2],
                       "fault.magnitude": [0, 0.4, 0], "fault.onset": 0.3}})
out["robust"] = np.hstack([s.y, s.tau, s.x2_hat, s.fault_hat, s.fault, s.status]).tolist()
print(json.dumps(out))
"""


def probe(disable_jit: bool) -> dict:
    env = dict(os.environ, NUMBA_DISABLE_JIT="1" if disable_jit else "0")
    done = subprocess.run(
        [sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=240
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_compiled_equals_interpreted_bit_for_bit():
    compiled, interpreted = probe(False), probe(True)
    for key in ("model", "tick", "loop", "robust"):
        a, b = np.array(compiled[key]), np.array(interpreted[key])
        assert a.shape == b.shape and a.size > 0
        assert np.all(np.isfinite(a))
        # JSON round-trips float64 exactly (repr), so equality here is equality of the bits.
        diff = np.flatnonzero(a != b)
        assert diff.size == 0, (
            f"{key}: {diff.size} of {a.size} values differ, max {np.max(np.abs(a - b)):.3g}"
        )
    # The loop did run into the fault (the estimate moved), so the comparison covers it.
    loop = np.array(compiled["loop"])
    assert np.max(np.abs(loop[-1, 12:15])) > 0.1


# A cached compiled function `top.g` calling `dep.f` of another module; `dep.f` is then edited.
DEP = "from numba import njit\n\n\n@njit(cache=True)\ndef f():\n    return {}\n"
TOP = """from numba import njit

import dep
from puma560_model.jit import refresh


@njit(cache=True)
def g():
    return dep.f() + 100
{}
"""


def _call_g(tmp_path) -> int:
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    env.pop("NUMBA_DISABLE_JIT", None)
    done = subprocess.run(
        [sys.executable, "-c", "import top; print(top.g())"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return int(done.stdout.strip())


def _edit_dep(tmp_path, value: int) -> None:
    path = tmp_path / "dep.py"
    path.write_text(DEP.format(value))
    t = os.path.getmtime(path) + 10.0  # a later mtime than every cache file written so far
    os.utime(path, (t, t))


def test_numba_cache_is_stale_without_refresh_and_fresh_with_it(tmp_path):
    for refresh_line, edited in (("", 101), ("\nrefresh(globals())", 102)):
        for f in tmp_path.glob("*"):
            shutil.rmtree(f) if f.is_dir() else f.unlink()
        (tmp_path / "top.py").write_text(TOP.format(refresh_line))
        _edit_dep(tmp_path, 1)
        assert _call_g(tmp_path) == 101  # compiled and cached
        _edit_dep(tmp_path, 2)
        # numba alone keeps the cached caller's old callee (101); refresh() compiles anew
        assert _call_g(tmp_path) == edited


def test_entry_is_the_compiled_code_for_the_arguments_types():
    """puma560_model.jit.entry: the machine code the dispatcher runs for these argument
    types (the closed form's model and a chain model: two entries), same floats."""
    from arm_model import dynamics as dyn
    from puma560_model.jit import entry

    rng = np.random.default_rng(3)
    for robot in ("puma560_3dof", "panda"):
        model = dyn.load(robot)
        n = model.chain.mass.shape[0]
        q, qd = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
        m, h = np.empty((n, n)), np.empty(n)
        fast = entry(dyn.mass_and_bias_into, m, h, model, q, qd)
        assert fast is not dyn.mass_and_bias_into
        fast(m, h, model, q, qd)
        want_m, want_h = dyn.mass_and_bias_into(np.empty((n, n)), np.empty(n), model, q, qd)
        np.testing.assert_array_equal(m, want_m)
        np.testing.assert_array_equal(h, want_h)


def test_every_kernel_compiles_with_the_numpy_error_model():
    """Each ``@njit`` of the workspace says ``error_model="numpy"``: a division by zero gives
    inf or NaN (as the interpreted source's numpy arrays would) instead of a check per
    division, which cost 8-10 % of the robust closed loop (docs/decisions.md); a kernel
    compiled without it would also differ from its callers in what a zero divisor does."""
    import re
    from pathlib import Path

    src = Path(__file__).resolve().parents[2] / "src"
    found, missing = 0, []
    for path in sorted(src.rglob("*.py")):
        for m in re.finditer(r"^\s*@njit(\([^)]*\))?", path.read_text(), re.M):
            found += 1
            if 'error_model="numpy"' not in (m.group(1) or ""):
                missing.append(f"{path.relative_to(src)}: {m.group(0).strip()}")
    assert found > 100 and not missing, missing
