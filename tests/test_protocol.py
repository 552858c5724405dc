"""The step protocol: an integrator is one module and its name in ``settings.INTEGRATORS``, and a
run compiles only the loop it uses."""
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import engine
from engine.integrator import settings

ROOT = Path(__file__).resolve().parents[1]

#: Heun-Euler 2(1), written against the protocol alone: the explicit trapezoid rule, its error the
#: difference from Euler's step.  Its order is checked below, so the loop must really run it.
HEUN = '''
import numpy as np
from types import SimpleNamespace
from engine._jit import HOT_OPTIONS, specialise, unbound
from engine.integrator import protocol
from engine.integrator.rkf45 import controller_factor, error_norm, explicit_reject

NAME = "heun_test"
EXPONENT = -0.5
rhs = unbound("rhs")
N_STATE = 0


def workspace(s):
    return np.empty(N_STATE), np.empty(N_STATE)


def attempt(w, t, y, f, h, p, y_new, f_new, rtol, atol):
    k2, y_err = w
    for i in range(N_STATE):
        y_new[i] = y[i] + h * f[i]
    rhs(t + h, y_new, p, k2)
    for i in range(N_STATE):
        y_err[i] = 0.5 * h * (k2[i] - f[i])
        y_new[i] = y[i] + 0.5 * h * (f[i] + k2[i])
    return error_norm(y, y_new, y_err, rtol, atol), 1, 0, False


def reject(w, norm):
    return explicit_reject(norm, EXPONENT)


def accept(w, y, y_new, norm, rejected, rtol, atol):
    return controller_factor(norm, rejected, EXPONENT)


def bind(model):
    bound = {"rhs": model.rhs, "N_STATE": model.n_state}
    return SimpleNamespace(
        workspace=specialise(workspace, model.tag, bound), attempt=specialise(attempt, model.tag, bound, **HOT_OPTIONS),
        reject=specialise(reject, model.tag, bound), accept=specialise(accept, model.tag, bound),
        start=protocol.no_start, implicit=protocol.never, lands=protocol.never, after_step=protocol.no_policy)
'''


@pytest.fixture
def heun(tmp_path, monkeypatch):
    """The module above registered as ``heun_test``, as if it were a file of engine/integrator."""
    import importlib.util

    path = tmp_path / "heun_test.py"
    path.write_text(textwrap.dedent(HEUN))
    spec = importlib.util.spec_from_file_location("engine.integrator.heun_test", path)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)
    spec.loader.exec_module(module)
    monkeypatch.setitem(settings.INTEGRATORS, "heun_test", max(settings.INTEGRATORS.values()) + 1)
    monkeypatch.setitem(settings.INTEGRATOR_MODULES, "heun_test", spec.name)
    return module


def test_a_new_integrator_is_one_module_and_its_name(heun):
    case = dict(mu=0.0, t_end_s=0.5, record=0.5)  # no contact: a smooth orbit, where the order shows
    _, reference = engine.simulate(integrator="dop853", rtol=1e-12, atol_pos=1e-15, atol_vel=1e-12, **case)
    errors, steps = [], []
    for rtol in (1e-5, 1e-7):
        row, traj = engine.simulate(integrator="heun_test", rtol=rtol, atol_pos=rtol * 1e-3, atol_vel=rtol, **case)
        assert row["status"] == "ok" and row["n_jacobians"] == 0
        assert row["n_rhs"] >= 2 * row["n_accepted"]  # one call in the step, one for the next step's f
        errors.append(float(np.abs(traj[["x_m", "y_m"]].to_numpy()[-1] - reference[["x_m", "y_m"]].to_numpy()[-1]).max()))
        steps.append(row["n_accepted"])
    # A 2nd-order method under a 1st-order error estimate: a 100x tighter tolerance takes about 10x
    # the steps (the estimate, h^2 per step, follows the tolerance), where the 4th-order RKF45 would
    # take about 3x, and its 2nd-order error at the end falls with h^2, about 100x.
    assert 6 < steps[1] / steps[0] < 16
    assert errors[1] < errors[0] / 30, errors


def test_an_integrator_of_another_distribution_is_its_module_and_an_entry_point(tmp_path):
    """The same module, outside the engine, registered under ``rubmap.integrators`` (one line in its
    distribution's entry points): a run names it by its entry point, and its source keys the cache."""
    (tmp_path / "heun_plugin.py").write_text(textwrap.dedent(HEUN))
    info = tmp_path / "heun_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: heun-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[rubmap.integrators]\nheun = heun_plugin\n")
    import os

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT)]), RUBMAP_CACHE_DIR=str(tmp_path / "c"))
    env.pop("NUMBA_CACHE_DIR", None)
    code = textwrap.dedent("""
        import json, engine
        from engine.integrator.settings import INTEGRATORS
        row = engine.simulate(integrator="heun", mu=0.0, t_end_s=0.2)
        print(json.dumps({"codes": INTEGRATORS, "status": row["status"], "rhs": row["n_rhs"],
                          "steps": row["n_accepted"], "jacobians": row["n_jacobians"]}))
    """)
    result = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True,
                            check=False)
    assert result.returncode == 0, result.stderr[-3000:]
    found = json.loads(result.stdout.strip().splitlines()[-1])
    assert found["codes"] == {"rkf45": 0, "auto": 1, "rodas4": 2, "dop853": 3, "bdf": 4, "heun": 5}
    # Heun's two calls a step: the loop ran it, not a built-in method.
    assert found["status"] == "ok" and found["jacobians"] == 0 and found["rhs"] >= 2 * found["steps"] > 0


def test_a_run_compiles_only_the_loop_it_uses():
    code = textwrap.dedent("""
        import json, engine, engine.core as core
        engine.simulate(t_end_s=0.05)
        print(json.dumps({"loops": core.case_loop.cache_info().currsize,
                          "methods": sorted(core.model(core.RING_FIXED, 0).methods),
                          "models": core.model.cache_info().currsize}))
    """)
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    found = json.loads(result.stdout.strip().splitlines()[-1])
    # One loop (a fixed ring, Kelvin-Voigt, rkf45), one model, and of the integrators only RKF45 bound.
    assert found == {"loops": 1, "methods": ["rkf45"], "models": 1}
