"""The flexible stator ring: its Jacobian, its closed forms, its limit k_s -> inf, and dry whip."""
import math

import numpy as np
import pytest

import engine
from jacobians import central_differences
from engine.cases import param_vector, resolve_params
from engine.model.contact.forces import contact, touch_down
from engine.model.rotor import P_GAP_M
from engine.core import model_of
from engine.model.state import I_VX, I_X
from engine.model.stator.flexible import I_VXS, I_XS, JACOBIAN_WORK_SHAPE, N_STATE_RING

M1 = 2.5 + 0.03  # disk and unbalance


def _branch(s, p):
    load = contact(s, p)
    return 0 if load.pen <= 0 else (1 if load.f_n > 0 else 2)


@pytest.mark.parametrize("law", ["kelvin_voigt", "hunt_crossley"])
@pytest.mark.parametrize("contact_model", ["consistent", "paper"])
@pytest.mark.parametrize("drive", ["motor", "constant_speed"])
def test_the_ring_jacobian_matches_finite_differences(law, contact_model, drive):
    rng = np.random.default_rng(5)
    jm = np.empty((N_STATE_RING, N_STATE_RING))
    work = np.empty(JACOBIAN_WORK_SHAPE)
    checked = in_contact = 0
    for _ in range(300):
        p = param_vector(resolve_params({
            "ring": "flexible", "contact_law": law, "contact_model": contact_model, "drive": drive,
            "mu": rng.uniform(0, 0.5), "v_eps_m_s": 10 ** rng.uniform(-3, -1), "K_c": 10 ** rng.uniform(5, 8),
            "K_hc": 10 ** rng.uniform(5, 8), "hc_exponent": rng.choice([1.0, 1.5]),
            "k_s": 10 ** rng.uniform(3, 7), "m_s": rng.uniform(0.1, 2.0), "c_s": rng.uniform(0, 50),
            # Stribeck's mu(v_s) only under the consistent model (the printed law refuses it).
            "friction": "stribeck" if contact_model == "consistent" and rng.uniform() < 0.5 else "coulomb",
            "mu_static": rng.uniform(0, 0.6), "v_stribeck_m_s": 10 ** rng.uniform(-3, -1)}))
        m = model_of(p)  # the kernels of the case's law
        m.bind(touch_down)(0.05, p)  # an impact under way: Hunt-Crossley's v0 is held
        gap = p[P_GAP_M]
        r, a = gap * rng.uniform(0.6, 1.4), rng.uniform(0, 2 * math.pi)
        s = np.array([r * math.cos(a), r * math.sin(a), rng.uniform(-10, 10), rng.uniform(-0.05, 0.05),
                      rng.normal(0, 0.2), rng.normal(0, 0.2), rng.uniform(-20, 160), rng.normal(0, 3),
                      rng.normal(0, 1e-3), rng.normal(0, 1e-3), rng.normal(0, 0.1), rng.normal(0, 0.1)])
        m.jacobian(0.0, s, p, jm, work)
        fd, crossed = central_differences(m.rhs, s, p, _branch)
        if crossed:  # a difference across touch-down or the F_n >= 0 clip is no derivative
            continue
        checked += 1
        in_contact += _branch(s, p) != 0
        scale = np.abs(fd).max(axis=1, keepdims=True) + 1e-12
        # Central differences at a relative step of 1e-7 are good to about 1e-7 of the row's scale.
        assert (np.abs(jm - fd) / scale).max() < 1e-5
    assert checked > 250 and in_contact > 80


def test_the_coupled_natural_frequencies_with_the_disk_held_in_contact():
    # Linearised about a closed contact on the x axis (no friction, no unbalance, no damping), the
    # radial motion is two masses, the disk m1 on k_b and the ring m_s on k_s, coupled by K_c:
    # omega^2 are the eigenvalues of M^-1 K, K = [[k_b + K_c, -K_c], [-K_c, K_c + k_s]].
    k_b, k_c, k_s, m_s = 506.1, 1e6, 3e5, 0.38
    p = param_vector(resolve_params({"ring": "flexible", "mu": 0.0, "m_e": 0.0, "c_b": 0.0, "c_t": 0.0, "C_c": 0.0,
                                     "c_s": 0.0, "K_c": k_c, "k_s": k_s, "m_s": m_s}))
    m1 = 2.5
    stiffness = np.array([[(k_b + k_c) / m1, -k_c / m1], [-k_c / m_s, (k_c + k_s) / m_s]])
    expected = np.sqrt(np.linalg.eigvals(stiffness).real)
    s = np.zeros(N_STATE_RING)
    s[I_X] = p[P_GAP_M] + 2e-5  # pressed in by 20 um
    s[6] = 2 * math.pi * 2.29
    jm = np.empty((N_STATE_RING, N_STATE_RING))
    model_of(p).jacobian(0.0, s, p, jm, np.empty(JACOBIAN_WORK_SHAPE))
    # The radial block alone (x and x_s with their rates): at y = 0 it decouples from the rest.
    radial = [I_X, I_XS, I_VX, I_VXS]
    omegas = np.sort(np.abs(np.linalg.eigvals(jm[np.ix_(radial, radial)]).imag))[::2]
    np.testing.assert_allclose(omegas, np.sort(expected), rtol=1e-9)
    # The relative coordinates are exact, so the two frequencies are also those of the full Jacobian.
    full = np.abs(np.linalg.eigvals(jm).imag)
    for w in expected:
        assert np.min(np.abs(full - w)) < 1e-6 * w


def test_an_infinitely_stiff_support_is_the_fixed_ring():
    # Backward rolling (steady, so a comparison is not one of chaos): with k_s = 1e10 the ring
    # yields by F_n / k_s, 1e-4 of the contact's own F_n / K_c.
    common = dict(mu=0.4, speed_hz=2.29, t_end_s=4.0)
    fixed = engine.simulate(**common)
    stiff = engine.simulate(ring="flexible", k_s=1e10, **common)
    assert fixed["regime"] == stiff["regime"] == "backward_rolling"
    for key in ("win_amp_mean_m", "whirl_ratio", "win_fn_mean_n", "slip_ratio"):
        assert stiff[key] == pytest.approx(fixed[key], rel=2e-3, abs=1e-4), key
    assert stiff["ring_amp_max_m"] == pytest.approx(stiff["fn_max_n"] / 1e10, rel=0.1)
    assert math.isnan(fixed["ring_amp_max_m"]) and math.isnan(fixed["win_ring_amp_mean_m"])


def _whip(k_s):
    row, traj = engine.simulate(mu=0.3, speed_hz=12.0, ring="flexible", k_s=k_s, K_c=1e8, t_end_s=4.0,
                                integrator="auto", rtol=1e-5, record=1e-4)
    window = traj[traj["t_s"] >= 2.0]
    r_disk = np.hypot(window["x_m"] + window["xs_m"], window["y_m"] + window["ys_m"]).mean()
    r_ring = np.hypot(window["xs_m"], window["ys_m"]).mean()
    return row, r_disk, r_ring


@pytest.mark.slow
@pytest.mark.parametrize("k_s", [1e6, 2.15e6])
def test_dry_whip_locks_onto_the_coupled_natural_frequency(k_s):
    # With a stiff contact the disk and the ring whirl backward together, slipping, at the natural
    # frequency of the pair, far below the rolling kinematics R_d Omega / gap (667 Hz).  Their radial
    # balance in a circular whirl, k_b r_d + k_s r_s = psi'^2 (m1 r_d + m_s r_s), gives it from the
    # two orbit radii; Black's rigid-contact limit is sqrt((k_b + k_s) / (m1 + m_s)).
    row, r_disk, r_ring = _whip(k_s)
    assert row["whirl_freq_hz"] < 0 and row["win_contact_fraction"] == 1.0
    balance = math.sqrt((506.1 * r_disk + k_s * r_ring) / (M1 * r_disk + 0.38 * r_ring)) / (2 * math.pi)
    black = math.sqrt((506.1 + k_s) / (M1 + 0.38)) / (2 * math.pi)
    assert -row["whirl_freq_hz"] == pytest.approx(balance, rel=5e-3)
    assert -row["whirl_freq_hz"] == pytest.approx(black, rel=3e-2)
    assert row["win_ring_whirl_freq_hz"] == pytest.approx(row["whirl_freq_hz"], rel=1e-3)  # together


@pytest.mark.parametrize("value, ok", [("flexible", True), ("fixed", True), ("none", True), (0, True), (1, True),
                                       (2, True), ("wobbly", False), (3, False)])
def test_ring_takes_names_and_the_old_codes(value, ok):
    if ok:
        resolve_params({"ring": value})
    else:
        with pytest.raises(ValueError, match="ring"):
            resolve_params({"ring": value})


def test_the_closed_form_contact_states_are_not_claimed_for_a_flexible_ring():
    from engine.metrics.predict import predictions

    P = np.array([param_vector(resolve_params({"ring": ring})) for ring in ("fixed", "flexible")])
    pred = predictions(P)
    for name in ("pred_roll_radius_m", "pred_roll_fn_n", "pred_fwd_rub_radius_m", "pred_fwd_rub_mu_max"):
        assert np.isfinite(pred[name][0]) and np.isnan(pred[name][1]), name
    assert pred["pred_free_amp_m"][0] == pred["pred_free_amp_m"][1]  # the free orbit does not touch it
