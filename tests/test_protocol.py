"""The step protocol: an integrator is one module and its name in ``settings.INTEGRATORS``, and a
run compiles only the loop it uses."""
import functools
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import engine
from engine import core
from engine.integrator import settings

ROOT = Path(__file__).resolve().parents[1]

#: Heun-Euler 2(1), written as a new explicit method is: its tableau (the explicit trapezoid rule,
#: its error the difference from Euler's step) and the order of its error estimate.  Its order is
#: checked below, so the loop must really run it.
HEUN = '''
import sys

from engine.integrator import explicit

NAME = "heun_test"
C = [0.0, 1.0]
A = [[0.0, 0.0], [1.0, 0.0]]
B = [0.5, 0.5]
B_ERROR = [1.0, 0.0]
ERROR_ESTIMATOR_ORDER = 1


def bind(model):
    return explicit.bind_tableau(model, sys.modules[__name__])
'''


def _register(source, name, tmp_path, monkeypatch):
    import importlib.util

    path = tmp_path / f"{name}.py"
    path.write_text(textwrap.dedent(source))
    spec = importlib.util.spec_from_file_location(f"engine.integrator.{name}", path)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)
    spec.loader.exec_module(module)
    monkeypatch.setitem(settings.INTEGRATORS, name, max(settings.INTEGRATORS.values()) + 1)
    monkeypatch.setitem(settings.INTEGRATOR_MODULES, name, spec.name)
    # The loops are cached by integrator code, and each test's module takes the same one: a cache of
    # this test's own, the process's restored after it.
    monkeypatch.setattr(core, "case_loop", functools.cache(core.case_loop.__wrapped__))
    return module


@pytest.fixture
def heun(tmp_path, monkeypatch):
    """The module above registered as ``heun_test``, as if it were a file of engine/integrator."""
    return _register(HEUN, "heun_test", tmp_path, monkeypatch)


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


RKF45_BY_TABLEAU = '''
import sys

import numpy as np

from engine.integrator import explicit, rkf45

NAME = "rkf45_by_tableau"
C = rkf45.C
A = np.hstack([rkf45.A, np.zeros((6, 1))])
B, B_ERROR = rkf45.B5, rkf45.B4
ERROR_ESTIMATOR_ORDER = rkf45.ERROR_ESTIMATOR_ORDER


def bind(model):
    return explicit.bind_tableau(model, sys.modules[__name__])
'''


def test_the_tableau_loop_takes_rkf45s_steps(tmp_path, monkeypatch):
    """RKF45's tableau through ``explicit.bind_tableau`` is RKF45: the same first step, controller
    and norm (the shared ones), so the same steps, accepted and rejected, and the same orbit.  Not to
    the last bit: the hand-written step's first stage rounds (h a21) k1, the loop h (a21 k1).  A run-up
    without contact, where a rounding difference stays one (in contact it grows, chaotically)."""
    _register(RKF45_BY_TABLEAU, "rkf45_by_tableau", tmp_path, monkeypatch)
    case = dict(ring="none", drive="motor", t_end_s=0.5, record=1e-3)
    row, traj = engine.simulate(integrator="rkf45_by_tableau", **case)
    want, want_traj = engine.simulate(integrator="rkf45", **case)
    counts = ("n_accepted", "n_rejected", "n_rhs")
    assert [row[k] for k in counts] == [want[k] for k in counts] and row["n_rejected"] > 0, counts
    assert np.allclose(traj.to_numpy(), want_traj.to_numpy(), rtol=1e-9, atol=1e-15)


def test_a_tableau_that_is_not_an_explicit_method_is_refused(tmp_path, monkeypatch):
    bad = RKF45_BY_TABLEAU.replace("rkf45_by_tableau", "implicit_by_tableau").replace(
        "A = np.hstack([rkf45.A, np.zeros((6, 1))])", "A = np.eye(6)")
    _register(bad, "implicit_by_tableau", tmp_path, monkeypatch)
    with pytest.raises(ValueError, match="implicit_by_tableau: an explicit method's A is strictly lower triangular"):
        engine.simulate(integrator="implicit_by_tableau", t_end_s=0.01)


def test_a_bind_that_gives_no_attempt_is_refused():
    from engine.integrator import protocol

    with pytest.raises(TypeError, match="gives no initial_step, attempt"):
        protocol.method_kernels({"workspace": protocol.never}, implicit=False, lands=False)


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
