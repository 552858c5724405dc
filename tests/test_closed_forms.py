"""The closed forms of docs/closed_forms.md against the integrator, over speed, contact stiffness
and gap: a mismatch is a bug in one of the two."""
import itertools
import math

import numpy as np
import pandas as pd
import pytest

import engine
from engine.cases import param_vector, resolve_params
from engine.metrics.predict import free_amplitude, predictions, reach_band
from engine.model.rotor import P_GAP_M, P_SPEED_HZ


def predicted(**params):
    return {k: float(v[0]) for k, v in predictions(param_vector(resolve_params(params))[None, :]).items()}


@pytest.mark.parametrize("speed_hz, K_c, gap_mm", list(itertools.product([2.29, 4.0, 12.0], [1e6, 1e7], [0.5, 0.9, 2.0])))
def test_steady_rolling_matches_its_closed_form(speed_hz, K_c, gap_mm):
    params = dict(speed_hz=speed_hz, K_c=K_c, gap_mm=gap_mm)
    pred = predicted(**params)
    radius = pred["pred_roll_radius_m"]
    whirl = -0.05 * 2 * math.pi * speed_hz / radius
    assert radius > gap_mm * 1e-3  # the penetration is part of the solution
    row = engine.simulate(mu=0.3, t_end_s=1.0, x0_m=radius, vy0_m_s=whirl * radius, **params)
    assert row["regime"] == "backward_rolling"
    # Started on the state; what is left is the unbalance's modulation and the regularised
    # friction's residual slip (slip ratio <= 2e-4): measured deviations stay below 3e-4.
    for column in ("dev_roll_radius", "dev_roll_whirl_ratio", "dev_roll_fn"):
        assert abs(row[column]) < 1e-3, (column, row[column])
    assert np.isnan(row["dev_free_amp"])


def test_the_rolling_state_tends_to_the_rigid_ring():
    soft, stiff = predicted(K_c=1e6), predicted(K_c=1e12)
    assert soft["pred_roll_whirl_ratio"] > -30 and abs(stiff["pred_roll_whirl_ratio"] / (-0.05 / 0.9e-3) - 1) < 1e-3
    assert 0 < soft["pred_roll_mu_min"] < 1e-4  # rolling, once started, holds down to tiny friction


def test_the_reach_band_is_where_the_free_orbit_meets_the_gap():
    P = np.array([param_vector(resolve_params(kw)) for kw in
                  [{}, {"zeta_b": 0.05}, {"gap_mm": 2.0}, {"gap_mm": 0.3}, {"zeta_b": 0.05, "gap_mm": 6.0}]])
    lo, hi = reach_band(P)
    omega = 2 * math.pi * np.geomspace(0.2, 50.0, 200001)
    for i in range(len(P)):
        amp = free_amplitude(np.repeat(P[i:i + 1], len(omega), axis=0), omega)
        inside = omega[amp >= P[i, P_GAP_M]] / (2 * math.pi)
        if not len(inside):
            assert np.isnan(lo[i]) and np.isnan(hi[i])
            continue
        assert abs(inside.min() / lo[i] - 1) < 1e-4  # the scan's resolution
        if np.isinf(hi[i]):
            assert inside.max() == omega[-1] / (2 * math.pi)
        else:
            assert abs(inside.max() / hi[i] - 1) < 1e-4
    assert np.isnan(lo[4])  # damped, the resonance peak (about 4.7 mm) stays inside a 6 mm gap
    assert np.isinf(hi[3])  # a 0.3 mm gap is inside the high-speed radius m_e e / m1 = 0.47 mm


@pytest.mark.parametrize("damping", [{}, {"zeta_b": 0.05}])
def test_the_free_orbit_stays_clear_just_outside_the_band_and_reaches_the_gap_at_its_ends(damping):
    pred = predicted(**damping)
    for speed in (pred["pred_reach_lo_hz"], pred["pred_reach_hi_hz"], 0.97 * pred["pred_reach_lo_hz"],
                  1.03 * pred["pred_reach_hi_hz"]):
        p = predicted(speed_hz=speed, **damping)
        amp = p["pred_free_amp_m"]
        om = 2 * math.pi * speed
        # Start on the steady orbit (its phase from the same linear solution), so there is no transient.
        m1, c_b = 2.53, resolve_params(damping)["c_b"]
        z0 = 0.03 * om**2 * (0.0282 + 0.0282j) / (506.1 - m1 * om**2 + 1j * c_b * om)
        assert abs(abs(z0) / amp - 1) < 1e-12
        free = engine.simulate(ring=0, speed_hz=speed, x0_m=z0.real, y0_m=z0.imag, vx0_m_s=(1j * om * z0).real,
                               vy0_m_s=(1j * om * z0).imag, t_end_s=4.0, rtol=1e-9, atol_pos=1e-12, atol_vel=1e-10,
                               **damping)
        # The torsion mode set off by phi(0) = 0 modulates R by well under 0.1 % (tests/test_model.py).
        assert abs(free["dev_free_amp"]) < 1e-3
        if speed in (pred["pred_reach_lo_hz"], pred["pred_reach_hi_hz"]):
            assert abs(free["win_amp_mean_m"] / 0.9e-3 - 1) < 1e-3
        else:
            ringed = engine.simulate(speed_hz=speed, x0_m=z0.real, y0_m=z0.imag, vx0_m_s=(1j * om * z0).real,
                                     vy0_m_s=(1j * om * z0).imag, t_end_s=4.0, **damping)
            assert ringed["contact_fraction"] == 0.0 and ringed["regime"] == "no_contact"


def test_a_sweep_carries_predictions_and_deviations_only_where_they_apply(tmp_path):
    from engine.io.config import load_config
    from engine.sweep.run import run_sweep

    run_sweep(load_config("sweeps/smoke.toml"), out=tmp_path / "smoke", workers=2, progress=False)
    df = pd.read_parquet(tmp_path / "smoke")
    motor = df["drive"] == "motor"
    assert df.loc[motor, "pred_roll_radius_m"].isna().all() and df.loc[~motor, "pred_roll_radius_m"].gt(0.0009).all()
    assert df["pred_reach_lo_hz"].notna().all()
    rolling = df["regime"] == "backward_rolling"
    assert df.loc[~rolling, "dev_roll_radius"].isna().all()
    assert df.loc[rolling, "dev_roll_radius"].notna().all()
    free = (df["regime"] == "no_contact") & (df["_status"] == "ok")
    assert df.loc[free & ~motor, "dev_free_amp"].notna().all() and df.loc[~free, "dev_free_amp"].isna().all()


@pytest.mark.parametrize("speed_hz, mu, gap_mm", [(1.9, 0.0, 0.9), (1.9, 0.03, 0.9), (2.0, 0.01, 0.9), (2.1, 0.0, 1.2)])
def test_forward_full_rub_matches_its_closed_form(speed_hz, mu, gap_mm):
    params = dict(speed_hz=speed_hz, mu=mu, gap_mm=gap_mm, zeta_b=0.1, zeta_t=0.05)
    pred = predicted(**params)
    assert pred["pred_fwd_rub_radius_m"] > gap_mm * 1e-3
    # The penetration is tens of nanometres here (F_n ~ 0.02-0.1 N), so the run needs position
    # tolerances well below it; at the default atol_pos = 1e-9 m the force is off by tens of percent.
    row = engine.simulate(t_end_s=20.0, rtol=1e-9, atol_pos=1e-13, atol_vel=1e-10, **params)
    assert row["regime"] == "forward_rub"
    assert abs(row["win_amp_mean_m"] / pred["pred_fwd_rub_radius_m"] - 1) < 1e-9
    assert abs(row["dev_fwd_rub_fn"]) < 1e-4


def test_the_forward_rub_fixed_point_exists_only_where_the_unbalance_can_press_the_disk_on():
    inside, outside = predicted(speed_hz=2.25), predicted(speed_hz=1.0)
    assert inside["pred_fwd_rub_radius_m"] > 0.9e-3 and inside["pred_fwd_rub_fn_n"] > 0
    assert np.isnan(outside["pred_fwd_rub_radius_m"])  # below the reach band the orbit cannot reach the ring


def _start_on_forward_rub(params, scale=1.0):
    """Position and velocity on the forward-rub fixed point (moved radially by ``scale``)."""
    prm = resolve_params(params)
    pred = predicted(**params)
    om = 2 * math.pi * params["speed_hz"]
    R, m1 = pred["pred_fwd_rub_radius_m"], prm["m_d"] + prm["m_e"]
    pressed = prm["K_c"] * (R - prm["gap_m"])
    response = (prm["k_b"] - m1 * om**2) * R + pressed + 1j * (prm["c_b"] * om * R + prm["mu"] * pressed)
    z0 = R * scale * np.exp(1j * (math.atan2(prm["ey_m"], prm["ex_m"]) - np.angle(response)))
    return dict(x0_m=z0.real, y0_m=z0.imag, vx0_m_s=(1j * om * z0).real, vy0_m_s=(1j * om * z0).imag)


@pytest.mark.parametrize("speed_hz, zeta_b", [(1.9, 0.1), (2.0, 0.05), (2.2, 0.1)])
def test_forward_rub_loses_stability_at_the_predicted_friction(speed_hz, zeta_b):
    mu_max = predicted(speed_hz=speed_hz, zeta_b=zeta_b)["pred_fwd_rub_mu_max"]
    assert 0 < mu_max < 1
    tight = dict(rtol=1e-9, atol_pos=1e-13, atol_vel=1e-10, t_end_s=20.0)
    regimes = {}
    for factor in (0.8, 1.25):  # 20 % either side of the limit
        params = dict(speed_hz=speed_hz, zeta_b=zeta_b, zeta_t=0.05, mu=factor * mu_max)
        # Nudged 2e-5 off the fixed point (18 nm), so that an unstable one is left within the run.
        regimes[factor] = engine.simulate(**params, **_start_on_forward_rub(params, 1 + 2e-5), **tight)["regime"]
    assert regimes == {0.8: "forward_rub", 1.25: "impacting"}


def test_the_forward_rub_friction_limit_scales_with_the_damping():
    weak, strong = predicted(speed_hz=2.0, zeta_b=0.01)["pred_fwd_rub_mu_max"], predicted(
        speed_hz=2.0, zeta_b=0.1)["pred_fwd_rub_mu_max"]
    assert 8 < strong / weak < 12  # about tenfold, as the damping


def test_the_routh_hurwitz_test_agrees_with_the_eigenvalues():
    from engine.metrics.predict import contact_terms
    from engine.model.stator.fixed import rub_jacobian, rub_stable

    P = np.array([param_vector(resolve_params(dict(speed_hz=s, zeta_b=z))) for s in np.geomspace(1.5, 4.0, 40)
                  for z in (0.01, 0.05, 0.2)])
    omega = 2 * math.pi * P[:, P_SPEED_HZ]
    for mu in (0.0, 0.01, 0.03, 0.1, 0.3, 1.0):
        m = np.full(len(P), mu)
        jac, exists = rub_jacobian(P, omega, m, contact_terms(P))
        by_eigenvalues = np.linalg.eigvals(jac[exists]).real.max(axis=1) < 0
        assert exists.sum() > 30
        np.testing.assert_array_equal(rub_stable(P, omega, m, contact_terms(P))[exists] == 1.0, by_eigenvalues)


def test_the_forward_rub_growth_rate_is_the_eigenvalues_and_the_simulations():
    """pred_fwd_rub_growth_per_s: negative below the friction limit, positive above, and the rate at
    which a disturbed forward rub leaves its fixed point in a simulation."""
    params = dict(speed_hz=2.0, zeta_b=0.05, zeta_t=0.05)
    mu_max = predicted(**params)["pred_fwd_rub_mu_max"]
    assert predicted(**params, mu=0.5 * mu_max)["pred_fwd_rub_growth_per_s"] < 0
    assert predicted(**params, mu=1.5 * mu_max)["pred_fwd_rub_growth_per_s"] > 0
    # The paper's damping at 2.29 Hz, 0.9 mm: the rates, from the eigenvalues.
    rates = [predicted(mu=mu, gap_mm=0.9, speed_hz=2.29)["pred_fwd_rub_growth_per_s"] for mu in (0.003, 0.1, 0.3)]
    np.testing.assert_allclose(rates, [0.021, 1.41, 4.29], rtol=0.02)
    for factor in (2.0, 4.0):
        p = dict(params, mu=factor * mu_max)
        pred = predicted(**p)
        growth = pred["pred_fwd_rub_growth_per_s"]
        row, traj = engine.simulate(**p, **_start_on_forward_rub(p, 1 + 1e-6), rtol=1e-10, atol_pos=1e-14,
                                    atol_vel=1e-11, t_end_s=min(40.0, 12.0 / growth), record=1e-3)
        t = traj["t_s"].to_numpy()
        dev = np.abs(np.hypot(traj["x_m"], traj["y_m"]).to_numpy() - pred["pred_fwd_rub_radius_m"])
        half_turn = np.floor(t / 0.5).astype(int)  # the deviation's envelope, one value a revolution of the unbalance
        envelope = np.array([dev[half_turn == k].max() for k in range(half_turn.max())])
        mid = (np.arange(len(envelope)) + 0.5) * 0.5
        linear = (envelope > 3e-6 * pred["pred_fwd_rub_radius_m"]) & (envelope < 1e-3 * pred["pred_fwd_rub_radius_m"])
        measured = np.polyfit(mid[linear], np.log(envelope[linear]), 1)[0]
        # 15 %: the envelope of a few revolutions carries the other, decaying modes too (8 % and 4 % seen).
        assert measured == pytest.approx(growth, rel=0.15), factor


def test_where_two_forward_rub_states_coexist_the_smaller_is_a_saddle():
    """At 4 Hz and 0.9 mm the rub balance has two roots beyond the gap, beside the free orbit inside
    it: the larger is the forward rub, the smaller a saddle (a real eigenvalue of each sign)."""
    from engine.metrics.predict import contact_terms
    from engine.model.stator.fixed import forward_rub_state, rub_jacobian

    P = np.array([param_vector(resolve_params(dict(speed_hz=4.0, gap_mm=0.9, mu=0.0)))])
    omega = np.array([2 * math.pi * 4.0])
    state = forward_rub_state(P, omega, contact_terms(P))
    assert 0.9e-3 < state["radius_lower"][0] < state["radius"][0]
    assert predicted(speed_hz=4.0, gap_mm=0.9)["pred_free_amp_m"] < 0.9e-3  # the free orbit coexists
    upper = np.linalg.eigvals(rub_jacobian(P, omega, np.zeros(1), contact_terms(P))[0][0])
    lower = np.linalg.eigvals(rub_jacobian(P, omega, np.zeros(1), contact_terms(P), root="radius_lower")[0][0])
    assert upper.real.max() < 0  # the forward rub, stable without friction
    real = lower[np.abs(lower.imag) < 1e-9].real
    assert len(real) == 2 and real.min() < 0 < real.max()  # a saddle


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_friction_limit_is_where_the_eigenvalues_cross_zero(seed):
    """``forward_rub_mu_max`` (a compiled bisection on the Routh-Hurwitz verdict) against numpy's
    eigenvalues of the same linearisation: the largest real part is negative just below the limit
    and positive just above it, on random rows of mu, gap and speed."""
    from engine.metrics.predict import contact_terms
    from engine.model.stator.fixed import forward_rub_mu_max, rub_jacobian

    rng = np.random.default_rng(seed)
    P = np.array([param_vector(resolve_params({"mu": rng.uniform(0, 0.4), "gap_mm": rng.uniform(0.3, 2.0),
                                               "speed_hz": rng.uniform(0.5, 30.0), "zeta_b": rng.uniform(0.01, 0.2)}))
                  for _ in range(60)])
    omega = 2 * np.pi * P[:, P_SPEED_HZ]
    limit = forward_rub_mu_max(P, omega, contact_terms(P))
    inside = np.isfinite(limit) & (limit > 0)
    assert inside.sum() >= 5  # some rows have a limit to find
    P, omega, limit = P[inside], omega[inside], limit[inside]

    def growth(mu):
        jac, exists = rub_jacobian(P, omega, mu, contact_terms(P))
        return np.where(exists, np.linalg.eigvals(jac).real.max(axis=1), np.nan)

    # 0.1 % either side: the limit is resolved to 2 / 2^30 in mu, far inside that.  Above it the
    # fixed point is unstable, or (where friction presses it off the ring) gone.
    below, above = growth(limit * 0.999), growth(limit * 1.001)
    assert (below < 0).all()
    assert (np.isnan(above) | (above > 0)).all()
    assert (above > 0).sum() >= 5  # most limits are a loss of stability
