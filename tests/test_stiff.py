"""The stiff integrator: the analytic Jacobian, Rodas4's tableau and order, and the auto switch."""
import math

import numpy as np
import pytest

import engine
from jacobians import central_differences
from engine._jit import jit
from engine.cases import param_vector, resolve_params, resolve_settings, settings_vector
from engine.core import model, run_case
from engine.integrator import rodas4
from engine.integrator.rkf45 import STABILITY_BOUNDARY
from engine.integrator.settings import INTEGRATORS, SETTING_NAMES
from engine.metrics.online import METRIC_NAMES, N_METRICS
from engine.model.contact.forces import contact
from engine.model.rotor import P_GAP_M
from engine.model.state import N_STATE
from engine.model.rhs import JACOBIAN_WORK_SHAPE, jacobian, rhs


def _random_state(rng, gap):
    r = gap * rng.uniform(0.6, 1.4)  # about half the states in contact
    a = rng.uniform(0.0, 2.0 * math.pi)
    return np.array([r * math.cos(a), r * math.sin(a), rng.uniform(-10, 10), rng.uniform(-0.05, 0.05),
                     rng.normal(0, 0.2), rng.normal(0, 0.2), rng.uniform(-20, 160), rng.normal(0, 3)])


def _contact_branch(s, p):
    """Which branch of the contact law a state is on (out, in with F_n > 0, in with F_n clipped)."""
    load = contact(s, p)
    return 0 if load.pen <= 0 else (1 if load.f_n > 0 else 2)


@pytest.mark.parametrize("contact_model", ["consistent", "paper"])
@pytest.mark.parametrize("drive", ["motor", "constant_speed"])
def test_jacobian_matches_finite_differences(contact_model, drive):
    rng = np.random.default_rng(11)
    jm = np.empty((N_STATE, N_STATE))
    work = np.empty(JACOBIAN_WORK_SHAPE)
    checked = in_contact = 0
    for _ in range(1000):
        p = param_vector(resolve_params({"contact_model": contact_model, "drive": drive,
                                         "mu": rng.uniform(0, 0.5), "v_eps_m_s": 10 ** rng.uniform(-4, -1),
                                         "K_c": 10 ** rng.uniform(5, 9)}))
        s = _random_state(rng, p[P_GAP_M])
        jacobian(0.0, s, p, jm, work)
        fd, crossed = central_differences(rhs, s, p, _contact_branch)
        if crossed:  # a difference across touch-down or the F_n >= 0 clip is no derivative
            continue
        checked += 1
        in_contact += _contact_branch(s, p) != 0
        scale = np.abs(fd).max(axis=1, keepdims=True) + 1e-12
        # Central differences at a relative step of 1e-7 are good to about 1e-7 of the row's scale.
        assert np.abs(jm - fd).max() / 1.0 <= 1e-5 * scale.max() and (np.abs(jm - fd) / scale).max() < 1e-5
    assert checked > 900 and in_contact > 300


def test_jacobian_rows_of_the_positions_are_the_identity_block():
    p = param_vector(resolve_params({"mu": 0.3}))
    jm = np.empty((N_STATE, N_STATE))
    jacobian(0.0, _random_state(np.random.default_rng(1), p[P_GAP_M]), p, jm, np.empty(JACOBIAN_WORK_SHAPE))
    assert np.array_equal(jm[:4], np.hstack([np.zeros((4, 4)), np.eye(4)]))


def test_tableau_is_l_stable_and_consistent():
    # R(z) -> 0 as z -> -inf (L-stable), |R| <= 1 over the left half-plane sampled (A-stable).
    assert abs(rodas4.stability_function(-1e12)) < 1e-9
    grid = [complex(-x, y) for x in np.geomspace(1e-3, 1e4, 40) for y in np.linspace(-1e4, 1e4, 81)]
    assert max(abs(rodas4.stability_function(z)) for z in grid) <= 1.0 + 1e-12
    # R agrees with exp(z) to 4th order: the error falls 32x when z halves.
    e1, e2 = (abs(rodas4.stability_function(z) - np.exp(z)) for z in (0.1, 0.05))
    assert 25 < e1 / e2 < 40
    # Stiffly accurate: stages 5 and 6 sit at t + h, and the coefficients are Hairer's (ROCOEF).
    assert rodas4.GAMMA == 0.25 and rodas4.A[5, 4] == 1.0 and rodas4.CT.shape == (6, 5)


@jit
def _duffing(t, y, p, d):
    d[0] = y[1]
    d[1] = -y[0] - p[0] * y[0] ** 3 - p[1] * y[1]


@jit
def _duffing_jacobian(t, y, p, jm, work):
    jm[0, 0] = 0.0
    jm[0, 1] = 1.0
    jm[1, 0] = -1.0 - 3.0 * p[0] * y[0] ** 2
    jm[1, 1] = -p[1]


_duffing_rodas = rodas4.bind_rosenbrock(_duffing, _duffing_jacobian, "test_duffing", 2)


def test_observed_order_of_convergence_is_four():
    p = np.array([0.5, 0.1])
    y0 = np.array([1.0, 0.0])
    work = np.empty(1)
    ref, _ = _duffing_rodas.integrate_fixed(0.0, y0, 5.0, 20000, p, work)
    errors = [np.abs(_duffing_rodas.integrate_fixed(0.0, y0, 5.0, n, p, work)[0] - ref).max() for n in (100, 200, 400)]
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert all(3.8 < q < 4.2 for q in orders), orders


def test_local_errors_have_orders_five_and_four():
    """One step: the solution's local error is O(h^5), the embedded one's O(h^4)."""
    p = np.array([0.5, 0.1])
    y0 = np.array([1.0, 0.0])
    work = np.empty(1)
    ref = _duffing_rodas.integrate_fixed(0.0, y0, 0.2, 2000, p, work)[0]
    high, low = [], []
    for h in (0.2, 0.1):
        ref_h = _duffing_rodas.integrate_fixed(0.0, y0, h, 2000, p, work)[0]
        y1, y1_low = _duffing_rodas.integrate_fixed(0.0, y0, h, 1, p, work)
        high.append(np.abs(y1 - ref_h).max())
        low.append(np.abs(y1_low - ref_h).max())
    assert ref.shape == (2,)
    assert 4.6 < math.log2(high[0] / high[1]) < 5.4
    assert 3.6 < math.log2(low[0] / low[1]) < 4.4


def test_a_stiff_mode_is_damped_in_one_step():
    """A damped oscillator 1e6 times faster than the step: one step removes it (R(inf) = 0)."""
    omega = 1e6
    p = np.array([0.0, 0.0])

    @jit
    def stiff(t, y, q, d):
        d[0] = y[1]
        d[1] = -omega * omega * y[0] - 2.0 * omega * y[1]

    @jit
    def stiff_jacobian(t, y, q, jm, work):
        jm[0, 0] = 0.0
        jm[0, 1] = 1.0
        jm[1, 0] = -omega * omega
        jm[1, 1] = -2.0 * omega

    bound = rodas4.bind_rosenbrock(stiff, stiff_jacobian, "test_stiff_oscillator", 2)
    y1, _ = bound.integrate_fixed(0.0, np.array([1.0, 0.0]), 1.0, 1, p, np.empty(1))
    # R(z) = O(1/z) for Rodas4 (R(inf) = 0): at h|lambda| ~ 1e6 what survives is ~1e-5 of the start.
    # An explicit step of this length would multiply it by about z^6 / 720, 1e33.
    assert abs(y1[0]) < 1e-4


@pytest.mark.parametrize("n_state", [8, 12])
def test_the_reduced_newton_matrix_is_factored_and_solved(n_state):
    """The 4x4 (rotor) and 6x6 (flexible ring) LU of g^2 I - g J_v - J_q that Rodas4 and BDF solve
    with: compiled for its size, pivoting, U's diagonal held as reciprocals.  A wrong pivot swap,
    a reciprocal misapplied or a loop bound off by one leaves a residual far above rounding."""
    bound = model().method("rodas4") if n_state == 8 else rodas4.bind_rosenbrock(
        _duffing, _duffing_jacobian, "test_lu12", 12)
    m = n_state // 2
    q, v = list(bound.positions), list(bound.velocities)
    rng = np.random.default_rng(11)
    pivoted = 0
    for _ in range(300):
        jm = rng.normal(size=(n_state, n_state)) * 10.0 ** rng.uniform(-3, 5)
        g = 10.0 ** rng.uniform(-1, 3)
        lu, piv = np.empty((m, m)), np.empty(m, dtype=np.int64)
        assert bound.factor_reduced(jm, g, lu, piv)
        pivoted += bool(np.any(piv != np.arange(m)))
        r = rng.normal(size=n_state)
        b = r[m:].copy()
        bound.lu_solve_tail(lu, piv, r)
        reduced = g * g * np.eye(m) - g * jm[np.ix_(v, v)] - jm[np.ix_(v, q)]
        # Partial pivoting is backward stable: the residual is rounding times |S| |x|, whatever
        # the condition number (the random matrices reach 1e8).
        residual = np.linalg.norm(reduced @ r[m:] - b)
        assert residual <= 1e-12 * np.linalg.norm(reduced) * np.linalg.norm(r[m:])
    assert pivoted > 100  # the row swaps ran
    singular = np.zeros((n_state, n_state))
    singular[np.ix_(v, q)] = 4.0 * np.eye(m)  # J_q = g^2 I at g = 2: S = 0
    assert not bound.factor_reduced(singular, 2.0, np.empty((m, m)), np.empty(m, dtype=np.int64))


def test_an_odd_state_is_refused():
    with pytest.raises(ValueError, match="even length"):
        rodas4.bind_rosenbrock(_duffing, _duffing_jacobian, "test_odd", 3)


def _run(given, t_end, integrator, rtol=1e-6, atol=None):
    atol = rtol * 1e-3 if atol is None else atol
    p = param_vector(resolve_params(given))
    s = settings_vector(resolve_settings({"rtol": rtol, "atol_pos": atol, "atol_vel": atol, "t_end_s": t_end,
                                          "integrator": integrator}))
    out = np.zeros(N_METRICS)
    rec_t, rec_y = np.zeros(2), np.zeros((2, N_STATE))
    status, _ = run_case(p, s, out, t_end, rec_t, rec_y)
    return status, dict(zip(METRIC_NAMES, out)), rec_y[1]


ROLLING = {"mu": 0.3, "v_eps_m_s": 1e-3}
IMPACTING = {"mu": 0.01, "v_eps_m_s": 1e-3}


def test_each_integrator_reports_its_own_steps():
    _, rk, _ = _run(ROLLING, 2.0, "rkf45")
    assert rk["implicit_steps"] == rk["n_switches"] == rk["n_jacobians"] == rk["implicit_time_s"] == 0
    _, ro, _ = _run(ROLLING, 2.0, "rodas4")
    assert ro["implicit_steps"] == ro["n_accepted"] and ro["n_switches"] == 0
    assert ro["implicit_time_s"] == pytest.approx(2.0)
    # One Jacobian per attempt from a new state: every accepted step, and no more than the attempts.
    assert ro["n_accepted"] <= ro["n_jacobians"] <= ro["n_accepted"] + ro["n_rejected"]


def test_auto_switches_to_bdf_in_rolling_and_not_out_of_contact():
    _, auto, _ = _run(ROLLING, 2.0, "auto")
    assert auto["n_switches"] >= 1 and 0 < auto["implicit_time_s"] < 2.0
    # The case rolls in the second half; most of that is integrated implicitly.
    assert auto["implicit_time_s"] > 0.25 * auto["win_contact_fraction"]
    _, free, _ = _run({"ring": 0}, 2.0, "auto")
    assert free["n_switches"] == 0 and free["implicit_steps"] == 0  # no stiffness without contact


def test_rolling_takes_fewer_steps_with_rodas4_at_no_less_accuracy():
    _, _, ref = _run(ROLLING, 2.0, "rkf45", rtol=1e-11)
    _, rk, y_rk = _run(ROLLING, 2.0, "rkf45", rtol=1e-6)
    _, ro, y_ro = _run(ROLLING, 2.0, "rodas4", rtol=1e-6)
    assert ro["n_accepted"] < 0.6 * rk["n_accepted"]
    assert np.abs(y_ro[:2] - ref[:2]).max() <= np.abs(y_rk[:2] - ref[:2]).max()


@pytest.mark.parametrize("contact_model", ["consistent", "paper"])
@pytest.mark.parametrize("integrator", ["rodas4", "auto", "dop853"])
def test_impacts_stay_resolved(integrator, contact_model):
    """The touch-down guard works in every method: the impact count matches a tight reference."""
    given = {**IMPACTING, "contact_model": contact_model}
    _, ref, _ = _run(given, 1.0, "rkf45", rtol=1e-10)
    status, m, _ = _run(given, 1.0, integrator)
    assert status == 0
    assert m["n_impacts"] == ref["n_impacts"] > 3
    # The largest penetration is found inside the step, on its Hermite curve (engine.metrics.online),
    # so it holds however long the steps are (DOP853's in contact are several times RKF45's); 1 %:
    # the impacts' speeds themselves move with the integration (measured 0.15 % for DOP853).
    assert m["pen_max_m"] == pytest.approx(ref["pen_max_m"], rel=1e-2)


def test_dop853_lands_on_touch_downs_and_lift_offs():
    """DOP853 ends a step on each touch-down and where the normal force falls to zero
    (``engine.core.LANDED_FRACTION``) instead of stepping across the jump and the kink: few rejected
    attempts an impact, and an error at t_end that keeps falling with rtol."""
    _, ref, y_ref = _run(IMPACTING, 1.0, "dop853", rtol=1e-12)
    errors = []
    for rtol in (1e-6, 1e-8):
        status, m, y = _run(IMPACTING, 1.0, "dop853", rtol=rtol)
        assert status == 0 and m["n_impacts"] == ref["n_impacts"] > 5
        # Stepping across them took 18 rejected attempts an impact (142 for 8 impacts at rtol 1e-6, 107
        # of them on steps that crossed a touch-down or a lift-off); landing, 52 and 53.
        assert m["n_rejected"] < 9 * m["n_impacts"]
        errors.append(np.abs(y[:2] - y_ref[:2]).max())
    # Stepping across them, the error was 7.2e-8 m at rtol 1e-6 and 1.7e-10 m at 1e-8 (measured
    # 1.1e-9 and 1.1e-11 landing; the reference agrees with numbalsoda's DOP853 at rtol 1e-13 to 1e-13 m).
    assert errors[0] < 1e-8 and errors[1] < 1e-10


def test_landing_tells_the_law_of_the_touch_down_first():
    """A law with memory (Hunt-Crossley's approach speed) is told of a landed touch-down before the
    step from it: told only after it, that step ran on the speed of the impact before (the velocity
    error after the first impact was 1.7e-8 m/s at rtol 1e-8; told first, 2.8e-12)."""
    given = {"mu": 0.05, "contact_law": "hunt_crossley"}
    _, _, ref = _run(given, 0.315, "dop853", rtol=1e-13)
    _, m, y = _run(given, 0.315, "dop853", rtol=1e-8)
    assert m["n_impacts"] == 1
    assert np.abs(y[4:6] - ref[4:6]).max() < 1e-10


def test_integrator_setting_takes_names_and_refuses_others():
    assert resolve_settings({"integrator": "auto"})["integrator"] == 1.0
    assert resolve_settings({})["integrator"] == 0.0
    with pytest.raises(ValueError, match="integrator.*one of"):
        resolve_settings({"integrator": "radau"})
    metrics = engine.simulate(integrator="rodas4", t_end_s=0.2, mu=0.3)
    assert metrics["implicit_steps"] == metrics["n_accepted"] > 0


def test_stability_boundary_of_rkf45():
    # The 5th-order propagated Fehlberg pair leaves its stability region at h lambda = -3.68.
    assert 3.6 < STABILITY_BOUNDARY < 3.75


SMOKE_COLUMNS = ("win_amp_mean_m", "amp_max_m", "peak_amp_m", "win_fn_mean_n", "win_contact_fraction",
                 "torque_mean_nm", "win_pen_max_m")


def _smoke_labels(integrator, **settings):
    from engine.core import run_block
    from engine.io.config import load_config
    from engine.metrics.classify import classify
    from engine.sweep.grid import Plan

    plan = Plan(load_config("sweeps/smoke.toml"))
    regimes, columns = [], []
    for block in plan.blocks:
        P, _ = plan.block_cases(block)
        s = plan.settings[block.grid].copy()
        s[SETTING_NAMES.index("integrator")] = INTEGRATORS[integrator]
        for name, value in settings.items():
            s[SETTING_NAMES.index(name)] = value
        out = np.zeros((len(P), N_METRICS))
        status = np.zeros(len(P), dtype=np.int64)
        run_block(P, s, out, status, np.zeros(len(P)))
        regimes += list(classify(P, out, status)["regime"])
        columns.append(out[:, [METRIC_NAMES.index(c) for c in (*SMOKE_COLUMNS, "n_accepted")]])
    return regimes, np.vstack(columns)


@pytest.mark.parametrize("auto_tolerances", [(1e-6, 1e-9, 1e-6), (1e-8, 1e-13, 1e-10)])  # the defaults, friction.toml's
def test_auto_gives_the_smoke_maps_regimes_and_columns(auto_tolerances):
    """auto (at rtol 1e-6 and 1e-5) against rkf45 (at the default 1e-6) on every smoke-map case, with
    rkf45 at rtol 1e-9 as the reference.  Every case: the same regime.  Cases that settle (rolling, no contact):
    auto's window columns no farther from the reference than rkf45's own, or within 1.5 % of it
    (measured: auto within 0.3 % at 1e-6; at 1e-5 within 13 %, in the rolling case's small mean
    torque, where rkf45 is 33 % off).  Impacting cases are chaotic: their trajectories part at any
    tolerance (docs/convergence.md), so there the test is on the median deviation over cases and
    columns, below 1 % (measured: auto 0.10 % / 0.14 %, rkf45 0.03 %).
    auto takes fewer steps than rkf45 (DOP853's are longer, and BDF's in sustained contact)."""
    regimes_rk, cols_rk = _smoke_labels("rkf45")
    regimes_ref, cols_ref = _smoke_labels("rkf45", rtol=1e-9, atol_pos=1e-12, atol_vel=1e-9)
    rtol, atol_pos, atol_vel = auto_tolerances
    regimes_auto, cols_auto = _smoke_labels("auto", rtol=rtol, atol_pos=atol_pos, atol_vel=atol_vel)
    k = len(SMOKE_COLUMNS)
    assert cols_auto[:, k].sum() < 0.6 * cols_rk[:, k].sum()
    assert regimes_auto == regimes_rk == regimes_ref
    ref, auto, rk = cols_ref[:, :k], cols_auto[:, :k], cols_rk[:, :k]
    chaotic = np.array([r == "impacting" for r in regimes_ref])
    assert 0 < chaotic.sum() < len(chaotic)
    both_nan = np.isnan(ref) & np.isnan(auto)  # NaN: a window that never opened
    allowed = np.maximum(np.abs(rk - ref), 0.015 * np.abs(ref)) + 1e-9
    assert np.all(((np.abs(auto - ref) <= allowed) | both_nan)[~chaotic])
    relative = np.abs(auto - ref) / np.maximum(np.abs(ref), 1e-12)
    assert np.nanmedian(relative[chaotic]) < 0.01
