"""The contact laws as plug-ins: registration and dispatch, bounds, and the Hunt-Crossley law's physics."""
import math

import numpy as np
import pytest

import engine
from engine.cases import param_vector, resolve_params, resolve_settings, settings_vector
from engine.core import case_loop, run_case
from engine.integrator.status import NONFINITE, STATUS_NAMES
from engine.metrics.online import N_METRICS
from engine.model.contact import forces, hunt_crossley
from engine.model.contact.registry import HUNT_CROSSLEY, KELVIN_VOIGT, LAWS
from engine.model.params import LAW_BASES, LAW_MEMORY
from engine.model.stator.registry import RING_FIXED
from engine.model.rotor import P_CONTACT_LAW
from engine.model.state import N_STATE


@pytest.mark.parametrize("code", range(len(LAWS)))
def test_every_registered_law_is_dispatched(code):
    law = LAWS[code]
    p = param_vector(resolve_params({"contact_law": law.NAME}))
    for pen, rate in ((1e-5, 0.0), (2e-4, 0.05), (3e-6, -0.02)):
        expected = law.normal_force(pen, rate, p, LAW_BASES[code], LAW_MEMORY[code])
        assert math.isfinite(expected)
        assert forces.for_law(forces.normal_force, code)(pen, rate, p) == expected
        assert forces.for_law(forces.normal_force_partials, code)(pen, rate, p) == law.normal_force_partials(
            pen, rate, p, LAW_BASES[code], LAW_MEMORY[code])
        for other in set(range(len(LAWS))) - {code}:  # another law's kernel never gives this law's force
            assert math.isnan(forces.for_law(forces.normal_force, other)(pen, rate, p))


@pytest.mark.parametrize("value", ["hertz", 7, 0.5, True])
def test_an_unknown_law_is_refused_with_its_name(value):
    with pytest.raises(ValueError, match="contact_law"):
        resolve_params({"contact_law": value})


def test_the_kernel_never_falls_back_to_another_law():
    # A vector that skipped validation, with a code no law has, is refused by name.
    p = param_vector(resolve_params({"mu": 0.01}))
    p[P_CONTACT_LAW] = 7.0
    s = settings_vector(resolve_settings({"t_end_s": 1.0}))
    out = np.empty(N_METRICS)
    with pytest.raises(ValueError, match="contact_law code 7"):
        run_case(p, s, out, 0.0, np.empty(0), np.empty((0, N_STATE)))
    # A Hunt-Crossley case in the loop compiled for Kelvin-Voigt (an impacting case: mu 0.01) gets
    # NaN forces from every law kernel and ends non-finite, never with Kelvin-Voigt's force.
    p = param_vector(resolve_params({"mu": 0.01, "contact_law": "hunt_crossley"}))
    assert math.isnan(forces.normal_force(1e-5, 0.0, p)) and math.isnan(forces.contact_time(1.0, 0.1, p))
    status, _ = case_loop(RING_FIXED, KELVIN_VOIGT, 0).run_case(p, s, out, 0.0, np.empty(0), np.empty((0, N_STATE)))
    assert STATUS_NAMES[status] == STATUS_NAMES[NONFINITE]
    status, _ = run_case(p, s, out, 0.0, np.empty(0), np.empty((0, N_STATE)))  # its own loop
    assert STATUS_NAMES[status] == "ok"


@pytest.mark.parametrize("key, value, rule", [("restitution", 1.5, "in (0, 1]"), ("restitution", 0.0, "in (0, 1]"),
                                              ("hc_exponent", 0.5, "in [1, 3]"), ("K_hc", -1.0, "> 0"),
                                              ("C_c", -0.1, ">= 0"), ("hc_damping", "linear", "hc_damping")])
def test_a_law_parameter_out_of_its_bounds_is_refused(key, value, rule):
    with pytest.raises(ValueError, match=key) as info:
        resolve_params({"contact_law": "hunt_crossley", key: value})
    assert rule in str(info.value) and (str(value) in str(info.value))


@pytest.mark.parametrize("e", [0.1, 0.5, 0.8, 0.95, 0.999])
def test_exact_alpha_inverts_the_restitution_relation(e):
    alpha = hunt_crossley.exact_alpha(e)
    assert alpha * (1 + e) == pytest.approx(math.log((1 + alpha) / (1 - alpha * e)), rel=1e-12)
    assert hunt_crossley.restitution(alpha) == pytest.approx(e, rel=1e-9)
    # The published forms sit below it: they under-damp, more so for a low e.
    assert 1.5 * (1 - e) < alpha and 0.75 * (1 - e * e) < alpha


def _head_on(v, form, n, e, k=1e6):
    """The rebound speed over the approach speed of the disk thrown radially at the ring, alone: no
    unbalance, no friction, a shaft too soft to matter during the contact."""
    common = dict(contact_law="hunt_crossley", hc_damping=form, hc_exponent=n, restitution=e, K_hc=k,
                  m_e=0.0, mu=0.0, k_b=1e-6, c_b=0.0, speed_hz=1.0)
    p = param_vector(resolve_params(common))
    m = 2.5
    duration = forces.for_law(forces.contact_time, HUNT_CROSSLEY)(m, v, p)
    gap = 0.9e-3
    lead = 1e-4
    row, traj = engine.simulate(x0_m=gap - v * lead, vx0_m_s=v, t_end_s=lead + 1.5 * duration,
                                rtol=1e-9, atol_pos=1e-14, atol_vel=1e-11, record=duration / 400, **common)
    assert row["status"] == "ok" and row["n_impacts"] >= 1
    pen = traj["pen_m"].to_numpy()
    touched = np.flatnonzero(pen > 0)
    after = np.flatnonzero((np.arange(len(pen)) > touched[0]) & (pen <= 0))
    assert len(after), "the disk must have left the ring"
    # In free flight after the lift-off the speed stays (the shaft's 1e-6 N/m aside).
    return -traj["vx_m_s"].iloc[after[0]] / v


#: The damping forms as their papers give them: Hunt & Crossley (1975), Lankarani & Nikravesh (1990).
TEXTBOOK_ALPHA = {"hunt_crossley": lambda e: 1.5 * (1.0 - e), "lankarani_nikravesh": lambda e: 0.75 * (1.0 - e * e)}


@pytest.mark.parametrize("n", [1.0, 1.5])
@pytest.mark.parametrize("form, e", [("exact", 0.8), ("exact", 0.5), ("hunt_crossley", 0.8),
                                     ("lankarani_nikravesh", 0.8)])
def test_a_head_on_impact_rebounds_with_the_chosen_restitution_at_any_speed(form, e, n):
    """The rebound the engine's impact gives is what its published form promises: e itself for the
    exact alpha, and for Hunt-Crossley's alpha = 3(1 - e)/2 (1975) and Lankarani-Nikravesh's
    3(1 - e^2)/4 (1990) the rebound of that alpha, integrated here by scipy: none of the expected
    values comes from the engine's own alpha."""
    p = param_vector(resolve_params({"contact_law": "hunt_crossley", "hc_damping": form, "restitution": e}))
    if form == "exact":
        predicted = e
    else:
        alpha = TEXTBOOK_ALPHA[form](e)
        assert hunt_crossley.damping_alpha(p, LAW_BASES[1]) == pytest.approx(alpha, rel=1e-12)
        predicted = float(_rebound_of_alpha(alpha, n))
    for v in (0.01, 0.1, 1.0):
        # Measured within 5e-7 of the phase-plane prediction (rtol 1e-9); 1e-4, well inside the
        # issue's 1 %, leaves room for the touch-down speed's linear interpolation across a step.
        assert _head_on(v, form, n, e) == pytest.approx(predicted, rel=1e-4), (form, e, n, v)


def test_the_force_is_continuous_at_touch_down_unlike_kelvin_voigt():
    hc = param_vector(resolve_params({"contact_law": "hunt_crossley"}))
    kv = param_vector(resolve_params({}))
    assert forces.for_law(forces.normal_force, HUNT_CROSSLEY)(1e-12, 0.1, hc) < 1e-5  # K p (1 + ...) -> 0
    assert forces.normal_force(1e-12, 0.1, kv) == pytest.approx(0.01, rel=1e-3)  # C_c p' = 0.1 * 0.1


def test_hunt_crossley_without_damping_is_kelvin_voigt_without_damping():
    # n = 1 and e = 1 (alpha = 0) make F_n = K p, which is Kelvin-Voigt with C_c = 0: the same case,
    # step for step.
    common = dict(mu=0.01, t_end_s=1.0)
    kv = engine.simulate(C_c=0.0, K_c=2e6, **common)
    hc = engine.simulate(contact_law="hunt_crossley", K_hc=2e6, hc_exponent=1.0, restitution=1.0, **common)
    for key in ("n_accepted", "n_impacts", "amp_max_m", "pen_max_m", "fn_max_n", "win_amp_mean_m", "whirl_ratio"):
        assert hc[key] == pytest.approx(kv[key], rel=1e-12, abs=1e-300), key
    # And as the damping vanishes (e -> 1), its force tends to that one's, at any state of an impact.
    undamped = param_vector(resolve_params({"C_c": 0.0, "K_c": 2e6}))
    for e, closeness in ((0.99, 1e-1), (0.9999, 1e-3)):
        near = param_vector(resolve_params({"contact_law": "hunt_crossley", "K_hc": 2e6, "restitution": e,
                                            "hc_damping": "exact"}))
        forces.for_law(forces.touch_down, HUNT_CROSSLEY)(0.1, near)  # an impact at 0.1 m/s, under way
        for pen, rate in ((1e-5, 0.05), (2e-5, -0.03), (5e-6, 0.1)):
            assert forces.for_law(forces.normal_force, HUNT_CROSSLEY)(pen, rate, near) == pytest.approx(
                forces.normal_force(pen, rate, undamped), rel=closeness)


def _energy_mismatch(rtol, t0=3.0, t1=3.3, dt=2e-5):
    """(E(t1) - E(t0) - work of the non-conservative loads) / the drive's work, over a window of
    backward rolling under Hunt-Crossley with n = 1.5.  E is the kinetic energy 1/2 q'^T M(alpha) q'
    plus the shaft's and the contact's potential K p^(n+1) / (n+1); the loads are the drive's torque,
    the shaft's damping, friction and the contact's damping F_n - K p^n."""
    from scipy.integrate import simpson
    from test_model import _matrix_form

    law = dict(contact_law="hunt_crossley", hc_exponent=1.5, K_hc=1e7, restitution=0.8, hc_damping="exact")
    row, tr = engine.simulate(mu=0.4, speed_hz=2.29, t_end_s=t1, rtol=rtol, atol_pos=rtol * 1e-3, atol_vel=rtol,
                              record=dt, **law)
    assert row["regime"] == "backward_rolling"
    prm = resolve_params({"mu": 0.4, **law})
    tr = tr[tr.t_s >= t0]
    y = tr[["x_m", "y_m", "theta_rad", "phi_rad", "vx_m_s", "vy_m_s", "omega_rad_s", "phi_dot_rad_s"]].to_numpy()
    k, n = prm["K_hc"], prm["hc_exponent"]
    pen = np.maximum(tr["pen_m"].to_numpy(), 0.0)
    pen_rate = (y[:, 0] * y[:, 4] + y[:, 1] * y[:, 5]) / np.hypot(y[:, 0], y[:, 1])
    kinetic = np.array([0.5 * s[4:] @ _matrix_form(s, prm)[0] @ s[4:] for s in y])
    energy = (kinetic + 0.5 * prm["k_b"] * (y[:, 0] ** 2 + y[:, 1] ** 2) + 0.5 * prm["k_t"] * y[:, 3] ** 2
              + k * pen ** (n + 1) / (n + 1))
    drive = tr["torque_nm"].to_numpy() * y[:, 6]
    power = (drive - prm["c_b"] * (y[:, 4] ** 2 + y[:, 5] ** 2) - prm["c_t"] * y[:, 7] ** 2
             - tr["friction_power_w"].to_numpy() - (tr["fn_n"].to_numpy() - k * pen ** n) * pen_rate)
    t = tr["t_s"].to_numpy()
    return abs(energy[-1] - energy[0] - simpson(power, x=t)) / simpson(np.abs(drive), x=t)


def test_energy_balance_holds_to_the_integrators_tolerance_over_a_rolling_window():
    loose, tight = _energy_mismatch(1e-6), _energy_mismatch(1e-8)
    # Measured 8.6e-7 at rtol 1e-6 and 8.3e-9 at 1e-8 (Simpson's rule on 2e-5 s samples is finer still):
    # the balance closes as the tolerance does, so a wrong potential or dissipation term would show.
    # It needs the trajectory's F_n to be the run's, with the touch-down speed each sample used.
    assert loose < 1e-5
    assert tight < loose / 20


def test_the_model_pages_restitutions_of_the_published_forms_are_computed():
    import pathlib

    readme = (pathlib.Path(__file__).parents[1] / "docs" / "model.md").read_text()
    hc, ln = hunt_crossley.restitution(1.5 * (1 - 0.8)), hunt_crossley.restitution(0.75 * (1 - 0.8**2))
    assert f"give {hc:.3f} and {ln:.3f} for e = 0.8" in readme


def test_stribeck_friction_falls_from_the_static_to_the_kinetic_coefficient():
    from engine.model.rotor import P_MU

    def state(v_slip):  # in contact at (1 mm, 0), not spinning: the slip is R psi'
        return np.array([1.0e-3, 0.0, 0.0, 0.0, 0.0, v_slip, 0.0, 0.0])

    coulomb = param_vector(resolve_params({"mu": 0.2, "v_eps_m_s": 1e-5}))
    stribeck = param_vector(resolve_params({"mu": 0.2, "v_eps_m_s": 1e-5, "friction": "stribeck", "mu_static": 0.5,
                                            "v_stribeck_m_s": 0.01}))
    for v, mu in ((1e-3, 0.2 + 0.3 * math.exp(-0.01)), (0.01, 0.2 + 0.3 * math.exp(-1.0)), (0.1, 0.2)):
        load = forces.contact(state(v), stribeck)
        regularised = v / math.sqrt(v * v + 1e-10)  # sgn_eps(v) at v_eps = 1e-5
        # The tangent at (x, 0) is y: |F_y| is the friction force.
        assert abs(load.f_y) / load.f_n == pytest.approx(mu * regularised, rel=1e-12)
    # mu_static = mu is Coulomb's law exactly.
    from engine.model.rotor import P_MU_STATIC

    same = stribeck.copy()
    same[P_MU_STATIC] = same[P_MU]
    assert forces.contact(state(0.003), same) == forces.contact(state(0.003), coulomb)
    with pytest.raises(ValueError, match="friction"):
        resolve_params({"friction": "stribeck", "contact_model": "paper"})


def _rebound_of_alpha(alpha, n=1.0):
    """The restitution of a free head-on impact m x'' = -K x^n (1 + alpha x'/v0), integrated by scipy
    alone (units with m = K = v0 = 1: the ratio depends on alpha only)."""
    from scipy.integrate import solve_ivp

    def rhs(t, y):
        x, v = y
        return [v, -(max(x, 0.0) ** n) * (1.0 + alpha * v)]

    def lift_off(t, y):
        return y[0]

    lift_off.terminal, lift_off.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 100.0), [1e-12, 1.0], events=lift_off, rtol=1e-11, atol=1e-14)
    return -sol.y_events[0][0][1]


@pytest.mark.parametrize("form, alpha_at_zero", [("hunt_crossley", 1.5), ("lankarani_nikravesh", 0.75)])
def test_a_restitution_below_what_its_damping_form_can_give_is_refused(form, alpha_at_zero):
    """Hunt-Crossley's alpha = 3(1-e)/2 is at most 3/2, Lankarani-Nikravesh's 3(1-e^2)/4 at most 3/4:
    no impact under them ends below the restitution of that alpha (0.488 and 0.663, integrated here
    by scipy), so asking for less would silently run another restitution."""
    floor = float(_rebound_of_alpha(alpha_at_zero))
    assert floor == pytest.approx({"hunt_crossley": 0.4877, "lankarani_nikravesh": 0.6630}[form], abs=2e-4)
    assert hunt_crossley.least_restitution(hunt_crossley.DAMPING_FORMS[form]) == pytest.approx(floor, rel=1e-6)
    base = {"contact_law": "hunt_crossley", "hc_damping": form}
    with pytest.raises(ValueError, match=f"'restitution' = {floor * 0.99!r} is below what hc_damping = '{form}'"):
        resolve_params({**base, "restitution": floor * 0.99})
    resolve_params({**base, "restitution": floor * 1.01})  # within what the form gives
    with pytest.raises(ValueError, match=f"below what hc_damping = '{form}' can give.*: raise it, or use hc_damping = 'exact'$"):
        resolve_params({**base, "restitution": floor * 0.99})
    with pytest.raises(ValueError, match="below what hc_damping = 'exact' can give.*: raise it$"):  # not 'exact' again
        resolve_params({**base, "hc_damping": "exact", "restitution": 1e-300})  # beyond exact_alpha's bracket
    resolve_params({**base, "hc_damping": "exact", "restitution": 1e-3})


def test_hunt_crossleys_damping_in_steady_rolling_stays_within_what_its_reference_speed_sets():
    """The issue's case: rolling from rest at 2.29 Hz and 0.9 mm began with a touch-down of about
    2 mm/s, and under a bare v0 the roll was damped as that impact (a damping ratio near 30).  The
    damping divides by max(v0, hc_v_ref_m_s): in the roll it stays within the ratio v_ref sets."""
    given = dict(contact_law="hunt_crossley", mu=0.2, gap_mm=0.9, speed_hz=2.29, t_end_s=6.0)
    alpha, k, m1 = 1.5 * (1 - 0.8), 1e6, 2.5 + 0.03  # the defaults: e = 0.8 under Hunt and Crossley's form

    def window_ratio(v_ref, regime):
        row, traj = engine.simulate(**given, hc_v_ref_m_s=v_ref, record=1e-3)
        assert row["regime"] == regime and row["win_contact_fraction"] >= 0.95  # a full rub: sustained contact
        window = traj[traj["t_s"] >= row["win_start_s"]]
        pen = window["pen_m"].clip(lower=0.0)
        v0 = np.maximum(window["hc_impact_speed"], v_ref)  # what the damping divides by
        return (alpha * k * pen / v0 / (2 * np.sqrt(k * m1))).max(), (pen.max(), window["hc_impact_speed"].min())

    v_ref = 0.01
    ratio, (pen_max, v0_min) = window_ratio(v_ref, "backward_rolling")
    assert ratio <= alpha * k * pen_max / v_ref / (2 * np.sqrt(k * m1)) * (1 + 1e-12)  # within what v_ref sets
    # With the old floor of 1 mm/s the same start keeps its slow touch-down's v0 in the sustained contact
    # that follows, damped several times more than v_ref allows (and held in a forward rub by it).
    bare, (pen_bare, v0_bare) = window_ratio(1e-3, "forward_rub")
    assert v0_bare < 0.5 * v_ref and bare > 2 * alpha * k * pen_bare / v_ref / (2 * np.sqrt(k * m1))
