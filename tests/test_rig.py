"""The rig as built (engine.rig): its ring, its contact and its support, checked against the published
formulas written out here; its strength limits; the drives against the motor; and the dry experiment on
the flagship's rig."""
import math

import numpy as np
import pytest

import engine
from engine import rig
from engine.cases import param_vector, resolve_params
from engine.io.config import ConfigError, load_config, parse_config
from engine.metrics.classify import classify, derived_columns
from engine.metrics.online import (
    M_FN_MAX_N,
    M_HOLD_START_S,
    M_SHAFT_AMP_MAX_M,
    M_SPEED_MEAN_HZ,
    M_TORQUE_MAX_NM,
    M_TORSION_MAX_RAD,
    N_METRICS,
)
from engine.integrator.status import OK

STEEL_E, STEEL_NU, STEEL_RHO = 200e9, 0.3, 7850.0
BORE, OUTSIDE, DISK_R, DISK_H = 0.1018, 0.1138, 0.050, 0.040


def test_the_rings_width_is_table_1s_mass_and_a_40_mm_ring_weighs_0_64_kg():
    annulus = math.pi / 4 * (OUTSIDE**2 - BORE**2)
    assert rig.RING_WIDTH_M == pytest.approx(0.38 / (STEEL_RHO * annulus), rel=1e-12)
    assert rig.RING_WIDTH_M == pytest.approx(0.0238, abs=1e-4)
    assert rig.ring_mass(0.040) == pytest.approx(STEEL_RHO * annulus * 0.040) and rig.ring_mass(0.040) == \
        pytest.approx(0.64, abs=0.005)
    assert rig.contact_width(0.0238) == 0.0238 and rig.contact_width(0.06) == DISK_H  # the narrower of the two


def test_the_rigs_contact_is_the_line_contact_in_series_with_the_rings_wall():
    """Roark (table 9.2, case 1): a thin ring pinched across a diameter shortens by 0.1488 W R^3 / (E I);
    Johnson (1985, ch. 4): two cylinders in line contact approach by
    2 F (1 - nu^2) / (pi b E) [ln(4 R1 / a) + ln(4 R2 / a) - 1], a^2 = 4 F R' / (pi b E*)."""
    width = rig.RING_WIDTH_M
    wall, mean_radius = (OUTSIDE - BORE) / 2, (OUTSIDE + BORE) / 4
    pinch = STEEL_E * (width * wall**3 / 12) / (0.1488 * mean_radius**3)
    assert rig.ring_pinch_stiffness(width) == pytest.approx(pinch, rel=1e-12)
    assert pinch == pytest.approx(3.68e6, rel=0.01)

    def line(force, gap=0.9e-3):
        r1, r2 = DISK_R, DISK_R + gap
        relative = r1 * r2 / (r2 - r1)
        a = math.sqrt(4 * force * relative / (math.pi * width * STEEL_E / (2 * (1 - STEEL_NU**2))))
        return force / (2 * force * (1 - STEEL_NU**2) / (math.pi * width * STEEL_E)
                        * (math.log(4 * r1 / a) + math.log(4 * r2 / a) - 1))

    assert rig.line_contact_stiffness(100.0, width, 0.9e-3) == pytest.approx(line(100.0), rel=1e-12)
    # The line contact stiffens with load, 7e8 at 100 N to 1.8e9 at 100 kN: two orders above the wall's.
    assert line(100.0) == pytest.approx(7.1e8, rel=0.02) and line(1e5) == pytest.approx(1.75e9, rel=0.02)
    series = [1 / (1 / line(f) + 1 / pinch) for f in (100.0, 1e3, 1e4, 1e5)]
    assert rig.contact_stiffness() == pytest.approx(series[0], rel=1e-12)
    assert max(series) / min(series) - 1 < 0.005  # under 0.5 % from 100 N to 100 kN, as engine.rig says
    assert rig.contact_stiffness(gap_m=2e-3) == pytest.approx(series[0], rel=0.001)  # and over the map's gaps


def test_the_flagship_is_the_rig_as_built_and_its_grids_are_the_other_maps():
    flagship, rigid, paper = (load_config(f"sweeps/{name}.toml") for name in ("friction", "rigid_ring",
                                                                                "paper_friction"))
    fixed = flagship.grids[0].fixed
    ours = rig.parameters()
    for name in ("m_e", "m_s", "k_s", "c_s", "K_c", "contact_width_m"):
        assert fixed[name] == pytest.approx(ours[name]), name
    assert fixed["ring"] == "flexible" and "rig" not in fixed
    assert rigid.grids[0].fixed["K_c"] == 1e9 and "m_e" not in rigid.grids[0].fixed  # Table 1's 30 g
    for a, b in ((flagship, rigid), (flagship, paper)):
        assert [(g.name, g.drive, g.axes) for g in a.grids] == [(g.name, g.drive, g.axes) for g in b.grids]


def test_the_support_is_the_calibrations_and_puts_the_dry_whip_at_23_hz():
    """``python -m engine.calibration support``'s fit, kept in engine.rig to two figures; on it the closed
    form whips at 23 Hz, stable, and the fit's damping is twice the least that keeps it stable."""
    from engine.calibration import SUPPORT_DAMPING_MARGIN, dry_whip, fit_support, rounded, support_stiffness

    fit = fit_support()
    assert (rounded(fit["k_s"]), rounded(fit["c_s"])) == (rig.SUPPORT_K_S, rig.SUPPORT_C_S)
    assert fit["whirl_hz"] == pytest.approx(-23.0, abs=1e-6) and fit["growth_per_s"] < 0.0
    assert fit["c_s"] == pytest.approx(SUPPORT_DAMPING_MARGIN * fit["c_s_least"])
    edge = fit["c_s_least"]
    below, above = (dry_whip(support_stiffness(c), c)["growth_per_s"][0] for c in (0.98 * edge, 1.02 * edge))
    assert below > 0.0 > above  # the least stable damping is where the growth rate changes sign
    whip = dry_whip(rig.SUPPORT_K_S, rig.SUPPORT_C_S)
    assert abs(whip["whirl_hz"][0] + 23.0) < 0.2 and whip["slip"][0] > 0.9


def test_the_dry_experiment_whips_backward_at_23_hz_on_the_rig():
    """The paper's section 4.3: dry, 12 Hz, 0.9 mm, from rest; mu 0.3 (the paper's dry value)."""
    row = engine.simulate(rig="paper", mu=0.3, gap_mm=0.9, speed_hz=12.0, t_end_s=4.0, integrator="auto", rtol=1e-8,
                          atol_pos=1e-13, atol_vel=1e-10)
    assert row["regime"] == "backward_slipping" and abs(row["whirl_freq_hz"] + 23.0) <= 2.0
    assert row["valid"] and row["in_model_range"] and row["within_rig_limits"] is True
    assert row["slip_ratio"] > 0.9  # slipping: rolling would whirl at -R_d / gap x 12 Hz = -667 Hz
    assert row["model_max_hz"] == pytest.approx(41.1, abs=0.1)  # the backward branch at 12 Hz
    # The whip's friction torque, mu F_n R_d, is what the ideal drive supplies: several times the curve's.
    torque = 0.3 * row["win_fn_mean_n"] * 0.05
    assert row["torque_mean_nm"] == pytest.approx(torque, rel=0.02)
    u = 24 * math.pi / (150 / 66)  # the paper's polynomial at 12 Hz
    curve = (150 / 66) * (((-0.002441 * u + 0.177) * u - 5.608) * u + 290.65) * 1e-3
    assert row["drive_torque_ratio"] == pytest.approx(row["torque_max_nm"] / curve, rel=1e-3)
    assert row["drive_torque_ratio"] > 2.0


def _row(**given):
    return param_vector(resolve_params(given))


def test_the_strength_ratios_are_the_textbooks_stresses_over_yield():
    """tau = 16 T / (pi d^3) with T = k_t phi; sigma = 32 M / (pi d^3) with M = k_b R L; Hertz's line contact
    p0 = sqrt(F E* / (pi R' b)); von Mises: shear yield sigma_y / sqrt(3), first yield under a line contact
    at p0 = 1.79 sigma_y (Johnson, 1985, section 6.2)."""
    p = _row(ring="fixed")
    out = np.zeros((1, N_METRICS))
    out[0, M_TORSION_MAX_RAD], out[0, M_SHAFT_AMP_MAX_M], out[0, M_FN_MAX_N] = 0.62, 2e-3, 38.6e3
    ratios = derived_columns(p[None, :], out)
    d, sigma_y = 0.008, 350e6
    tau = 16 * 51.8 * 0.62 / (math.pi * d**3)
    assert tau == pytest.approx(320e6, rel=0.01)  # the rigid ring's start-up twist (physics notes, section 11)
    assert ratios["shaft_shear_ratio"][0] == pytest.approx(tau / (sigma_y / math.sqrt(3)), rel=1e-12)
    sigma = 32 * 506.1 * 2e-3 * 0.62 / (math.pi * d**3)
    assert ratios["shaft_bending_ratio"][0] == pytest.approx(sigma / sigma_y, rel=1e-12)
    e_star = STEEL_E / (2 * (1 - STEEL_NU**2))
    relative = DISK_R * (DISK_R + 0.9e-3) / 0.9e-3
    p0 = math.sqrt(38.6e3 * e_star / (math.pi * relative * 0.040))
    assert ratios["contact_pressure_ratio"][0] == pytest.approx(p0 / (1.79 * sigma_y), rel=1e-12)
    labels = classify(p[None, :], out, np.array([OK]))
    assert labels["within_rig_limits"][0] == 0.0 and labels["rig_limit"][0] == "shaft_torsion"
    out[0, M_TORSION_MAX_RAD] = 0.1  # 52 MPa: every limit kept
    assert classify(p[None, :], out, np.array([OK]))["within_rig_limits"][0] == 1.0
    out[0, M_SHAFT_AMP_MAX_M] = 0.06  # bent 60 mm (a diverged rotor): 375 MPa of bending
    labels = classify(p[None, :], out, np.array([OK]))
    assert labels["rig_limit"][0] == "shaft_bending" and labels["within_rig_limits"][0] == 0.0


def test_without_a_material_the_limits_are_not_judged_and_a_limit_needs_one():
    p = _row(material="none")
    out = np.zeros((1, N_METRICS))
    out[0, M_TORSION_MAX_RAD] = 1.0
    labels = classify(p[None, :], out, np.array([OK]))
    assert np.isnan(labels["within_rig_limits"][0]) and labels["rig_limit"][0] == "not_judged"
    assert np.isnan(derived_columns(p[None, :], out)["shaft_shear_ratio"][0])
    with pytest.raises(ValueError, match="yield_strength_pa.*material = 'none'"):
        engine.simulate(material="none", yield_strength_pa=500e6, t_end_s=0.01)
    for bad, words in (({"poisson_ratio": 0.6}, "poisson_ratio"), ({"youngs_modulus_pa": -1.0}, "youngs_modulus_pa"),
                       ({"yield_strength_pa": 0.0}, "yield_strength_pa"), ({"contact_width_mm": 0.0}, "contact_width"),
                       ({"rig": "paper", "ring_width_mm": -3.0}, "ring_width_mm"),
                       ({"ring_width_mm": 30.0}, "no rig is given"), ({"rig": "lab"}, "rig"),
                       ({"rig": "paper", "ring": "fixed"}, "ring' is given with a rig")):
        with pytest.raises(ValueError, match=words):
            resolve_params(bad)


def test_a_failed_case_has_no_verdict_on_the_rigs_limits():
    from engine.integrator.status import MAX_STEPS

    p = _row()
    labels = classify(p[None, :], np.zeros((1, N_METRICS)), np.array([MAX_STEPS]))
    assert np.isnan(labels["within_rig_limits"][0])
    assert engine.simulate(t_end_s=1.0, max_steps=5)["within_rig_limits"] is None


def test_the_drive_torque_ratio_is_the_torque_over_the_motor_curve_at_the_set_speed():
    from engine.metrics.limits import drive_torque_ratio

    def curve(hz):
        u = 2 * math.pi * hz / (150 / 66)
        return (150 / 66) * (((-0.002441 * u + 0.177) * u - 5.608) * u + 290.65) * 1e-3

    out = np.zeros((3, N_METRICS))
    out[:, M_TORQUE_MAX_NM] = 0.9
    out[:, M_SPEED_MEAN_HZ] = 6.0
    out[:, M_HOLD_START_S] = np.nan  # no run-up held
    P = np.array([_row(speed_hz=6.0), _row(drive="controlled", speed_hz=6.0, torque_scale=0.5),
                  _row(drive="motor", torque_scale=0.5)])
    ratio = drive_torque_ratio(P, out)
    assert ratio[0] == pytest.approx(0.9 / curve(6.0), rel=1e-9)  # constant speed: the curve at 100 %
    assert ratio[1] == pytest.approx(0.9 / (0.5 * curve(6.0)), rel=1e-9)  # the controlled drive's own scale
    assert np.isnan(ratio[2])  # a run-up on the curve, never held


def test_the_controlled_drive_is_the_constant_speed_drive_while_the_motor_can_hold_it():
    """Without rub the motor's curve is never reached: the controlled drive holds the set speed exactly,
    and every label and window metric is the constant-speed drive's."""
    given = dict(mu=0.0, gap_mm=2.0, speed_hz=3.0, t_end_s=2.0)
    ideal = engine.simulate(**given)
    held = engine.simulate(drive="controlled", **given)
    # The motor turns at exactly its set speed; the disk's own spin rings torsionally about it, as at constant
    # speed (the start-up's torsion), by a thousandth.
    assert held["speed_final_hz"] == pytest.approx(3.0, rel=1e-12) and held["speed_drop_max_hz"] < 1e-3 * 3.0
    for name in ("regime", "whirl_direction", "contact_regime"):
        assert held[name] == ideal[name]
    for name in ("win_amp_mean_m", "whirl_ratio", "torque_mean_nm", "amp_max_m"):
        assert held[name] == pytest.approx(ideal[name], rel=1e-6), name
    assert held["drive_torque_ratio"] == pytest.approx(ideal["drive_torque_ratio"], rel=1e-6)
    assert held["drive_torque_ratio"] < 1.0


def test_the_controlled_drive_gives_no_more_than_the_motor_and_the_speed_drops():
    """The dry whip asks several times the paper's motor curve at 12 Hz: under the controlled drive the
    motor gives its curve's torque and no more, and the speed falls."""
    from engine.model.motor import motor_torque
    from engine._jit import python_of

    row, traj = engine.simulate(rig="paper", drive="controlled", mu=0.3, gap_mm=0.9, speed_hz=12.0, t_end_s=2.0,
                                record=1e-3)
    assert row["speed_final_hz"] < 6.0 and row["speed_drop_max_hz"] > 6.0
    curve = np.array([python_of(motor_torque)(w, 1.0) for w in traj["omega_rad_s"]])
    assert np.all(traj["torque_nm"] <= curve + 1e-9)  # never more than the curve at the motor's own speed
    contact = traj["fn_n"] > 0
    assert np.any(traj["torque_nm"][contact] >= curve[contact] - 1e-9)  # and the limit is in force there


def test_the_controlled_drives_jacobian_is_its_right_hand_sides():
    from jacobians import central_differences

    from engine.core import model

    m = model(1, 0)
    for given, state in ((dict(drive="controlled", speed_hz=5.0), [1e-4, 2e-4, 0.3, 0.01, 1e-3, -2e-3, 31.0, 0.2]),
                         (dict(drive="controlled", speed_hz=5.0, mu=0.3, gap_mm=0.9, K_c=1e6),
                          [9.2e-4, 1e-4, 0.3, 0.02, 1e-2, 3e-2, 30.0, 0.5])):
        p = _row(**given)
        s = np.array(state)
        jac, work = np.zeros((8, 8)), np.zeros((4, 5))
        m.jacobian(0.0, s, p, jac, work)
        fd, _ = central_differences(m.rhs, s, p, lambda s, p: (s[0] ** 2 + s[1] ** 2 > p[2] ** 2))
        assert np.allclose(jac, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max()), given


def test_a_rig_in_a_config_is_written_out_and_its_misuses_are_refused(tmp_path):
    base = """name = "r"
[fixed]
rig = "paper"
{extra}
[[grid]]
name = "cs"
drive = "{drive}"
[grid.axes]
mu = [0.1, 0.3]
{axis}
"""

    def config(extra="", drive="constant_speed", axis=""):
        return parse_config(base.format(extra=extra, drive=drive, axis=axis), tmp_path / "r.toml")

    grid = config().grids[0]
    assert grid.fixed["m_e"] == rig.EXPERIMENT_M_E and "rig" not in grid.fixed
    wide = config('ring_width_mm = 40.0\nk_s = 2e5').grids[0].fixed
    assert wide["m_s"] == pytest.approx(rig.ring_mass(0.04)) and wide["k_s"] == 2e5  # a given value wins
    assert "k_s" not in config(axis="k_s = [1e5, 2e5]").grids[0].fixed  # and so does an axis
    for extra, drive, axis, key in (("", "constant_speed", 'rig = ["paper"]', "grid[0].axes.rig"),
                                    ('ring = "fixed"', "constant_speed", "", "fixed.ring"),
                                    ('rig_width_mm = 3', "constant_speed", "", "fixed.rig_width_mm"),
                                    ('ring_width_mm = 0', "constant_speed", "", "fixed.ring_width_mm"),
                                    ('c_s = -1.0', "constant_speed", "", "fixed.c_s"),
                                    ('m_s = 0.0', "constant_speed", "", "fixed.m_s")):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.").replace("[", r"\[").replace("]", r"\]")):
            config(extra, drive, axis)


def test_the_controlled_drive_is_refused_a_speed_target():
    with pytest.raises(ValueError, match="stop_speed_ratio.*controlled"):
        engine.simulate(drive="controlled", stop_speed_ratio=2.0)
    with pytest.raises(ValueError, match="drive_response_s"):
        engine.simulate(drive="controlled", drive_response_s=0.0)
    with pytest.raises(ValueError, match="drive_response_s.*ignored"):
        engine.simulate(drive="constant_speed", drive_response_s=0.1)


def test_the_frequency_range_is_not_decided_by_one_impact_nor_by_a_ring_that_does_not_move():
    """A window's impact rate within one impact of the limit is not beyond it (the window can cut an impact
    cycle); a ring that whirls fast but barely moves (its own damped ringing) is not the rig's motion."""
    from engine.metrics.online import (M_T_FINAL_S, M_WHIRL_FREQ_HZ, M_WIN_IMPACT_RATE_HZ, M_WIN_RING_AMP_MEAN_M,
                                       M_WIN_RING_WHIRL_FREQ_HZ, M_WIN_START_S)

    p = _row(ring="flexible", gap_mm=0.9, speed_hz=12.0)
    out = np.zeros((4, N_METRICS))
    out[:, M_WIN_START_S], out[:, M_T_FINAL_S] = 2.0, 4.0  # a 2 s window: one impact is 0.5 Hz
    out[:, M_SPEED_MEAN_HZ], out[:, M_WHIRL_FREQ_HZ] = 12.0, -5.0
    limit = derived_columns(p[None, :], out[:1])["model_max_hz"][0]
    out[0, M_WIN_IMPACT_RATE_HZ] = limit + 0.4  # within one impact of it
    out[1, M_WIN_IMPACT_RATE_HZ] = limit + 0.6
    out[2:, M_WIN_RING_WHIRL_FREQ_HZ] = 3 * limit
    out[2, M_WIN_RING_AMP_MEAN_M] = 0.4e-6  # a ring that does not move
    out[3, M_WIN_RING_AMP_MEAN_M] = 0.1e-3
    P = np.tile(p, (4, 1))
    assert derived_columns(P, out)["win_impact_rate_err_hz"] == pytest.approx([0.5] * 4)
    assert list(classify(P, out, np.full(4, OK))["in_model_range"]) == [True, False, True, False]


def test_the_model_pages_rig_numbers_are_the_codes():
    """docs/model.md, "The rig as built", quotes these: each computed here, so a change in the rig or the
    fit changes the page or fails this test."""
    import pathlib

    from engine.calibration import dry_whip, fit_support, support_stiffness

    page = (pathlib.Path(__file__).parents[1] / "docs" / "model.md").read_text()
    section = page[page.index("## The rig as built"):page.index("## The drives")]
    fit = fit_support()
    width = rig.RING_WIDTH_M
    zeta = rig.SUPPORT_C_S / (2 * math.sqrt(rig.SUPPORT_K_S * rig.ring_mass(width)))
    low, high = (support_stiffness(c) for c in (20.0, 400.0))
    force_low, force_high = (dry_whip(k, c)["fn_n"][0] for k, c in ((low, 20.0), (high, 400.0)))
    quoted = [f"{width * 1e3:.1f} mm wide", f"{rig.ring_ovalisation_hz() / 1e3:.2f} kHz",
              f"{rig.line_contact_stiffness(100.0, width, 0.9e-3):.2g} N/m (secant) at 100 N".replace("e+08", "e8"),
              f"{rig.line_contact_stiffness(1e5, width, 0.9e-3):.2g} N/m at\n  100 kN".replace("e+09", "e9"),
              f"{rig.ring_pinch_stiffness(width):.3g} N/m".replace("e+06", "e6"),
              f"{rig.contact_stiffness():.3g} N/m".replace("e+06", "e6"),
              f"least damping, {fit['c_s_least']:.0f} N s/m", f"c_s = {fit['c_s']:.0f} N s/m",
              f"damping ratio of {zeta:.2f}", f"k_s = {fit['k_s']:.2g} N/m".replace("e+04", "e4"),
              f"k_s\n  runs from {low:.2g} to {high:.2g} N/m".replace("e+04", "e4").replace("e+05", "e5"),
              f"from {round(force_low, -1):.0f} to {force_high:.0f} N"]
    for text in quoted:
        assert text.replace("\n  ", " ") in section.replace("\n  ", " "), text
