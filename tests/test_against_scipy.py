"""The engine against scipy's DOP853 at rtol 1e-10 on the same right-hand side.

Impacting motion is chaotic: two correct integrators drift apart after repeated impacts
(notes, section 7).  So that case is compared pointwise over the early transient only,
and by window statistics after.  Free motion and sustained rolling contact are
reproducible and are compared pointwise throughout.
"""
import numpy as np
from scipy.integrate import solve_ivp

import engine
from engine.cases import param_vector, resolve_params
from engine.core import initial_state
from engine.model.rhs import rhs

TIGHT = dict(rtol=1e-10, atol_pos=1e-13, atol_vel=1e-11)


def _scipy(params, t_end):
    p = param_vector(resolve_params(params))
    y0 = np.zeros(8)
    initial_state(p, y0)
    d = np.empty(8)

    def f(t, y):
        rhs(t, y, p, d)
        return d.copy()

    sol = solve_ivp(f, (0.0, t_end), y0, method="DOP853", rtol=1e-10, atol=1e-13, dense_output=True)
    assert sol.status == 0
    return sol


def _pointwise_error(params, t_end, record):
    sol = _scipy(params, t_end)
    row, traj = engine.simulate(**params, t_end_s=t_end, record=record, **TIGHT)
    t = traj["t_s"].to_numpy()
    ref = sol.sol(t).T
    err = np.abs(traj[["x_m", "y_m"]].to_numpy() - ref[:, :2]).max(axis=1)
    amp = np.hypot(ref[:, 0], ref[:, 1]).max()
    return row, t, err / amp, sol


def test_free_rotor_agrees_pointwise():
    row, t, err, _ = _pointwise_error({"ring": 0, "speed_hz": 2.29}, 2.0, 1e-3)
    assert row["regime"] == "no_contact"
    # Both runs hold ~1e-10 locally; 1e-8 of the amplitude leaves room for the global drift.
    assert err.max() < 1e-8


def test_sustained_rolling_contact_agrees_pointwise():
    # Started on the backward rolling orbit so that 0.3 s of (costly) DOP853 is all rolling.
    params = {"mu": 0.2, "speed_hz": 2.29, "x0_m": 1.68e-3, "vy0_m_s": -0.7194}
    row, t, err, sol = _pointwise_error(params, 0.3, 1e-3)
    r = np.hypot(*sol.sol(t)[:2])
    assert np.all(r > 0.9e-3), "the case must stay in contact throughout"
    assert err.max() < 1e-8


def test_impacting_case_agrees_pointwise_early_and_statistically_after():
    params = {"mu": 0.01, "speed_hz": 2.29, "gap_mm": 0.9}
    t_end = 4.0
    row, t, err, sol = _pointwise_error(params, t_end, 1e-3)
    assert row["n_impacts"] >= 10
    early = t <= 1.0
    # Over the first second (several impacts) both integrators agree to ~1e-6 of the
    # amplitude; afterwards the impacts amplify the differences, as chaos does.
    assert err[early].max() < 1e-5
    # Window statistics from DOP853's dense output on a 10 us grid.
    tw = np.arange(0.5 * t_end, t_end, 1e-5)
    y = sol.sol(tw)
    r = np.hypot(y[0], y[1])
    in_contact = r > 0.9e-3
    contact_fraction = in_contact.mean()
    onsets = np.count_nonzero(in_contact[1:] & ~in_contact[:-1])
    psi = np.unwrap(np.arctan2(y[1], y[0]))
    whirl_ratio = (psi[-1] - psi[0]) / (y[2][-1] - y[2][0])
    assert abs(row["whirl_ratio"] - whirl_ratio) < 0.02 * abs(whirl_ratio)
    # The 10 us sampling and the onset of chaos blur the contact share and count a little.
    assert abs(row["win_contact_fraction"] - contact_fraction) < 0.1 * contact_fraction
    assert abs(row["win_n_impacts"] - onsets) <= 2
    assert abs(row["win_amp_max_m"] - r.max()) < 0.02 * r.max()
