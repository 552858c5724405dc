"""simulate(): validation, status codes, recording, and the compiled-code cache."""
import ast
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import engine

ENGINE = pathlib.Path(engine.__file__).parent


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"gap_mm": -0.5}, ["gap_mm", "-0.5"]),
        ({"gap_m": 0.0}, ["gap_m", "0.0"]),
        ({"mu": -0.1}, ["mu", "-0.1"]),
        ({"speed_hz": 0.0}, ["speed_hz", "0.0", "constant_speed"]),
        ({"speed_hz": -2.0}, ["speed_hz", "-2.0"]),
        ({"mu": float("nan")}, ["mu", "nan"]),
        ({"k_b": float("inf")}, ["k_b", "inf"]),
        ({"frobnicate": 1.0}, ["frobnicate"]),
        ({"gap": 1e-3}, ["gap", "gap_m"]),
        ({"drive": "turbo"}, ["drive", "turbo"]),
        ({"mu": "high"}, ["mu", "high"]),
        ({"gap_m": 1e-3, "gap_mm": 1.0}, ["gap_m", "gap_mm"]),
        ({"c_b": 0.1, "zeta_b": 0.01}, ["c_b", "zeta_b"]),
        ({"rtol": 2.0}, ["rtol", "2.0"]),
        ({"t_end_s": -1.0}, ["t_end_s", "-1.0"]),
        ({"ring": 0.5}, ["ring", "0.5"]),
    ],
)
def test_bad_parameters_name_the_parameter_and_the_value(kwargs, words):
    with pytest.raises(ValueError) as info:
        engine.simulate(**kwargs)
    for word in words:
        assert word in str(info.value)


@pytest.mark.parametrize("given, why", [
    (dict(drive="motor", speed_hz=3.0), "drive = 'motor'"),
    (dict(torque_scale=0.1), "drive = 'constant_speed'"),
    (dict(J_m=1e-3), "drive = 'constant_speed'"),
    (dict(K_hc=1e7), "contact_law = 'kelvin_voigt'"),
    (dict(contact_law="hunt_crossley", C_c=0.2), "contact_law = 'hunt_crossley'"),
    (dict(mu_static=0.3), "friction = 'coulomb'"),
    (dict(contact_model="paper", v_eps_m_s=1e-3), "contact_model = 'paper'"),
    (dict(k_s=1e5), "ring = 'fixed'"),
    (dict(ring="none", mu=0.2), "ring = 'none'"),
])
def test_a_parameter_the_case_never_reads_is_refused(given, why):
    """The same rule as a config's axes: it would change only the case id."""
    with pytest.raises(ValueError, match=f"parameter '{list(given)[-1]}' is ignored under {why}"):
        engine.simulate(t_end_s=0.05, **given)


def test_a_motor_run_up_needs_no_speed():
    row = engine.simulate(drive="motor", t_end_s=0.05)
    assert row["status"] == "ok"


def test_units_in_names_are_converted():
    a = engine.simulate(gap_mm=1.2, ex_mm=20.0, t_end_s=0.5)
    b = engine.simulate(gap_m=1.2e-3, ex_m=0.02, t_end_s=0.5)
    assert a.keys() == b.keys()
    same = {k: a[k] == b[k] or (isinstance(a[k], float) and np.isnan(a[k]) and np.isnan(b[k])) for k in a}
    assert all(v for k, v in same.items() if k != "runtime_s"), same


@pytest.mark.parametrize(
    "kwargs, status",
    [
        ({"contact_model": "paper", "mu": 0.3}, "diverged"),
        ({"max_steps": 100}, "max_steps"),
        ({"K_c": 1e30}, "step_too_small"),
        ({"K_c": 1e300, "mu": 0.3}, "nonfinite"),
    ],
)
def test_failing_cases_end_with_their_status(kwargs, status):
    row = engine.simulate(t_end_s=3.0, **kwargs)
    assert row["status"] == status
    label = "diverged" if status == "diverged" else "failed"
    # Every label says so, whatever the metrics of the part that ran would suggest.
    assert row["regime"] == row["whirl_direction"] == row["contact_regime"] == label
    assert row["n_accepted"] + row["n_rejected"] <= 5e6


def test_a_nan_step_ends_nonfinite_at_once():
    """A NaN in the state (here the start, past the validation a sweep block would do) makes
    the step size NaN; the loop must stop there, not burn its whole max_steps budget."""
    from engine.cases import param_vector, resolve_params, resolve_settings, settings_vector
    from engine.core import run_case
    from engine.integrator.status import NONFINITE
    from engine.metrics.online import METRIC_NAMES, N_METRICS
    from engine.model.rotor import P_X0_M
    from engine.model.state import N_STATE

    p = param_vector(resolve_params({}))
    p[P_X0_M] = float("nan")
    out = np.zeros(N_METRICS)
    status, _ = run_case(p, settings_vector(resolve_settings({"t_end_s": 1.0})), out, 0.0, np.zeros(0),
                         np.zeros((0, N_STATE)))
    assert status == NONFINITE
    assert out[METRIC_NAMES.index("n_accepted")] + out[METRIC_NAMES.index("n_rejected")] <= 1


def test_a_start_outside_the_divergence_radius_is_refused():
    with pytest.raises(ValueError, match="diverge_radius_m"):
        engine.simulate(x0_m=0.06)


@pytest.mark.parametrize("thresholds, words", [
    ({"whirl_ratio_min": -0.1}, ["whirl_ratio_min", "-0.1"]),
    ({"full_rub_fraction": 1.5}, ["full_rub_fraction", "1.5"]),
    ({"rolling_slip_max": "low"}, ["rolling_slip_max", "low"]),
    ({"pen_flag_fraction": float("nan")}, ["pen_flag_fraction", "nan"]),
    ({"frobnicate": 0.1}, ["frobnicate", "known"]),
    ("loose", ["thresholds", "loose"]),
])
def test_bad_thresholds_name_the_key(thresholds, words):
    with pytest.raises(ValueError) as info:
        engine.simulate(t_end_s=0.1, thresholds=thresholds)
    for word in words:
        assert word in str(info.value), str(info.value)


def test_a_huge_trajectory_is_refused_before_it_is_allocated():
    with pytest.raises(ValueError, match=r"record=1e-09 .* samples"):
        engine.simulate(record=1e-9)
    with pytest.raises(ValueError, match="record"):
        engine.simulate(record=True)


def test_record_samples_the_trajectory_at_the_interval():
    row, traj = engine.simulate(mu=0.01, t_end_s=1.0, record=0.01)
    assert len(traj) == 101
    np.testing.assert_allclose(traj["t_s"], np.arange(101) * 0.01, atol=1e-12)
    assert traj["r_m"].max() <= row["amp_max_m"] * (1 + 1e-6)
    assert set(engine.core.DERIVED_CHANNELS) <= set(traj.columns)
    with pytest.raises(ValueError, match="record"):
        engine.simulate(record=-1.0)


def test_metrics_have_units_and_labels():
    row = engine.simulate(mu=0.3, t_end_s=6.0)
    assert row["regime"] == "backward_rolling"
    assert row["whirl_direction"] == "backward"
    assert row["contact_regime"] == "full_rub"
    # Rolling: psi' = -(R_d / R) Omega, with R = gap + penetration ~ 1.7 mm here.
    assert -80 < row["whirl_freq_hz"] < -60
    assert row["pen_exceeded"]  # the penalty contact sinks more than half the gap here
    assert row["torque_mean_nm"] > 0  # holding the speed against friction takes torque


KERNEL_PACKAGES = ("model", "integrator", "metrics")
FORBIDDEN = {"pandas", "dask", "distributed", "pyarrow", "matplotlib", "tomllib", "scipy"}


@pytest.mark.parametrize("package", KERNEL_PACKAGES)
def test_kernels_are_pure(package):
    for path in (ENGINE / package).glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            for name in names:
                assert name.split(".")[0] not in FORBIDDEN, f"{path.name} imports {name}"


def test_hot_kernels_fall_back_to_plain_jit_with_a_warning_without_the_nrt_option():
    from engine import _jit

    assert _jit.nrt_option_available()  # this Numba has it: the fast path is the one tested
    assert _jit.HOT_OPTIONS == {"_nrt": False}
    with pytest.warns(RuntimeWarning, match="_nrt"):
        fallback = _jit.hot_decorator(False)
    assert fallback is _jit.jit


def test_the_version_is_one_number(tmp_path):
    import tomllib

    project = tomllib.loads((ENGINE.parent / "pyproject.toml").read_text())["project"]
    assert project["version"] == engine.__version__


#: The first, cold process also records what Numba compiles: a kernel compiled for the same
#: argument types twice, once with a literal among them (a constant 0 or False seen in a loop's
#: first round of typing) and once without, is compile time spent twice; and so is a kernel that
#: only compiled code calls compiled with the wrappers that let Python call it (``_jit.inner``).
COMPILED_TWICE = """
import json
from numba.core import event, types
with event.install_recorder("numba:compile") as rec:
    import engine
    engine.simulate(mu=0.2, t_end_s=0.2)
variants, wrapped = {}, set()
for _, e in rec.buffer:
    if e.is_start and "dispatcher" in e.data:
        func = e.data["dispatcher"].py_func
        args = tuple(e.data["args"])
        key = (id(e.data["dispatcher"]), tuple(types.unliteral(a) for a in args))
        name = f"{func.__module__}.{func.__qualname__}"
        variants.setdefault(key, (name, set()))[1].add(args)
        if func.__module__.startswith("engine") and not e.data["dispatcher"].targetoptions.get("no_cpython_wrapper"):
            wrapped.add(name)
print(json.dumps({"twice": sorted(name for name, seen in variants.values() if len(seen) > 1),
                  "wrapped": sorted(wrapped)}))
"""


def test_a_second_process_compiles_nothing_and_the_first_compiles_each_kernel_once(tmp_path):
    import json

    env = dict(os.environ, NUMBA_DEBUG_CACHE="1", RUBMAP_CACHE_DIR=str(tmp_path))
    env.pop("NUMBA_CACHE_DIR", None)
    code = "import engine; engine.simulate(mu=0.2, t_end_s=0.2)"
    first = subprocess.run([sys.executable, "-c", COMPILED_TWICE], env=env, capture_output=True, text=True,
                           check=True)
    second = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert "data saved" in first.stdout + first.stderr
    compiled = json.loads(first.stdout.strip().splitlines()[-1])
    # Before the case loop's counters and flags started as typed values, seven kernels were here.
    assert compiled["twice"] == []
    # Only what Python calls has its Python entry: the case loop, the contact law's preparation of a
    # case's parameters, the closed forms' one pass and the coupled shaft mode's.
    assert compiled["wrapped"] == ["engine.core.run_case_template__fixed_rkf45__fixed_rkf45__entry",
                                   "engine.metrics.limits._coupled_mode_rows__entry",
                                   "engine.model.contact.forces.prepare__entry",
                                   "engine.model.stator.fixed._forward_rub_rows__entry"]
    log = second.stdout + second.stderr
    assert "data loaded" in log
    assert "data saved" not in log, log[-2000:]


@pytest.mark.parametrize("given, words", [
    (dict(theta0_rad=1e300), "'theta0_rad' must be in [-1e4, 1e4]"),
    (dict(contact_law="hunt_crossley", restitution=1e-300), "below what hc_damping = 'hunt_crossley' can give"),
    (dict(mu=1e308), "'mu' must be in [0, 10]"),
    (dict(settle_window_s=1.0, t_end_s=2.0), "settling needs 3 windows in a row"),
    (dict(settle_tolerance=0.05), "'settle_tolerance' needs a settle window"),
])
def test_values_beyond_what_the_model_represents_are_refused(given, words):
    """Each ran before and returned a row marked valid (or a terminal full of overflow warnings)."""
    with pytest.raises(ValueError) as raised:
        engine.simulate(**{"t_end_s": 0.05, **given})
    assert words in str(raised.value)


def test_every_default_meets_its_bound():
    """``resolve_params`` checks only the values a case gives, so a default out of its own bound
    would pass unchecked into every case that leaves it out."""
    from engine.cases import _BOUNDS, _CHECKS
    from engine.model.params import DEFAULTS

    broken = {name: DEFAULTS[name] for name in _CHECKS if name in DEFAULTS and not _CHECKS[name](DEFAULTS[name])}
    assert not broken, {name: (value, _BOUNDS[name]) for name, value in broken.items()}
    assert len([name for name in _CHECKS if name in DEFAULTS]) >= 30  # the rule covers the model's fields


def test_extreme_but_valid_parameters_give_no_warnings(recwarn):
    engine.simulate(t_end_s=0.05, mu=10.0, K_c=1e300)
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)], [str(w.message) for w in recwarn]


def test_the_run_command_refuses_what_a_config_refuses(capsys):
    from engine import cli

    assert cli.main(["run", "drive=motor", "speed_hz=3", "t_end_s=0.05"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: parameter 'speed_hz' is ignored under drive = 'motor'") and err.count("\n") == 1


def test_the_command_names_itself_and_its_engine(capsys):
    from engine import cli
    from engine.io.identity import engine_identity

    with pytest.raises(SystemExit) as stopped:
        cli.main(["--version"])
    assert stopped.value.code == 0
    identity = engine_identity()
    out = capsys.readouterr().out
    assert out.startswith(f"rubmap {engine.__version__} (engine fingerprint {identity['fingerprint']}, output schema "
                          f"{identity['schema']}")
    assert cli.build_parser().format_usage().startswith("usage: rubmap ")


def test_run_prints_the_row_as_json(capsys):
    import json
    import math

    from engine import cli

    assert cli.main(["run", "mu=0.2", "t_end_s=0.05", "--json"]) == 0
    row = json.loads(capsys.readouterr().out)
    direct = engine.simulate(mu=0.2, t_end_s=0.05)
    assert row["regime"] == direct["regime"] and row["peak_amp_m"] == direct["peak_amp_m"]
    nan = [k for k, v in direct.items() if isinstance(v, float) and math.isnan(v)]
    assert nan and all(row[k] is None for k in nan)  # JSON has no NaN: null
    assert direct["settled"] is None and row["settled"] is None  # a flag not judged: null, not "None"
    assert set(row) == set(direct)
