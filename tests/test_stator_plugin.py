"""A stator is one module: a third one, written in a temporary module and registered as a plugin
(the entry-point group ``rubmap.stators``), runs without any file of the engine touched."""
import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: A flexible ring whose support is stiffer along y than along x: the flexible ring's equations with
#: k_s split in two.  Written against the stator interface alone (engine/model/stator/__init__.py).
ANISOTROPIC = '''
"""A ring of mass m_a on a support of stiffness k_ax along x and k_ay along y."""
import numpy as np

from engine._jit import HOT_OPTIONS, specialise, unbound
from engine.model.field import Field
from engine.model.state import I_OMEGA, I_PHI, I_PHIDOT, I_THETA, I_VX, I_VY, I_X, I_Y, N_STATE

NAME = "anisotropic_test"
DESCRIPTION = "a ring on a support stiffer along y than along x"
FIELDS = (
    Field("m_a", 0.38, "kg", "anisotropic ring: its mass", "> 0"),
    Field("k_ax", 1.0e6, "N/m", "anisotropic ring: support stiffness along x", "> 0"),
    Field("k_ay", 1.0e6, "N/m", "anisotropic ring: support stiffness along y", "> 0"),
    Field("c_a", 10.0, "N s/m", "anisotropic ring: support damping", ">= 0"),
    Field("travel_a_m", 5.0e-3, "m", "anisotropic ring: the travel of its support", "> 0"),
)
M_A, K_AX, K_AY, C_A, TRAVEL_A = range(len(FIELDS))
STATE = (("xa_m", "ring x"), ("ya_m", "ring y"), ("vxa_m_s", "ring x'"), ("vya_m_s", "ring y'"))
I_XA, I_YA, I_VXA, I_VYA = range(N_STATE, N_STATE + 4)
CENTRE = ("xa_m", "ya_m")
LANDS = False
JACOBIAN_WORK_SHAPE = None
LIMITS = (("anisotropic_travel", "ring_amp_max_m", "travel_a_m"),)
PREDICTED = (("pred_aniso_ring_x_hz", "Hz", "anisotropic ring: its own natural frequency along x"),)
DEVIATIONS = ()

BASE = unbound("BASE")
contact = unbound("contact")
rotor_accelerations = unbound("rotor_accelerations")


def kernels(base, rotor):
    bound = {"BASE": base, "contact": rotor.contact, "rotor_accelerations": rotor.rotor_accelerations}
    return {rotor.rhs: specialise(ring_rhs, NAME, bound, **HOT_OPTIONS),
            rotor.impact_mass: specialise(impact_mass, NAME, bound, **HOT_OPTIONS)}


def predictions(P, base, omega, terms):
    return {"pred_aniso_ring_x_hz": np.sqrt(P[:, base + K_AX] / P[:, base + M_A]) / (2 * np.pi)}


def impact_mass(m1, p):
    m_a = p[BASE + M_A]
    return m1 * m_a / (m1 + m_a)


def ring_rhs(t, s, p, dsdt):
    xs = s[I_XA]
    ys = s[I_YA]
    vxs = s[I_VXA]
    vys = s[I_VYA]
    vx = s[I_VX]
    vy = s[I_VY]
    omega = s[I_OMEGA]
    phi_dot = s[I_PHIDOT]
    load = contact(s, p)
    inv_m = 1.0 / p[BASE + M_A]
    axs = (-p[BASE + K_AX] * xs - p[BASE + C_A] * vxs - load.f_x) * inv_m
    ays = (-p[BASE + K_AY] * ys - p[BASE + C_A] * vys - load.f_y) * inv_m
    ax, ay, theta_dd, phi_dd = rotor_accelerations(s[I_X] + xs, s[I_Y] + ys, s[I_THETA], s[I_PHI], vx + vxs,
                                                   vy + vys, omega, phi_dot, load, p)
    dsdt[I_X] = vx
    dsdt[I_Y] = vy
    dsdt[I_THETA] = omega
    dsdt[I_PHI] = phi_dot
    dsdt[I_VX] = ax - axs
    dsdt[I_VY] = ay - ays
    dsdt[I_OMEGA] = theta_dd
    dsdt[I_PHIDOT] = phi_dd
    dsdt[I_XA] = vxs
    dsdt[I_YA] = vys
    dsdt[I_VXA] = axs
    dsdt[I_VYA] = ays
'''

#: Rubbing at 5 Hz: the ring is struck and moves.  The explicit methods only: the test stator
#: replaces the right-hand side, not the Jacobian the implicit ones need.
RUN = '''
import json, sys
import numpy as np
import engine
from engine.model.params import RINGS
case = dict(mu=0.3, speed_hz=5.0, gap_mm=0.5, t_end_s=0.3, integrator=sys.argv[1])
flexible = engine.simulate(ring="flexible", m_s=0.5, k_s=2e5, c_s=5.0, **case)
same, _ = engine.simulate(ring="anisotropic_test", m_a=0.5, k_ax=2e5, k_ay=2e5, c_a=5.0, record=1e-4, **case)
soft_x, traj = engine.simulate(ring="anisotropic_test", m_a=0.5, k_ax=2e5, k_ay=2e7, c_a=5.0, record=1e-4, **case)
# Its support's travel bounds it: shorter than the ring moves, and the row says so.
short = engine.simulate(ring="anisotropic_test", m_a=0.5, k_ax=2e5, k_ay=2e5, c_a=5.0, travel_a_m=1e-6, **case)
keys = [k for k, v in flexible.items() if isinstance(v, float) and k not in ("runtime_s", "pred_aniso_ring_x_hz")]
# The built-in stators' closed forms (pred_*, dev_*): the dry whip's is the flexible ring's.
closed = [k for k in keys if k.startswith(("pred_", "dev_"))]
# ... and in a map's rows: its prediction a column, its travel a reason of the Parquet's own categories.
import pandas as pd
from engine.io.config import load_config
from engine.sweep.run import run_sweep
open("plugin.toml", "w").write("""name = "plugin"
[fixed]
ring = "anisotropic_test"
m_a = 0.5
k_ax = 2e5
k_ay = 2e5
c_a = 5.0
mu = 0.3
speed_hz = 5.0
gap_mm = 0.5
[solver]
t_end_s = 0.3
integrator = "%s"
[[grid]]
name = "travel"
[grid.axes]
travel_a_m = [1e-6, 5e-3]
""" % sys.argv[1])
run_sweep(load_config("plugin.toml"), out="map", workers=1, progress=False)
rows = pd.read_parquet("map").sort_values("travel_a_m")
print(json.dumps({
    "map": {"reason": [str(r) for r in rows.invalid_reason], "own_hz": rows.pred_aniso_ring_x_hz.tolist(),
            "reasons": list(rows.invalid_reason.cat.categories)},
    "rings": RINGS,
    "differ": [k for k in keys if k not in closed
               and not (flexible[k] == same[k] or (np.isnan(flexible[k]) and np.isnan(same[k])))],
    "closed_forms": {k: [flexible[k], same[k]] for k in closed if not np.isnan(same[k])},
    "whip_hz": [flexible["pred_whip_hz"], same["pred_whip_hz"]],
    "own_hz": [flexible["pred_aniso_ring_x_hz"], same["pred_aniso_ring_x_hz"]],
    "travel": [[row["valid"], row["invalid_reason"], row["ring_amp_max_m"]] for row in (same, short)],
    "columns": list(traj.columns[:13]),  # t_s, then the state
    "impacts": soft_x["n_impacts"], "ring_amp_max_m": soft_x["ring_amp_max_m"],
    "x_travel": float(traj.xa_m.abs().max()), "y_travel": float(traj.ya_m.abs().max()),
}))
'''


def _plugin(tmp_path: Path) -> dict:
    (tmp_path / "anisotropic_test.py").write_text(textwrap.dedent(ANISOTROPIC))
    info = tmp_path / "anisotropic_test-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: anisotropic-test\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[rubmap.stators]\nanisotropic_test = anisotropic_test\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT)]),
               RUBMAP_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("NUMBA_CACHE_DIR", None)
    return env


def test_a_third_stator_is_one_module(tmp_path):
    env = _plugin(tmp_path)
    result = subprocess.run([sys.executable, "-c", RUN, "rkf45"], env=env, cwd=tmp_path, capture_output=True,
                            text=True, check=False)
    assert result.returncode == 0, result.stderr[-3000:]
    found = json.loads(result.stdout.strip().splitlines()[-1])
    assert found["rings"] == {"none": 0, "fixed": 1, "flexible": 2, "anisotropic_test": 3}
    # With k_ax = k_ay it is the flexible ring, arithmetic and all: every column the same bit for bit.
    assert found["differ"] == []
    # Only the free rotor's closed forms (its amplitude, the speeds it reaches the gap at) hold for
    # any stator, the same as the flexible ring's; none derived for a stator (the flexible ring's dry
    # whip) is claimed for another.
    assert set(found["closed_forms"]) == {"pred_free_amp_m", "pred_reach_lo_hz", "pred_reach_hi_hz"}
    assert all(a == b for a, b in found["closed_forms"].values())
    assert math.isfinite(found["whip_hz"][0]) and math.isnan(found["whip_hz"][1])
    # Its own prediction is a column of every row, of its rows alone; its own travel is judged.
    assert math.isnan(found["own_hz"][0]) and found["own_hz"][1] == pytest.approx(math.sqrt(2e5 / 0.5) / (2 * math.pi))
    (valid, reason, moved), (short_valid, short_reason, short_moved) = found["travel"]
    assert valid and reason == "none" and moved < 5e-3  # within its default travel
    assert not short_valid and short_reason == "anisotropic_travel" and short_moved == moved > 1e-6
    assert found["map"]["reason"] == ["anisotropic_travel", "none"] and "anisotropic_travel" in found["map"]["reasons"]
    assert found["map"]["own_hz"] == [found["own_hz"][1]] * 2
    assert found["columns"][9:] == ["xa_m", "ya_m", "vxa_m_s", "vya_m_s"]
    # Rubbing struck the ring (its metrics are of its first two states), and a support 100x stiffer
    # along y holds the ring's y excursion to a fraction of its x one (sqrt(100) = 10 in frequency).
    assert found["impacts"] > 0 and found["ring_amp_max_m"] > 0
    assert found["y_travel"] < 0.3 * found["x_travel"]


def test_the_plugins_source_keys_the_compiled_code_cache(tmp_path):
    env = _plugin(tmp_path)
    code = "from engine import _jit; print(_jit._cache_dir())"
    with_plugin = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    (tmp_path / "anisotropic_test.py").write_text(textwrap.dedent(ANISOTROPIC) + "\n# edited\n")
    edited = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    env.pop("PYTHONPATH")
    bare = subprocess.run([sys.executable, "-c", code], env={**env, "PYTHONPATH": str(ROOT)}, capture_output=True,
                          text=True, check=True)
    dirs = {with_plugin.stdout.strip(), edited.stdout.strip(), bare.stdout.strip()}
    assert len(dirs) == 3, dirs


@pytest.mark.parametrize("change, message", [
    (dict(CENTRE=("vxs_m_s", "vys_m_s")), r"its CENTRE \('vxs_m_s', 'vys_m_s'\) must be the first two coordinates of "
                                          r"its STATE, \('xs_m', 'ys_m'\)"),
    (dict(CENTRE=()), r"its CENTRE \(\) must be the first two coordinates"),
    (dict(LIMITS=(("ring_travel", "ring_amp_max_m", "gap_m"),)), r"its limit 'ring_travel' is on 'gap_m', not one of its FIELDS"),
    (dict(DEVIATIONS=(("dev_x", "-", "", "whirl_freq_hz", "pred_whirl_hz", "backward_slipping"),)),
     r"its deviation 'dev_x' compares with 'pred_whirl_hz', not one of its PREDICTED columns"),
    (dict(predictions=None), r"does not define predictions"),
])
def test_the_registry_refuses_a_stator_that_misplaces_what_it_declares(change, message):
    """Each check of ``registry.check_stator``, on the flexible ring with one declaration changed; the
    ring as it is passes."""
    import types

    from engine.model.stator import flexible
    from engine.model.stator.registry import check_stator

    check_stator(flexible)
    stator = types.ModuleType("changed_flexible")
    stator.__dict__.update({k: v for k, v in vars(flexible).items() if not k.startswith("__")})
    for name, value in change.items():
        if value is None:
            delattr(stator, name)
        else:
            setattr(stator, name, value)
    with pytest.raises(ImportError, match=f"stator module changed_flexible: {message}|stator module changed_flexible "
                                          f"{message}"):
        check_stator(stator)
