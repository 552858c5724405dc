"""NUMBA_DISABLE_JIT=1 runs the whole engine as plain Python, for debugging with pdb or prints:
every integrator, both contact laws and the flexible ring's own case loop."""
import json
import os
import pathlib
import subprocess
import sys

import pytest

import engine
from engine.integrator.settings import INTEGRATORS as ENGINE_INTEGRATORS

ROOT = pathlib.Path(__file__).parents[1]
# A disk thrown at the ring from near it: contact within milliseconds, so a short run covers the
# contact law, the touch-down guard, its memory and every metric.
CASE = dict(mu=0.2, x0_m=0.85e-3, vx0_m_s=0.05, t_end_s=0.03, window_start_fraction=0.0)
LAWS = ({}, {"contact_law": "hunt_crossley", "hc_exponent": 1.5, "K_hc": 1e8, "restitution": 0.7},
        {"ring": "flexible", "k_s": 1e5})
INTEGRATORS = tuple(ENGINE_INTEGRATORS)  # every one the engine has
KEYS = ("n_accepted", "n_rejected", "n_impacts", "amp_max_m", "pen_max_m", "fn_max_n", "win_fn_mean_n",
        "friction_energy_j")

SCRIPT = """
import json, sys
import numpy as np
import numba
import engine
from engine.cases import param_vector, resolve_params, resolve_settings, settings_vector
from engine.core import case_loop, run_block
from engine.model.stator.registry import RING_FIXED
from engine.metrics.online import N_METRICS
case, laws, integrators, keys = json.loads(sys.argv[1])
plain = not hasattr(case_loop(RING_FIXED, 0, 0).run_case, "py_func") and numba.config.DISABLE_JIT
rows = [[engine.simulate(integrator=i, **case, **law)[k] for k in keys] for law in laws for i in integrators]
P = np.array([param_vector(resolve_params({"mu": m})) for m in (0.0, 0.3)])
s = settings_vector(resolve_settings({"t_end_s": 0.01}))
OUT, status, runtime = np.zeros((2, N_METRICS)), np.zeros(2, dtype=np.int64), np.zeros(2)
run_block(P, s, OUT, status, runtime)
print(json.dumps({"plain": bool(plain), "rows": rows, "block": OUT[:, 0].tolist()}))
"""


def _run(disable_jit):
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1" if disable_jit else "0"}
    payload = json.dumps([{k: v for k, v in CASE.items()}, list(LAWS), list(INTEGRATORS), list(KEYS)])
    result = subprocess.run([sys.executable, "-c", SCRIPT, payload], cwd=ROOT, env=env, capture_output=True,
                            text=True, check=False, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(result.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_the_engine_runs_as_plain_python_and_agrees_with_the_compiled_engine():
    plain = _run(disable_jit=True)
    assert plain["plain"], "the kernels were still compiled"
    compiled = {"rows": [[engine.simulate(integrator=i, **CASE, **law)[k] for k in KEYS]
                         for law in LAWS for i in INTEGRATORS]}
    assert any(row[KEYS.index("n_impacts")] > 0 for row in compiled["rows"])  # the contact was exercised
    for got, want in zip(plain["rows"], compiled["rows"]):
        # The same arithmetic in the same order; LLVM may still contract or reorder a few
        # floating-point operations, so not bit for bit.
        assert got == pytest.approx(want, rel=1e-9, abs=1e-300)
    assert plain["block"] == pytest.approx([0.01, 0.01])  # run_block's loop, and its clock, ran too
