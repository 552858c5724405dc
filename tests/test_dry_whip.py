"""Dry whip on a flexible ring: the steady slipping backward whirl of rotor and ring (``pred_whip_*``),
its balance of friction's power against the viscous losses, its stability, and the simulation."""
import math

import numpy as np
import pytest

import engine
from engine.cases import param_vector, resolve_params
from engine.metrics.predict import closed_form_inputs, predictions
from engine.model.stator import flexible
from engine.model.stator.flexible import _whip_acceleration, dry_whip_state

#: The experiment at 12 Hz, dry (paper, section 4.3), on a damped ring support and a steel contact.
WHIP = dict(m_e=0.0093, gap_mm=0.9, speed_hz=12.0, mu=0.3, ring="flexible", k_s=1e5, m_s=0.38, c_s=150.0, K_c=1e9)
OMEGA = 2 * math.pi * 12.0


def _p(**changes):
    return np.array([param_vector(resolve_params({**WHIP, **changes}))])


def _pred(**changes):
    return {k: v[0] for k, v in predictions(_p(**changes)).items()}


def test_the_whip_is_a_fixed_point_of_the_equations_of_motion():
    """Placed on the predicted orbits (contact normal along +x), rotor and ring feel no acceleration
    in the frame turning with the whirl: the closed form solves the equations, not an approximation."""
    P = _p()
    base, contact = closed_form_inputs(P, flexible)
    state = dry_whip_state(P, np.array([OMEGA]), base, contact)
    nu, f_n, mu = state["nu"], state["fn"], state["mu"]
    m1 = 2.5 + 0.0093
    A = 506.1 - m1 * nu**2 - 1j * nu * 0.01
    B = 1e5 - 0.38 * nu**2 - 1j * nu * 150.0
    z_r, z_s = -f_n * (1 + 1j * mu) / A, f_n * (1 + 1j * mu) / B
    assert (z_r - z_s).imag == pytest.approx(0.0, abs=1e-12 * abs(z_r - z_s)[0])
    ring = P[:, base:base + len(flexible.FIELDS)]
    acc_r, acc_s = _whip_acceleration((z_r, z_s), (np.zeros(1, complex), np.zeros(1, complex)), nu, np.array([OMEGA]), P,
                                      ring, contact.k_c, contact.c_c, mu)
    # Against the forces' own scale F_n / m: the regularised sign differs from 1 by (v_eps / v_s)^2 / 2.
    assert abs(acc_r[0]) < 1e-5 * f_n[0] / m1 and abs(acc_s[0]) < 1e-5 * f_n[0] / 0.38


def test_friction_power_balances_the_whirls_viscous_losses():
    """The energy balance the prediction rests on: friction's power on the relative orbit,
    mu F_n (gap + p) nu, equals what the rotor's and the ring's dampers take, nu^2 (c_b R^2 + c_s S^2)."""
    pr = _pred()
    nu = -2 * math.pi * pr["pred_whip_hz"]
    relative = 0.9e-3 * (1 + pr["pred_whip_pen_ratio"])
    supplied = 0.3 * pr["pred_whip_fn_n"] * relative * nu
    absorbed = nu**2 * (0.01 * pr["pred_whip_orbit_m"] ** 2 + 150.0 * pr["pred_whip_ring_orbit_m"] ** 2)
    assert supplied == pytest.approx(absorbed, rel=1e-9)
    # ... and, for the notes' rough form, c_s dominates: the rotor's c_b = 0.01 N s/m takes < 1e-3 of it.
    assert 0.01 * pr["pred_whip_orbit_m"] ** 2 < 1e-3 * 150.0 * pr["pred_whip_ring_orbit_m"] ** 2


def test_without_damping_the_whip_is_blacks_frequency():
    """As the losses vanish the root moves onto Re G = 0: Black's sqrt((k_b + k_s)/(m1 + m_s)), and
    damping pulls it below (the friction must then do work against it)."""
    black = math.sqrt((506.1 + 1e5) / (2.5093 + 0.38)) / (2 * math.pi)
    assert -_pred(c_s=1e-6, c_b=1e-8)["pred_whip_hz"] == pytest.approx(black, rel=1e-6)
    assert -_pred()["pred_whip_hz"] < 0.95 * black


def test_no_friction_no_whip_and_a_fixed_ring_has_none():
    assert np.isnan(_pred(mu=0.0)["pred_whip_hz"])
    fixed = _pred(ring="fixed")
    assert all(np.isnan(fixed[name]) for name in fixed if name.startswith("pred_whip"))


def test_the_stribeck_law_whips_with_its_value_at_the_slip_speed():
    """At 3-4 m/s of slip a Stribeck law with v_stribeck 1 cm/s is its kinetic mu; with v_stribeck
    5 m/s it is not, and the prediction equals Coulomb's at mu(v_s)."""
    coulomb = _pred()
    fast = _pred(friction="stribeck", mu_static=0.5, v_stribeck_m_s=0.01)
    assert fast["pred_whip_hz"] == pytest.approx(coulomb["pred_whip_hz"], rel=1e-12)
    slow = _pred(friction="stribeck", mu_static=0.5, v_stribeck_m_s=5.0)
    nu = -2 * math.pi * slow["pred_whip_hz"]
    v_slip = 0.05 * OMEGA - 0.9e-3 * nu
    mu_there = 0.3 + 0.2 * math.exp(-(v_slip / 5.0) ** 2)
    assert slow["pred_whip_hz"] == pytest.approx(_pred(mu=mu_there)["pred_whip_hz"], rel=1e-6)
    assert abs(slow["pred_whip_hz"]) > abs(coulomb["pred_whip_hz"])  # more friction, a faster whip


def test_the_simulation_whips_where_the_prediction_is_stable():
    """From rest, at c_s = 150 N s/m the rotor settles into the predicted dry whip: its frequency,
    slip and ring orbit are the closed form's, and the linearisation calls it stable."""
    row = engine.simulate(**WHIP, t_end_s=4.0, integrator="auto", rtol=1e-6)
    # docs/closed_forms.md, section 6, quotes these: 23.43 Hz, about 100 N, a 1.1 mm ring orbit, slip 0.965.
    assert -row["pred_whip_hz"] == pytest.approx(23.43, abs=5e-3)
    assert row["pred_whip_fn_n"] == pytest.approx(100.0, rel=0.01)
    assert row["pred_whip_ring_orbit_m"] == pytest.approx(1.1e-3, rel=0.01)
    assert row["pred_whip_slip"] == pytest.approx(0.965, abs=5e-4)
    assert row["regime"] == "backward_slipping" and row["valid"]
    assert row["pred_whip_growth_per_s"] < 0
    # The closed form leaves out the unbalance, a forcing at the spin that the whirl averages out.
    assert abs(row["dev_whip_hz"]) < 2e-3
    assert abs(row["dev_whip_ring_orbit"]) < 2e-2
    assert row["slip_ratio"] == pytest.approx(row["pred_whip_slip"], abs=5e-3)
    assert row["win_ring_whirl_freq_hz"] == pytest.approx(row["pred_whip_hz"], rel=2e-3)  # together


def test_an_unstable_whip_is_not_where_the_simulation_ends():
    """At c_s = 10 N s/m friction's input outgrows the losses: the linearisation finds a growing mode,
    and the simulation runs on from the whip into rolling."""
    weak = dict(WHIP, c_s=10.0)
    weak_pred = _pred(c_s=10.0)
    assert weak_pred["pred_whip_growth_per_s"] == pytest.approx(43.0, rel=0.05)  # docs/closed_forms.md, section 6
    assert -weak_pred["pred_whip_hz"] == pytest.approx(28.8, abs=0.05)
    row = engine.simulate(**weak, t_end_s=4.0, integrator="auto", rtol=1e-6)
    assert row["regime"] != "backward_slipping"
    assert np.isnan(row["dev_whip_hz"])


def test_a_whip_the_disk_would_outrun_rolls_instead():
    """The slip ratio 1 - (gap + p) nu / (R_d Omega) must stay positive: at a slow spin the whirl's
    rim speed passes the disk's surface speed and the state is a roll, not a whip (NaN)."""
    assert _pred()["pred_whip_slip"] == pytest.approx(1 - 0.9e-3 * 2 * math.pi * 23.43 / (0.05 * OMEGA), abs=2e-3)
    assert np.isnan(_pred(speed_hz=0.05)["pred_whip_slip"])
