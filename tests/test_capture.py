"""Captures are a result: how far rub drags a motor run-up back, for how long, and whether a run-up
that ends on its cap below its target is held there (a physical regime, valid) or still
accelerating (``short``, invalid)."""
import math

import numpy as np
import pytest

import engine
from engine.metrics.classify import runup_outcome
from engine.metrics.online import METRIC_NAMES, N_METRICS
from engine.model.params import N_PARAMS
from engine.model.rotor import DRIVE_MOTOR, P_DRIVE, P_EX_M, P_EY_M, P_J, P_J_M, P_M_E, P_TORQUE_SCALE

#: The paper's motor polynomial, written out here (not the engine's): N mm, w in rad/s.
C = 150.0 / 66.0


def paper_motor_torque_nm(w, scale):
    u = w / C
    return scale * C * (-0.002441 * u**3 + 0.177 * u**2 - 5.608 * u + 290.65) * 1e-3


DRAGGED = dict(drive="motor", torque_scale=0.01, mu=0.1, gap_mm=0.5, K_c=1e8, stop_speed_ratio=1.5, t_end_s=12.0,
               integrator="auto", rtol=1e-8, atol_pos=1e-13, atol_vel=1e-10)


def test_the_capture_metrics_are_those_of_the_trajectory():
    """Rub drags the 1 % run-up back from its first approach to resonance (the issue's case): the
    online drop, time below and trend agree with the same quantities taken from the recorded
    trajectory by plain numpy."""
    row, traj = engine.simulate(record=2e-3, **DRAGGED)
    t = traj["t_s"].to_numpy()
    f = (traj["omega_rad_s"] + traj["phi_dot_rad_s"]).to_numpy() / (2 * math.pi)  # the disk's spin
    running = np.maximum.accumulate(f)
    assert row["speed_max_hz"] == pytest.approx(running[-1], rel=1e-3)
    assert row["speed_drop_max_hz"] == pytest.approx((running - f).max(), rel=1e-2)
    assert row["speed_drop_max_hz"] > 1.0  # dragged back by more than 1 Hz of 2.6
    below = (f < 0.99 * running).astype(float)
    assert row["speed_drop_time_s"] == pytest.approx(np.trapezoid(below, t), abs=0.02)  # to a few 2 ms samples
    tail = t >= 0.8 * DRAGGED["t_end_s"]
    slope = np.polyfit(t[tail], f[tail], 1)[0]
    assert row["speed_trend_hz_s"] == pytest.approx(slope, rel=2e-2, abs=2e-3)  # sampled at 2 ms, not per step


def test_a_free_run_up_accelerates_as_newtons_law_says():
    """No ring, far above resonance: the speed's trend is the motor's torque over the rotor's spin
    inertia (J_m + J + m_e e^2), and nothing drags it back."""
    row, traj = engine.simulate(drive="motor", ring="none", torque_scale=0.1, t_end_s=3.0, record=1e-3)
    t, w = traj["t_s"].to_numpy(), traj["omega_rad_s"].to_numpy()
    tail = t >= 0.8 * 3.0  # the motor's torque at its own speed; on average the disk's is the same
    inertia = 2.4e-4 + 3.125e-3 + 0.03 * (0.0282**2 + 0.0282**2)
    expected = np.mean([paper_motor_torque_nm(x, 0.1) for x in w[tail]]) / inertia / (2 * math.pi)
    assert row["speed_trend_hz_s"] == pytest.approx(expected, rel=5e-3)
    assert row["free_accel_hz_s"] == pytest.approx(paper_motor_torque_nm(w[-1], 0.1) / inertia / (2 * math.pi),
                                                   rel=1e-9)
    # The disk's speed only rises (the motor's own speed rings torsionally against it, by up to
    # 1.2 Hz at 100 % torque: not a drag).
    assert row["speed_drop_max_hz"] == 0.0 and row["speed_drop_time_s"] == 0.0
    assert row["runup_outcome"] == "no_target"


def test_constant_speed_has_no_capture_columns():
    row = engine.simulate(t_end_s=0.2)
    assert all(np.isnan(row[k]) for k in ("speed_max_hz", "speed_drop_max_hz", "speed_trend_hz_s", "free_accel_hz_s"))
    assert row["runup_outcome"] == "none"


def _block(trend, free, reached):
    """A motor run-up's parameters and metrics with a given trend, final speed and target outcome."""
    P = np.zeros((len(trend), N_PARAMS))
    P[:, P_DRIVE] = DRIVE_MOTOR
    P[:, P_TORQUE_SCALE] = 1.0
    P[:, [P_J_M, P_J, P_M_E, P_EX_M, P_EY_M]] = [1.0, 0.0, 0.0, 0.0, 0.0]
    OUT = np.zeros((len(trend), N_METRICS))
    OUT[:, METRIC_NAMES.index("speed_trend_hz_s")] = trend
    OUT[:, METRIC_NAMES.index("target_reached")] = reached
    # The final speed at which the motor (J = 1 kg m^2) would accelerate at ``free`` Hz/s.
    speeds = []
    for target in free:
        lo, hi = 0.0, 23.6
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if paper_motor_torque_nm(2 * math.pi * mid, 1.0) / (2 * math.pi) > target else (lo, mid)
        speeds.append(lo)
    OUT[:, METRIC_NAMES.index("speed_final_hz")] = speeds
    return P, OUT


def test_held_against_short_is_the_trend_against_the_motors_own_acceleration():
    free = [0.1, 0.1, 0.1, 0.1, 0.1]
    trend = [0.004, -0.004, 0.006, -0.08, np.nan]  # a speed still falling is being dragged: not held
    P, OUT = _block(trend, free, [0.0, 0.0, 0.0, 0.0, 0.0])
    assert list(runup_outcome(P, OUT, 0.05)) == ["held", "held", "short", "short", "short"]
    assert list(runup_outcome(P, OUT, 0.1)) == ["held", "held", "held", "short", "short"]
    P, OUT = _block([0.0, 0.0], free[:2], [1.0, np.nan])
    assert list(runup_outcome(P, OUT, 0.05)) == ["reached", "no_target"]


def test_a_run_up_still_accelerating_at_its_cap_is_short_and_invalid():
    row = engine.simulate(**{**DRAGGED, "t_end_s": 25.0})
    assert row["target_reached"] == 0.0 and row["speed_trend_hz_s"] > 0.2 * row["free_accel_hz_s"]  # re-accelerating
    assert row["runup_outcome"] == "short" and row["invalid_reason"] == "short" and not row["valid"]


def test_a_target_the_motor_cannot_reach_is_refused(tmp_path):
    """The motor polynomial crosses zero at 23.6 Hz: a run-up to a higher speed could never end on
    its target and would be judged on nothing but the motor's curve."""
    from engine.io.config import ConfigError, parse_config

    with pytest.raises(ValueError, match="no-load speed"):
        engine.simulate(drive="motor", stop_speed_hz=30.0, t_end_s=0.1)
    text = """name = "x"\n[[grid]]\ndrive = "motor"\n[grid.solver]\nstop_speed_ratio = 11.0\n[grid.axes]\nmu = [0.1]\n"""
    with pytest.raises(ConfigError, match="grid\\[0\\].solver.stop_speed_ratio: .*no-load speed"):
        parse_config(text, "x.toml")


# A speed controller's hold: the rig reached its speeds with its motor and then held them.
HELD = dict(drive="motor", torque_scale=1.0, mu=0.1, gap_mm=0.5, K_c=1e8, stop_speed_hz=4.0, hold_s=1.0,
            t_end_s=6.0)


def test_a_held_run_up_stays_on_its_target_and_is_judged_on_the_hold():
    """Once on its target the spin is held there for hold_s: the run ends hold_s after reaching it,
    the window is the hold's last part, and the window's mean spin is the target's.  Without the
    hold the same run-up ends on its target."""
    held, traj = engine.simulate(record=1e-3, **HELD)
    ended = engine.simulate(**{**HELD, "hold_s": 0.0})
    reached = ended["t_final_s"]
    assert held["t_final_s"] == pytest.approx(reached + 1.0, rel=1e-9)
    assert held["win_start_s"] == pytest.approx(reached + 0.5, rel=1e-9)  # window_start_fraction 0.5 of the hold
    assert held["speed_mean_hz"] == pytest.approx(4.0, rel=1e-12)
    assert held["target_reached"] == 1.0 and held["runup_outcome"] == "reached"
    after = traj[traj["t_s"] > reached + 1e-3]
    assert np.allclose(after["omega_rad_s"], 2 * math.pi * 4.0, rtol=1e-12)  # theta' frozen, not the motor's curve
    before = traj[traj["t_s"] < reached - 1e-3]
    assert before["omega_rad_s"].diff().dropna().abs().max() > 0  # the motor was still accelerating
    # The run-up's own capture columns are the run-up's: the same with or without the hold.
    for name in ("speed_max_hz", "speed_drop_max_hz", "speed_drop_time_s"):
        assert held[name] == pytest.approx(ended[name], rel=1e-9, abs=1e-12), name


@pytest.mark.parametrize("integrator", ["rkf45", "dop853", "rodas4", "bdf", "auto"])
def test_every_integrator_restarts_cleanly_on_the_hold(integrator):
    """The right-hand side changes at the hold (theta'' = 0 from there on): each method starts afresh
    there, BDF with a new history, so the hold's window columns agree with a tight RKF45 run."""
    tight = engine.simulate(**HELD, integrator="rkf45", rtol=1e-10, atol_pos=1e-14, atol_vel=1e-11)
    row = engine.simulate(**HELD, integrator=integrator, rtol=1e-8, atol_pos=1e-13, atol_vel=1e-10)
    assert row["status"] == "ok" and row["win_contact_fraction"] > 0  # the hold is in contact
    for name in ("win_amp_mean_m", "whirl_ratio", "win_contact_fraction", "speed_mean_hz"):
        assert row[name] == pytest.approx(tight[name], rel=2e-3, abs=1e-9), name  # rtol 1e-8 across a rub window


@pytest.mark.parametrize("settings, match", [
    (dict(hold_s=2.0), "there is none"),  # no target to hold
    (dict(hold_s=-1.0, stop_speed_hz=4.0), "hold_s"),
    (dict(hold_s=2.0, stop_speed_hz=4.0, settle_window_s=0.5), "settle_window_s"),
])
def test_a_hold_needs_a_target_to_hold(settings, match):
    with pytest.raises(ValueError, match=match):
        engine.simulate(drive="motor", **settings)


def test_a_constant_speed_case_has_no_hold():
    with pytest.raises(ValueError, match="hold_s"):
        engine.simulate(speed_hz=3.0, hold_s=1.0)
