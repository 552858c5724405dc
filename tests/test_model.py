"""The equations of motion against their matrix form, the linear limit, energy, and contact."""
import math

import numpy as np
import pytest

import engine
from engine.model.contact.forces import contact
from engine.model.motor import NO_LOAD_SPEED, motor_torque

from engine.model.rhs import drive_torque, rhs


def _matrix_form(y, prm):
    """Eq. (11) assembled as matrices and solved with numpy: the closed form's reference."""
    x, yy, th, ph, vx, vy, om, phd = y
    a = th + ph
    ad = om + phd
    me, ex, ey = prm["m_e"], prm["ex_m"], prm["ey_m"]
    m1 = prm["m_d"] + me
    m2 = -me * (ex * math.sin(a) + ey * math.cos(a))
    m3 = me * (ex * math.cos(a) - ey * math.sin(a))
    e2 = ex * ex + ey * ey
    m4 = me * e2 + prm["J"] + prm["J_m"]
    m5 = me * e2 + prm["J"]
    M = np.array([[m1, 0, m2, m2], [0, m1, m3, m3], [m2, m3, m4, m5], [m2, m3, m5, m5]])
    C = np.diag([prm["c_b"], prm["c_b"], 0, prm["c_t"]])
    K = np.diag([prm["k_b"], prm["k_b"], 0, prm["k_t"]])
    P = np.array([-me * ad**2 * (ex * math.cos(a) - ey * math.sin(a)), -me * ad**2 * (ex * math.sin(a) + ey * math.cos(a)), 0, 0])
    return M, C, K, P


@pytest.mark.parametrize("contact_model", ["consistent", "paper"])
def test_closed_form_solve_matches_the_matrix_equation(vectors, rng, contact_model):
    from engine.cases import resolve_params

    prm = resolve_params({"drive": "motor", "contact_model": contact_model, "mu": 0.3})
    p, _ = vectors(prm | {"drive": "motor"})
    for _ in range(50):
        y = rng.normal(size=8) * np.array([1e-3, 1e-3, 10, 0.05, 0.05, 0.05, 30, 2])
        M, C, K, P = _matrix_form(y, prm)
        q_dot = y[4:]
        load = contact(y, p)
        Q = np.array([load.f_x, load.f_y, motor_torque(y[6], prm["torque_scale"]) + load.q_theta, load.q_phi])
        expected = np.linalg.solve(M, Q - C @ q_dot - K @ y[:4] - P)
        d = np.empty(8)
        rhs(0.0, y, p, d)
        np.testing.assert_allclose(d[:4], y[4:], rtol=0, atol=0)
        np.testing.assert_allclose(d[4:], expected, rtol=1e-9, atol=1e-12)


def test_constant_speed_holds_theta_and_reports_the_torque_that_does(vectors, rng):
    from engine.cases import resolve_params

    prm = resolve_params({"mu": 0.2})
    p, _ = vectors(prm)
    y = np.array([1.2e-3, -0.4e-3, 3.0, -0.01, 0.1, 0.2, 2 * math.pi * 2.29, 0.5])
    d = np.empty(8)
    rhs(0.0, y, p, d)
    assert d[6] == 0.0
    # The theta row of Eq. (11) with theta'' = 0 must balance with the reported torque.
    M, C, K, P = _matrix_form(y, prm)
    q_theta = contact(y, p).q_theta
    q_dd = d[4:]
    lhs_theta = M[2] @ q_dd
    assert math.isclose(lhs_theta, drive_torque(y, p) + q_theta, rel_tol=1e-9, abs_tol=1e-12)


def test_motor_curve():
    assert math.isclose(motor_torque(0.0, 1.0), 150 / 66 * 290.65e-3, rel_tol=1e-12)
    assert 145 < NO_LOAD_SPEED < 150
    assert abs(motor_torque(NO_LOAD_SPEED, 1.0)) < 1e-9
    assert motor_torque(NO_LOAD_SPEED + 10, 1.0) < 0  # braking above the no-load speed
    assert math.isclose(motor_torque(50.0, 0.1), 0.1 * motor_torque(50.0, 1.0))


def test_the_motor_curve_over_arrays_is_the_kernels():
    """The columns work the curve out in NumPy (``motor_torque_array``): the kernel's three pieces, value for
    value, below rest, on the cubic and past the no-load speed."""
    from engine.model.motor import motor_torque_array

    w = np.concatenate([[-5.0, 0.0], np.linspace(0.1, 200.0, 401), [NO_LOAD_SPEED]])
    for scale in (0.01, 1.0):
        expected = np.array([motor_torque(x, scale) for x in w])
        assert np.allclose(motor_torque_array(w, scale), expected, rtol=1e-12, atol=1e-15)


def _steady_orbit(speed_hz, c_b):
    """Closed-form unbalance response of the free linear rotor: |z| and z(0), z'(0)."""
    prm = engine.cases.resolve_params({})
    om = 2 * math.pi * speed_hz
    m1 = prm["m_d"] + prm["m_e"]
    H = 1.0 / (prm["k_b"] - m1 * om**2 + 1j * c_b * om)
    z0 = H * prm["m_e"] * om**2 * (prm["ex_m"] + 1j * prm["ey_m"])
    return abs(z0), z0, 1j * om * z0


@pytest.mark.parametrize("damping", [{"c_b": 0.01}, {"zeta_b": 0.01}])
@pytest.mark.parametrize("speed_hz", [1.0, 2.0, 3.5, 8.0])
def test_linear_limit_matches_the_unbalance_response(damping, speed_hz):
    m1 = 2.53
    c_b = damping.get("c_b", 2 * damping.get("zeta_b", 0) * math.sqrt(506.1 * m1))
    amp, z0, v0 = _steady_orbit(speed_hz, c_b)
    row = engine.simulate(
        ring=0, speed_hz=speed_hz, x0_m=z0.real, y0_m=z0.imag, vx0_m_s=v0.real, vy0_m_s=v0.imag,
        t_end_s=6.0, rtol=1e-9, atol_pos=1e-12, atol_vel=1e-10, **damping,
    )
    assert row["status"] == "ok"
    # Starting on the steady orbit, the only transient is the torsion mode set off by
    # phi(0) = 0 instead of its small steady twist; it modulates R by well under 0.1 %.
    assert abs(row["win_amp_mean_m"] / amp - 1) < 1e-3
    assert abs(row["win_amp_max_m"] / amp - 1) < 2e-3
    assert abs(row["whirl_ratio"] - 1) < 1e-3


def _energy(traj, prm):
    """Kinetic + strain + contact energy along a recorded trajectory (J)."""
    x, y, th, ph = (traj[c].to_numpy() for c in ("x_m", "y_m", "theta_rad", "phi_rad"))
    vx, vy, om, phd = (traj[c].to_numpy() for c in ("vx_m_s", "vy_m_s", "omega_rad_s", "phi_dot_rad_s"))
    me, ex, ey = prm["m_e"], prm["ex_m"], prm["ey_m"]
    a = th + ph
    ad = om + phd
    # Velocity of the unbalance mass, from R_e = R_0 + A(alpha) eps.
    ux = vx + ad * (-ex * np.sin(a) - ey * np.cos(a))
    uy = vy + ad * (ex * np.cos(a) - ey * np.sin(a))
    T = 0.5 * prm["m_d"] * (vx**2 + vy**2) + 0.5 * prm["J"] * ad**2 + 0.5 * prm["J_m"] * om**2 + 0.5 * me * (ux**2 + uy**2)
    pen = np.maximum(np.hypot(x, y) - prm["gap_m"], 0.0)
    U = 0.5 * prm["k_b"] * (x**2 + y**2) + 0.5 * prm["k_t"] * ph**2 + 0.5 * prm["K_c"] * pen**2
    return T + U


def test_energy_balance_closes_against_motor_work():
    from scipy.integrate import simpson

    given = dict(drive="motor", c_b=0.0, c_t=0.0, C_c=0.0, mu=0.0, gap_mm=0.9, torque_scale=0.3)
    prm = engine.cases.resolve_params(given)
    row, traj = engine.simulate(**given, t_end_s=1.5, rtol=1e-10, atol_pos=1e-13, atol_vel=1e-11, record=2e-5)
    assert row["n_impacts"] > 3, "the check is meant to include impacts"
    E = _energy(traj, prm)
    om = traj["omega_rad_s"].to_numpy()
    power = np.array([motor_torque(w, 0.3) for w in om]) * om
    work = simpson(power, x=traj["t_s"].to_numpy())
    gained = E[-1] - E[0]
    # Simpson on a 20 us grid across impacts (kinks in the power) limits this to ~1e-6.
    assert abs(gained - work) / work < 1e-5, (gained, work)


def test_contact_models_agree_without_friction_and_contact_damping():
    common = dict(mu=0.0, C_c=0.0, speed_hz=2.29, t_end_s=2.0)
    a = engine.simulate(contact_model="consistent", **common)
    b = engine.simulate(contact_model="paper", **common)
    assert a["n_impacts"] > 0
    for key in ("amp_max_m", "n_impacts", "fn_max_n", "whirl_ratio", "win_amp_mean_m", "n_accepted"):
        assert a[key] == b[key], key


def test_friction_directions_when_the_slip_reverses(vectors):
    # A disk in contact whirling backward fast enough that its contact point slips backward.
    p_c, _ = vectors({"contact_model": "consistent", "mu": 0.2})
    p_p, _ = vectors({"contact_model": "paper", "mu": 0.2})
    x, y = 1.5e-3, 0.0
    vx, vy = 0.0, -2.0  # R psi' = -2 m/s, against spin
    alpha_dot = 2 * math.pi * 2.29  # R_d alpha' = 0.72 m/s, so v_s < 0
    state = np.array([x, y, 0.0, 0.0, vx, vy, alpha_dot, 0.0])
    fc = contact(state, p_c)
    fp = contact(state, p_p)
    assert fc.v_slip < 0 and fp.v_slip < 0  # the same slip speed
    # Tangent at (x, 0) is +y.  The consistent friction opposes the slip: +y, and the
    # friction torque drives the disk forward; the printed law still pushes -y.
    assert fc.f_y > 0 and fp.f_y < 0
    assert fc.q_theta > 0 and fc.q_phi > 0 and fp.q_theta == 0 and fp.q_phi < 0
    assert fc.power > 0  # consistent friction always dissipates
    assert fp.power < 0  # the printed law pumps energy in here


def test_printed_friction_law_runs_away_where_the_consistent_one_rolls():
    common = dict(mu=0.2, speed_hz=2.29, gap_mm=0.9, t_end_s=6.0)
    consistent = engine.simulate(**common)
    printed = engine.simulate(contact_model="paper", **common)
    assert consistent["regime"] == "backward_rolling"
    assert consistent["slip_ratio"] < 0.01
    assert consistent["friction_energy_j"] > 0
    assert printed["status"] == "diverged"


def test_results_converge_as_the_friction_regularisation_shrinks():
    rows = []
    for v_eps in (0.04, 0.02, 0.01, 0.005, 0.0025):
        r = engine.simulate(mu=0.2, speed_hz=2.29, t_end_s=8.0, v_eps_m_s=v_eps)
        assert r["regime"] == "backward_rolling"
        rows.append(r)
    slip = np.array([r["slip_ratio"] for r in rows])
    ratio = np.array([r["whirl_ratio"] for r in rows])
    amp = np.array([r["win_amp_mean_m"] for r in rows])
    # The regularisation's own artefact, the residual slip of a rolling disk, vanishes
    # with v_eps...
    assert np.all(np.diff(slip) < 0) and slip[-1] < 0.3 * slip[0]
    # ...while what it models stays put: a 16-fold smaller v_eps moves the whirl ratio and
    # the orbit by under 0.1 % (the rest is the rtol = 1e-6 integration error).
    assert np.ptp(ratio) < 1e-3 * abs(ratio[-1])
    assert np.ptp(amp) < 1e-3 * amp[-1]
    # And it is rolling: psi'/alpha' = -R_d / R.
    assert abs(ratio[-1] / (-0.05 / amp[-1]) - 1) < 2e-3
