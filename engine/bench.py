"""``make bench``: measurements, side by side in one run.  Not a test: nothing is asserted.

Prints, for the simulation core:
- the cost of one RHS evaluation, free and in contact, in contact under each contact law, and
  with a flexible ring;
- per bench case, the engine's microseconds per accepted step, its overhead over six RHS
  calls, and scipy ``solve_ivp(RK45)`` (Python RHS, the same rtol and atol) against the
  engine in wall time, steps, and error against a tight DOP853 reference;
- the throughput in cases/s on one core on a 200-case constant-speed mix;
- the cold compile time and the warm start time of a fresh process.
and, for the sweep engine (on unless ``--no-sweep``), 2 workers against 1 on the same
blocks, the sweep's wall time over the summed in-kernel time, the peak RSS, and (unless
``--no-models``) the flagship map's time under each contact law and with a flexible ring.
"""
from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .cases import param_vector, resolve_params, resolve_settings, settings_vector
from .core import initial_state, loop_of, model_of, run_block, run_case, state_length
from .metrics.online import METRIC_NAMES, N_METRICS
from .model.rhs import rhs
from .model.state import N_STATE
from ._jit import jit

BENCH_CASES = {
    "no contact": {"ring": 0, "speed_hz": 2.29},
    "gap 0.9 mm, 2.29 Hz, mu 0.01": {"gap_mm": 0.9, "speed_hz": 2.29, "mu": 0.01},
    "gap 0.9 mm, 2.29 Hz, mu 0.3": {"gap_mm": 0.9, "speed_hz": 2.29, "mu": 0.3},
}
# Impacting motion is chaotic: past the first impacts a pointwise error measures the
# chaos, not the integrator, so accuracy is compared over the first 0.5 s in contact cases.
CONTACT_ERROR_HORIZON_S = 0.5
RTOL = 1e-6
ATOL = 1e-9
T_END = 2.0


@jit
def _rhs_loop(y, p, n):
    d = np.empty(y.shape[0])
    acc = 0.0
    for i in range(n):
        y[0] += 1e-18  # defeats hoisting the call out of the loop
        rhs(0.0, y, p, d)
        acc += d[4]
    return acc


def rhs_cost_ns(p, y, n=2_000_000):
    loop = model_of(p).bind(_rhs_loop)  # around the case's model's right-hand side
    loop(y.copy(), p, 10)
    best = math.inf
    for _ in range(3):
        yy = y.copy()
        t0 = time.perf_counter()
        loop(yy, p, n)
        best = min(best, (time.perf_counter() - t0) / n * 1e9)
    return best


def _settings(**extra):
    return settings_vector(resolve_settings({"rtol": RTOL, "atol_pos": ATOL, "atol_vel": ATOL, "t_end_s": T_END, **extra}))


def _engine_run(p, s):
    """Best of three wall times and the metrics, recording nothing (as a sweep runs)."""
    out = np.zeros(N_METRICS)
    rec_t = np.zeros(0)
    rec_y = np.zeros((0, N_STATE))
    kernel = loop_of(p, s).run_case  # timed without run_case's choice of it (microseconds of Python)
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        kernel(p, s, out, 0.0, rec_t, rec_y)
        best = min(best, time.perf_counter() - t0)
    return best, out.copy()


def python_rhs():
    """The engine's own RHS source run by the Python interpreter, all callees included.

    This is what a user writing the model for ``solve_ivp`` would have: the same
    equations, executed as Python.
    """
    from .model import rhs as rhs_module

    return pure_python(rhs_module.rhs)


def pure_python(dispatcher, _done=None):
    """The plain-Python function of a jitted kernel, whose callees (jitted functions it names, and
    those of the engine modules it names) are plain Python too, recursively."""
    import types

    import numba

    done = {} if _done is None else _done
    if dispatcher in done:
        return done[dispatcher]
    fn = dispatcher.py_func
    namespace = dict(fn.__globals__)
    copy = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__, fn.__closure__)
    done[dispatcher] = copy
    for name, value in fn.__globals__.items():
        if isinstance(value, numba.core.registry.CPUDispatcher):
            namespace[name] = pure_python(value, done)
        elif isinstance(value, types.ModuleType) and value.__name__.startswith("engine."):
            namespace[name] = types.SimpleNamespace(**{
                k: pure_python(v, done) if isinstance(v, numba.core.registry.CPUDispatcher) else v
                for k, v in vars(value).items()})
    return copy


def _scipy_run(p, method, rtol, atol, python=False, t_end=T_END, jacobian_too=False, dense=True):
    """One ``solve_ivp`` run from the case's initial state; returns (seconds, solution).

    ``python``: the RHS as Python source (``python_rhs``) instead of the compiled one;
    ``jacobian_too``: give Radau/LSODA the engine's analytic Jacobian.
    """
    from scipy.integrate import solve_ivp

    from .model.rhs import JACOBIAN_WORK_SHAPE, jacobian

    y0 = np.zeros(N_STATE)
    initial_state(p, y0)
    d = np.empty(N_STATE)
    jm = np.empty((N_STATE, N_STATE))
    work = np.empty(JACOBIAN_WORK_SHAPE)
    fun = python_rhs() if python else rhs

    def f(t, y):
        fun(t, y, p, d)
        return d.copy()

    def jac(t, y):
        jacobian(t, y, p, jm, work)
        return jm.copy()

    extra = {"jac": jac} if jacobian_too else {}
    t0 = time.perf_counter()
    sol = solve_ivp(f, (0.0, t_end), y0, method=method, rtol=rtol, atol=atol, dense_output=dense, **extra)
    return time.perf_counter() - t0, sol


def _engine_error(p, horizon, ref):
    """Position error (m) of the engine's own step-end state at ``horizon`` against ``ref``.

    A separate run that ends at ``horizon``, so that no interpolation enters the figure.
    """
    s = _settings(t_end_s=horizon)
    out = np.zeros(N_METRICS)
    rec_t = np.zeros(2)
    rec_y = np.zeros((2, N_STATE))
    run_case(p, s, out, horizon, rec_t, rec_y)
    return float(np.max(np.abs(rec_y[1, :2] - ref.sol(horizon)[:2])))


def _law_vectors(given):
    """(label, parameter vector) for each registered contact law, in contact as a run would be (a
    law with a touch-down memory has one recorded); Hunt-Crossley also with Hertz's exponent."""
    from .model.contact.forces import touch_down
    from .model.contact.registry import LAWS

    variants = [(law.NAME, {"contact_law": law.NAME}) for law in LAWS]
    variants.append(("hunt_crossley n=1.5", {"contact_law": "hunt_crossley", "hc_exponent": 1.5}))
    for label, law in variants:
        p = param_vector(resolve_params({**given, **law}))
        model_of(p).bind(touch_down)(0.1, p)
        yield label, p


def bench_core() -> None:
    print("== simulation core ==")
    p_free = param_vector(resolve_params({"ring": 0}))
    y_free = np.array([0.5e-3, 0.2e-3, 1.0, 0.0, 0.01, 0.01, 14.4, 0.0])
    p_contact = param_vector(resolve_params({"mu": 0.3}))
    y_contact = np.array([1.5e-3, 0.2e-3, 1.0, -0.01, 0.1, -0.7, 14.4, 0.1])
    print(f"RHS evaluation: {rhs_cost_ns(p_free, y_free):.1f} ns free, {rhs_cost_ns(p_contact, y_contact):.1f} ns in contact")
    print("RHS in contact, by contact law: " + ", ".join(
        f"{label} {rhs_cost_ns(p_law, y_contact):.1f} ns" for label, p_law in _law_vectors({"mu": 0.3})))
    p_ring = param_vector(resolve_params({"ring": "flexible", "mu": 0.3}))
    ring_at_rest = np.zeros(state_length(p_ring) - N_STATE)
    print(f"RHS with a flexible ring: {rhs_cost_ns(p_ring, np.concatenate([y_free, ring_at_rest])):.1f} ns free, "
          f"{rhs_cost_ns(p_ring, np.concatenate([y_contact, ring_at_rest])):.1f} ns in contact")
    scipy_atol = np.full(N_STATE, ATOL)
    scipy_atol[2] = 1e30  # theta out of the norm, as in the engine
    s = _settings()
    header = (f"{'case':<30}{'steps':>7}{'us/step':>8}{'/6RHS':>6}{'engine s':>9}{'RK45 py s':>10}{'ratio':>6}"
              f"{'RK45 jit s':>11}{'ratio':>6}{'steps':>7}{'err eng m':>10}{'err RK45':>10}")
    print(f"solve_ivp(RK45) against the engine, rtol {RTOL}, atol {ATOL}, t_end {T_END} s.  'py': the RHS as Python")
    print("source (a user's own solve_ivp model); 'jit': the engine's compiled RHS called from Python for each")
    print("evaluation.  Errors: largest |x|, |y| error against DOP853 at rtol 1e-12 at t_end (no contact) or")
    print(f"at {CONTACT_ERROR_HORIZON_S} s (contact: past the first impacts chaos, not accuracy, rules the error).")
    print(header)
    for name, given in BENCH_CASES.items():
        p = param_vector(resolve_params(given))
        t_eng, out = _engine_run(p, s)
        t_py, _ = _scipy_run(p, "RK45", RTOL, scipy_atol, python=True)
        t_sp, sol = _scipy_run(p, "RK45", RTOL, scipy_atol)
        _, ref = _scipy_run(p, "DOP853", 1e-12, 1e-15)
        horizon = T_END if given.get("ring", 1) == 0 else CONTACT_ERROR_HORIZON_S
        n_acc = out[METRIC_NAMES.index("n_accepted")]
        per_step = t_eng / n_acc * 1e6
        cost = rhs_cost_ns(p, y_contact if given.get("ring", 1) else y_free, 200_000)
        overhead = per_step * 1e3 / (6 * cost)
        print(
            f"{name:<30}{n_acc:>7.0f}{per_step:>8.3f}{overhead:>6.2f}{t_eng:>9.4f}{t_py:>10.3f}{t_py / t_eng:>6.0f}"
            f"{t_sp:>11.3f}{t_sp / t_eng:>6.0f}{sol.t.size - 1:>7d}{_engine_error(p, horizon, ref):>10.1e}"
            f"{float(np.max(np.abs(sol.sol(horizon)[:2] - ref.sol(horizon)[:2]))):>10.1e}"
        )
    throughput()
    compile_times()


def mix_block(n=200, seed=7, t_end=2.0):
    """The 200-case constant-speed mix: mu in [0, 0.4], gap in [0.5, 2] mm, speed in [1, 12] Hz."""
    rng = np.random.default_rng(seed)
    rows = [
        param_vector(resolve_params({"mu": rng.uniform(0, 0.4), "gap_mm": rng.uniform(0.5, 2.0), "speed_hz": rng.uniform(1, 12)}))
        for _ in range(n)
    ]
    return np.array(rows), settings_vector(resolve_settings({"t_end_s": t_end}))


def throughput() -> None:
    P, s = mix_block()
    OUT = np.zeros((len(P), N_METRICS))
    status = np.zeros(len(P), dtype=np.int64)
    runtime = np.zeros(len(P))
    run_block(P[:2], s, OUT[:2], status[:2], runtime[:2])
    t0 = time.perf_counter()
    run_block(P, s, OUT, status, runtime)
    wall = time.perf_counter() - t0
    print(f"throughput on the 200-case mix (t_end 2 s, default tolerances), one core: {len(P) / wall:.1f} cases/s "
          f"({wall:.2f} s; statuses {np.bincount(status, minlength=6).tolist()})")


#: A first run's compile, in a fresh process: one short case (rkf45, the default), and every loop the
#: flagship map needs (``engine.core.compile_loops`` over its plan: auto, Kelvin-Voigt, a fixed ring).
COLD_START = {
    "simulate": "import engine; engine.simulate(t_end_s=0.1)",
    "flagship": ("from engine.core import compile_loops; from engine.io.config import load_config; "
                 "from engine.sweep.grid import Plan; plan = Plan(load_config('sweeps/friction.toml')); "
                 "[compile_loops(plan.block_cases(b)[0], plan.settings[b.grid]) for b in plan.blocks]"),
}


def _fresh_process_s(code: str, cache: str) -> float:
    timed = f"import time; t = time.perf_counter(); {code}; print(time.perf_counter() - t)"
    env = dict(os.environ, RUBMAP_CACHE_DIR=cache)
    env.pop("NUMBA_CACHE_DIR", None)
    done = subprocess.run([sys.executable, "-c", timed], env=env, capture_output=True, text=True, check=True,
                          cwd=Path(__file__).resolve().parents[1])
    return float(done.stdout.split()[-1])


def compile_times() -> None:
    """Cold start (an empty compiled-code cache) and warm start of a fresh process, and the
    per-call cost of ``engine.simulate`` on a case of 0.1 ms once warm."""
    for label, code in COLD_START.items():
        with tempfile.TemporaryDirectory() as cache:
            cold = _fresh_process_s(code, cache)
            warm = _fresh_process_s(code, cache)
        print(f"fresh process, import + {label}: cold start {cold:.1f} s (compiling), warm start {warm:.2f} s")
    import engine

    engine.simulate(t_end_s=1e-4)
    best, _ = _best_of(lambda: engine.simulate(t_end_s=1e-4), repeats=50)
    print(f"engine.simulate of a 0.1-ms case, warm: {best * 1e3:.2f} ms a call (the least of 50 or more)")


#: The issue-10 cases: constant speed 2.29 Hz, gap 0.9 mm, consistent friction at v_eps 1e-3 m/s, from
#: rest; and sustained rolling alone, started from the state the case has rolled into at 2 s (the
#: impacting prelude to rolling is chaotic, so the error at the end of the whole case is erratic),
#: at v_eps 1e-3 and at the maps' 1e-2 (the flagship's median backward-rolling cell).  Name ->
#: (parameters, t_end, the time of the start state or 0 for rest).
WP_CASES = {
    "impacting, mu 0.01, 1 s": ({"mu": 0.01, "v_eps_m_s": 1e-3}, 1.0, 0.0),
    "rolling, mu 0.3, 2 s": ({"mu": 0.3, "v_eps_m_s": 1e-3}, 2.0, 0.0),
    "sustained rolling, mu 0.3, v_eps 1e-3, 0.5 s from the state at 2 s": ({"mu": 0.3, "v_eps_m_s": 1e-3}, 0.5, 2.0),
    "sustained rolling, mu 0.175, gap 0.5 mm, 4.44 Hz, v_eps 1e-2, 0.5 s from the state at 2 s": (
        {"mu": 0.175, "gap_mm": 0.5, "speed_hz": 4.441286}, 0.5, 2.0),
}
WP_RTOLS = (1e-5, 1e-6, 1e-7, 1e-8)
#: The engine's runs reach a decade further each way, so that each peer run has engine runs about as
#: accurate (BDF's error is larger per rtol than the peers', DOP853's smaller), three to a decade:
#: "at equal accuracy" takes, for each peer run, the engine's fastest run at least as accurate, and
#: with a decade between runs that run could be up to a decade more accurate than the peer's (a
#: DOP853 run at rtol 1e-7 was 200x more accurate than numbalsoda's at 1e-6, at 1.3x the time of
#: the engine's run at 1e-6, which was 2x less accurate).
WP_ENGINE_RTOLS = tuple(10.0 ** (-k / 3.0) for k in range(12, 28))
WP_ENGINE = ("rkf45", "dop853", "auto", "bdf", "rodas4")
#: scipy with the RHS as Python source is slow (seconds a run): one tolerance only.
WP_PYTHON_RTOL = 1e-6


#: A run is repeated at least 3 times and until the repeats add up to this many seconds: the
#: impacting case's runs take 0.2-0.4 ms, and the best of 3 of them moved by up to 17 % between two
#: runs of the bench on this machine.
MIN_TIMED_S = 0.1


def _best_of(fn, repeats=3, max_repeats=200):
    """The least wall time of ``fn()`` over at least ``repeats`` calls (more for a short run, see
    ``MIN_TIMED_S``), and its last result."""
    best = math.inf
    total = 0.0
    count = 0
    while count < repeats or (total < MIN_TIMED_S and count < max_repeats):
        t0 = time.perf_counter()
        result = fn()
        elapsed = time.perf_counter() - t0
        best = min(best, elapsed)
        total += elapsed
        count += 1
    return best, result


def _numbalsoda():
    """numbalsoda's (lsoda, dop853, the address of a cfunc RHS factory), or None where it is missing."""
    try:
        import numbalsoda
        from numba import carray, cfunc
    except ImportError:
        return None
    from .model.params import N_PARAMS

    @cfunc(numbalsoda.lsoda_sig)
    def rhs_c(t, u, du, q):
        rhs(t, carray(u, (N_STATE,)), carray(q, (N_PARAMS,)), carray(du, (N_STATE,)))

    return numbalsoda.lsoda, numbalsoda.dop853, rhs_c.address


def _started_at(given, t_start):
    """``given`` with the initial state set to the state the case reaches at ``t_start`` (default settings)."""
    p = param_vector(resolve_params(given))
    s = settings_vector(resolve_settings({"t_end_s": t_start}))
    rec_t, rec_y = np.zeros(2), np.zeros((2, N_STATE))
    run_case(p, s, np.zeros(N_METRICS), t_start, rec_t, rec_y)
    y = rec_y[1]
    return {**given, "x0_m": y[0], "y0_m": y[1], "theta0_rad": y[2], "phi0_rad": y[3], "vx0_m_s": y[4],
            "vy0_m_s": y[5], "phidot0_rad_s": y[7]}


def _engine_final(p, t_end, rtol, integrator):
    """The least seconds of ``run_case`` at atol = rtol 1e-3 (see ``_best_of``), (x, y)(t_end) and
    the run's attempted steps (accepted and rejected)."""
    s = settings_vector(resolve_settings({"rtol": rtol, "atol_pos": rtol * 1e-3, "atol_vel": rtol * 1e-3,
                                          "t_end_s": t_end, "integrator": integrator}))
    out = np.zeros(N_METRICS)
    rec_t, rec_y = np.zeros(2), np.zeros((2, N_STATE))
    kernel = loop_of(p, s).run_case  # timed without run_case's choice of it (microseconds of Python)

    def run():
        kernel(p, s, out, t_end, rec_t, rec_y)
        return rec_y[1, :2].copy()

    seconds, y = _best_of(run)
    return seconds, y, out[METRIC_NAMES.index("n_accepted")] + out[METRIC_NAMES.index("n_rejected")]


def _scipy_final(p, t_end, method, rtol, python):
    """Best-of-3 (1 with the Python RHS) seconds and (x, y)(t_end) of ``solve_ivp`` at atol = rtol 1e-3."""
    atol = np.full(N_STATE, rtol * 1e-3)
    atol[2] = 1e30  # theta out of the norm, as in the engine
    jacobian_too = method in ("Radau", "LSODA") and not python
    best = math.inf
    for _ in range(1 if python else 3):
        seconds, sol = _scipy_run(p, method, rtol, atol, python, t_end, jacobian_too, dense=False)
        best = min(best, seconds)
    return best, sol.y[:2, -1]


def work_precision() -> None:
    """Error at t_end against time, rtol 1e-5 to 1e-8 (the engine 1e-4 to 1e-9; atol = rtol 1e-3),
    side by side in one run."""
    print("\n== work-precision: constant speed, gap 0.9 mm unless named, consistent friction ==")
    print("error: largest |x|, |y| error at t_end against DOP853 at rtol 1e-12; atol = rtol * 1e-3; best of 3 or more")
    print(f"(numbalsoda and the engine: repeated until {MIN_TIMED_S} s);")
    print("peers at rtol 1e-5..1e-8, the engine at 1e-4..1e-9 (three to a decade) so that each peer run has engine")
    print("runs about as accurate")
    print("(scipy with the Python RHS: one run at rtol 1e-6).  scipy Radau/LSODA get the engine's analytic Jacobian.")
    peer = _numbalsoda()
    if peer is None:
        print("numbalsoda is not installed (an sdist that needs gfortran: apt-get install gfortran; "
              "pip install numbalsoda): its rows are skipped.")
    for label, (given, t_end, t_start) in WP_CASES.items():
        p = param_vector(resolve_params(_started_at(given, t_start) if t_start > 0 else given))
        y0 = np.zeros(N_STATE)
        initial_state(p, y0)
        t_eval = np.array([0.0, t_end])
        if peer is not None:
            lsoda, dop853, address = peer
            ref = dop853(address, y0, t_eval, data=p, rtol=1e-12, atol=1e-15, mxstep=10**9)[0][-1, :2]
        else:
            ref = _scipy_final(p, t_end, "DOP853", 1e-12, False)[1]
        rows = []  # (solver, rtol, seconds, error)
        attempt_cost = {}  # (integrator, rtol) -> seconds per attempted step
        for integrator in WP_ENGINE:
            for rtol in WP_ENGINE_RTOLS:
                seconds, y, attempts = _engine_final(p, t_end, rtol, integrator)
                rows.append((f"engine {integrator}", rtol, seconds, y))
                attempt_cost[integrator, rtol] = seconds / attempts
        if peer is not None:
            for name, method in (("numbalsoda LSODA", lsoda), ("numbalsoda DOP853", dop853)):
                for rtol in WP_RTOLS:
                    # mxstep high: numbalsoda's default gives up silently after 10,000 steps.
                    seconds, sol = _best_of(lambda: method(address, y0, t_eval, data=p, rtol=rtol, atol=rtol * 1e-3,
                                                           mxstep=10**9))
                    rows.append((name, rtol, seconds, sol[0][-1, :2]))
        for method in ("RK45", "DOP853", "LSODA", "Radau"):
            for rtol in WP_RTOLS:
                seconds, y = _scipy_final(p, t_end, method, rtol, False)
                rows.append((f"scipy {method} jit", rtol, seconds, y))
            seconds, y = _scipy_final(p, t_end, method, WP_PYTHON_RTOL, True)
            rows.append((f"scipy {method} py", WP_PYTHON_RTOL, seconds, y))
        print(f"\n{label}")
        print(f"{'solver':<22}{'rtol':>8}{'ms':>11}{'error m':>10}")
        table = [(name, rtol, seconds, float(np.max(np.abs(y - ref)))) for name, rtol, seconds, y in rows]
        for name, rtol, seconds, err in table:
            print(f"{name:<22}{rtol:>8.1e}{seconds * 1e3:>11.2f}{err:>10.1e}")
        for integrator in WP_ENGINE:
            print(equal_accuracy_summary(table, f"engine {integrator}"))
        loose, tight = WP_ENGINE_RTOLS[0], WP_ENGINE_RTOLS[-1]
        print(f"us per attempted step (accepted or rejected) at rtol {loose:.0e} / {tight:.0e}: " + ", ".join(
            f"{name} {attempt_cost[name, loose] * 1e6:.2f} / {attempt_cost[name, tight] * 1e6:.2f}"
            for name in WP_ENGINE))


def equal_accuracy_summary(table, engine) -> str:
    """For each peer, its time over the engine's at equal accuracy: for each of the peer's runs, the
    engine's fastest run at least as accurate; the figure is the least of those ratios (the peer's best
    showing), or n/a where the engine never reached the peer's accuracy."""
    mine = [(seconds, err) for name, _, seconds, err in table if name == engine]
    parts = []
    for peer in dict.fromkeys(name for name, *_ in table if not name.startswith("engine")):
        ratios = []
        for _, _, seconds, err in (row for row in table if row[0] == peer):
            match = [t for t, e in mine if e <= err]
            if match:
                ratios.append(seconds / min(match))
        parts.append(f"{peer} {min(ratios):.2f}x" if ratios else f"{peer} n/a")
    return f"{engine}, peer time / engine time at equal accuracy (least over the peer's runs): " + ", ".join(parts)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m engine.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--no-sweep", action="store_true", help="measure the simulation core only")
    parser.add_argument("--no-work-precision", action="store_true", help="skip the work-precision table")
    parser.add_argument("--work-precision-only", action="store_true", help="print the work-precision table only")
    parser.add_argument("--no-models", action="store_true", help="skip the flagship map under each contact model")
    parser.add_argument("--stop", action="store_true", help="only a map with its stop_beyond_model_s against it "
                        "without (two whole sweeps: about 5 minutes for the rigid ring's)")
    parser.add_argument("--config", help="with --stop or --eta: the map of sweeps/ (default rigid_ring with --stop, "
                        "friction with --eta)")
    parser.add_argument("--write", action="store_true", help="with --stop: put the rigid ring's comparison in "
                        "docs/performance.md")
    parser.add_argument("--eta", action="store_true", help="only the progress line's ETA against the time left, on "
                        "a run of --config (default friction)")
    args = parser.parse_args(argv)
    if args.eta:
        from .sweep.bench import bench_eta

        bench_eta(args.config or "friction")
        return
    if args.stop:
        from .sweep.stop_bench import bench_stop

        bench_stop(args.config or "rigid_ring", write=args.write)
        return
    if args.work_precision_only:
        work_precision()
        return
    bench_core()
    if not args.no_work_precision:
        work_precision()
    if not args.no_sweep:
        from .sweep.bench import bench_boundary, bench_models, bench_sweep

        bench_sweep()
        bench_boundary()
        if not args.no_models:
            bench_models()


if __name__ == "__main__":
    main()
